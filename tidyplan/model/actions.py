"""Primitive action codes, shared by the MDP, the simulator, plans and the Gym view.

``0..7`` are the moves N NE E SE S SW W NW, ``8`` is ``place`` and ``9 + i`` is ``pick(i)``.
The codes do not depend on the number of objects, so a plan reads the same on any instance.
"""

from __future__ import annotations

from tidyplan.model.paths import MOVE_NAMES

N_MOVES = 8
PLACE = 8
PICK0 = 9


def pick(i: int) -> int:
    """Action code of ``pick(i)``."""
    return PICK0 + int(i)


def is_move(a: int) -> bool:
    return 0 <= a < N_MOVES


def action_name(a: int) -> str:
    """Readable name of an action code, e.g. ``NE``, ``place``, ``pick(3)``."""
    a = int(a)
    if 0 <= a < N_MOVES:
        return MOVE_NAMES[a]
    if a == PLACE:
        return "place"
    if a >= PICK0:
        return f"pick({a - PICK0})"
    return f"<bad action {a}>"
