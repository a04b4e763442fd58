"""A fleet plan (SPEC section 9): one action list per robot, executed back to back from time 0.

An action is one of:

- a primitive action code of ``tidyplan.model.actions`` (the one rule of what a code is):
  ``0..7`` the moves N NE E SE S SW W NW, ``8`` ``place`` (the one carried object), ``9 + i``
  ``pick(i)`` (a toss object is tossed at once);
- ``Wait(seconds)``: stay on the cell for ``seconds`` (finite, >= 0);
- ``Place(i)``: put carried object ``i`` into its receptacle (a basket holds several).

JSON form (``to_json`` / ``from_json``, exact round trip): ``{"robots": [[0, 2, 9, {"wait": 1.5},
{"place": 0}], ...]}``: codes stay integers, the two others are one-key objects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence, Union

import numpy as np

from tidyplan.errors import FleetPlanError
from tidyplan.model.actions import action_name, code_problem


@dataclass(frozen=True)
class Wait:
    """Stay on the cell for ``seconds``."""

    seconds: float

    def __str__(self) -> str:
        return f"wait({self.seconds:g})"


@dataclass(frozen=True)
class Place:
    """Put carried object ``obj`` into its receptacle."""

    obj: int

    def __str__(self) -> str:
        return f"place({self.obj})"


Action = Union[int, Wait, Place]


def action_label(a: Action) -> str:
    """Readable name of a fleet action: ``NE``, ``pick(3)``, ``place``, ``wait(2.5)``, ``place(1)``."""
    return str(a) if isinstance(a, (Wait, Place)) else action_name(int(a))


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _shown(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def as_action(v: Any, robot: int, step: int) -> Action:
    """One entry of a robot's list as an Action (JSON forms accepted), or ``FleetPlanError``
    naming the robot and the step."""
    def bad(why: str) -> FleetPlanError:
        return FleetPlanError(robot, step, _shown(v), why, kind="malformed")

    if isinstance(v, Wait):
        s = v.seconds
        if isinstance(s, (bool, np.bool_)) or not isinstance(s, (int, float, np.integer, np.floating)) \
                or not math.isfinite(s) or s < 0:
            raise bad(f"wait seconds must be a finite number >= 0, got {_shown(s)}")
        return Wait(float(s))
    if isinstance(v, Place):
        if not _is_int(v.obj) or v.obj < 0:
            raise bad(f"place(i) needs an object index >= 0, got {_shown(v.obj)}")
        return Place(int(v.obj))
    if isinstance(v, dict) and len(v) == 1:
        (key, arg), = v.items()
        if key == "wait":
            return as_action(Wait(arg), robot, step)
        if key == "place":
            return as_action(Place(arg), robot, step)
    problem = code_problem(v)
    if problem is not None:
        raise bad(f"expected an action code, {{wait: seconds}} or {{place: i}}: {problem}")
    return int(v)


@dataclass(frozen=True)
class FleetPlan:
    """One tuple of actions per robot (robot 0 first); checked entry by entry on construction."""

    robots: tuple[tuple[Action, ...], ...]

    def __post_init__(self) -> None:
        if isinstance(self.robots, (str, bytes, dict)) or not isinstance(self.robots, Sequence):
            raise FleetPlanError(None, 0, "plan", f"a fleet plan is one action list per robot, got {_shown(self.robots)}",
                                 kind="malformed")
        lists = []
        for r, acts in enumerate(self.robots):
            if isinstance(acts, (str, bytes, dict)) or not isinstance(acts, (Sequence, np.ndarray)):
                raise FleetPlanError(r, 0, "plan", f"expected a list of actions, got {_shown(acts)}", kind="malformed")
            lists.append(tuple(as_action(a, r, k) for k, a in enumerate(acts)))
        object.__setattr__(self, "robots", tuple(lists))

    @classmethod
    def single(cls, actions: Sequence[int]) -> "FleetPlan":
        """The plan of a fleet of one robot: a single-robot plan's codes."""
        return cls((tuple(actions),))

    @property
    def n_robots(self) -> int:
        return len(self.robots)

    def to_json(self) -> dict:
        """Plain JSON data: ``{"robots": [[code, {"wait": s}, {"place": i}, ...], ...]}``."""
        def one(a: Action) -> Any:
            if isinstance(a, Wait):
                return {"wait": a.seconds}
            if isinstance(a, Place):
                return {"place": a.obj}
            return a

        return {"robots": [[one(a) for a in acts] for acts in self.robots]}

    @classmethod
    def from_json(cls, data: Any) -> "FleetPlan":
        """The plan of ``to_json``'s data (or a bare list of per-robot lists)."""
        if isinstance(data, dict):
            if set(data) != {"robots"}:
                raise FleetPlanError(None, 0, "plan", f"expected {{\"robots\": [[...], ...]}}, got keys "
                                                      f"{sorted(map(str, data))}", kind="malformed")
            data = data["robots"]
        return cls(data)
