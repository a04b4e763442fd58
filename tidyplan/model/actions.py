"""Primitive action codes, shared by the MDP, the simulator, plans and the Gym view.

``0..7`` are the moves N NE E SE S SW W NW, ``8`` is ``place`` and ``9 + i`` is ``pick(i)``.
The codes do not depend on the number of objects, so a plan reads the same on any instance.

What an action code *is* has one rule, the judge's, used by the simulator, ``Plan``, the MDP's
``step`` and both Gym environments: a Python or numpy integer (never a bool, a float, even an
integral one, or a string) in ``0..MAX_CODE`` (``code_problem``); a plan is a 1-D sequence of
such codes (``plan_codes``). Nothing is truncated or wrapped into another action: ``1.5`` is not
move 1, ``9.99`` is not ``pick(0)`` and a uint64 code above ``MAX_CODE`` is not a negative one.
Whether a code is *legal* in a state (``pick(i)`` of an object that exists and is in reach, ...) is
the rule book's question, asked after this one.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

from tidyplan.model.paths import MOVE_NAMES

N_MOVES = 8
PLACE = 8
PICK0 = 9
#: Largest action code (codes are int64 everywhere: plans, kernels, the simulator).
MAX_CODE = 2**63 - 1


def _shown(v: Any, limit: int = 40) -> str:
    text = repr(v.item() if isinstance(v, np.generic) else v)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def code_problem(a: Any, n_codes: Optional[int] = None) -> Optional[str]:
    """Why ``a`` is not an action code, or None when it is: an integer (Python or numpy, not a
    bool) in ``0..MAX_CODE``, or in ``0..n_codes - 1`` when ``n_codes`` is given (an action space)."""
    if isinstance(a, (bool, np.bool_)) or not isinstance(a, (int, np.integer)):
        return f"an action code must be an integer, got {type(a).__name__} {_shown(a)}"
    hi = MAX_CODE if n_codes is None else n_codes - 1
    if not 0 <= a <= hi:
        return f"action code {int(a)} is outside 0..{hi}"
    return None


def is_action_code(a: Any, n_codes: Optional[int] = None) -> bool:
    """Whether ``a`` is an action code (``code_problem`` finds nothing wrong)."""
    return code_problem(a, n_codes) is None


def as_code(a: Any, who: str, n_codes: Optional[int] = None) -> int:
    """``a`` as a Python int, or ``ValueError`` naming ``who`` when it is not an action code."""
    problem = code_problem(a, n_codes)
    if problem is not None:
        raise ValueError(f"{who}: {problem}")
    return int(a)


def plan_codes(actions: Any) -> tuple[np.ndarray, int, str, str]:
    """A plan's codes as ``(int64 codes, -1, "", "")``; or, when some entry is not an action code,
    ``(the codes before it, its index, why, its text)``. A plan is a 1-D sequence; an empty plan
    is an empty plan whatever its dtype. Integer arrays are checked as arrays (no Python loop);
    lists and tuples are also checked for bools, which numpy would turn into integers."""
    try:
        arr = np.asarray(actions)
    except (ValueError, TypeError) as exc:
        return np.zeros(0, dtype=np.int64), 0, f"a plan is a 1-D sequence of action codes ({exc})", _shown(actions)
    if arr.ndim != 1:
        return (np.zeros(0, dtype=np.int64), 0, f"a plan is a 1-D sequence of action codes, got an array of shape "
                f"{arr.shape}", _shown(actions))
    if arr.size == 0:
        return np.zeros(0, dtype=np.int64), -1, "", ""
    kind = arr.dtype.kind
    if kind in "iu":
        seq = actions if isinstance(actions, (list, tuple)) else None
        bad = next((i for i, x in enumerate(seq) if isinstance(x, (bool, np.bool_))), -1) if seq is not None else -1
        off = (arr < 0) if kind == "i" else (arr > np.uint64(MAX_CODE))
        if off.any():
            first = int(np.argmax(off))
            bad = first if bad < 0 else min(bad, first)
        if bad < 0:
            return arr.astype(np.int64), -1, "", ""
        entry = seq[bad] if seq is not None else arr[bad]
        return arr[:bad].astype(np.int64), bad, code_problem(entry) or "", _shown(entry)
    if kind == "O":  # Python objects (ints beyond uint64, mixed types): the scalar rule, entry by entry
        for i, x in enumerate(arr.tolist()):
            problem = code_problem(x)
            if problem is not None:
                return np.asarray(arr[:i].tolist(), dtype=np.int64), i, problem, _shown(x)
        return np.asarray(arr.tolist(), dtype=np.int64), -1, "", ""
    bad = 0
    if kind == "f":
        with np.errstate(invalid="ignore"):
            off = ~np.isfinite(arr) | (arr != np.floor(arr))
        if off.any():
            bad = int(np.argmax(off))
            return (arr[:bad].astype(np.int64), bad, f"action code {float(arr[bad])!r} is not an integer "
                    f"(plans of dtype {arr.dtype} are refused, never truncated)", repr(float(arr[bad])))
    return (np.zeros(0, dtype=np.int64), bad, f"action codes must have an integer dtype, got {arr.dtype} "
            "(convert integral codes with np.asarray(actions, dtype=np.int64))", _shown(arr[bad]))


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
