"""A judged fleet plan as states over time, for the front ends (drawings, plan files, the env).

Everything is read from the judge's schedule (``judge(...).schedule``), never recomputed: per
robot, the end time of each action, its cell and its basket after each action; per object, when
it leaves the floor (the end of the pick that lifts it) and when it is done. No second simulator:
a robot's basket follows from its own picks and places in order, and the judge has already
checked that every one of them was legal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tidyplan.fleet.judge import PICK, PLACE, TOSS, FleetResult, judge
from tidyplan.fleet.plan import FleetPlan, Place
from tidyplan.fleet.world import FleetWorld

_EPS = 1e-9


@dataclass(frozen=True)
class RobotTrack:
    """One robot's judged actions: ``end[k]`` the end of action k, ``cell[k]`` and ``basket[k]``
    the cell and carried objects after k actions (k = 0..N), ``obj[k]`` the object action k
    picks, tosses or places (-1 for moves and waits)."""

    end: np.ndarray
    cell: np.ndarray
    basket: tuple
    obj: np.ndarray

    def index(self, t: float) -> int:
        """Number of this robot's actions finished by time ``t``."""
        return int(np.searchsorted(self.end, t + _EPS, side="right"))


@dataclass(frozen=True)
class FleetReplay:
    """A judged fleet plan: the result, one ``RobotTrack`` per robot, ``off_floor_t[i]`` when
    object ``i`` leaves the floor and ``done_t[i]`` when it is done (its toss or place ends)."""

    result: FleetResult
    robots: tuple
    off_floor_t: np.ndarray
    done_t: np.ndarray

    def on_floor(self, t: float) -> np.ndarray:
        """Which objects are still on the floor at time ``t``."""
        return self.off_floor_t > t + _EPS


def replay_fleet(fw: FleetWorld, plan) -> FleetReplay:
    """Judge ``plan`` (a ``FleetPlan`` or its per-robot lists; an invalid plan raises the judge's
    ``FleetPlanError``) and read its schedule as tracks."""
    plan = plan if isinstance(plan, FleetPlan) else FleetPlan(plan)
    res = judge(fw, plan)
    off = np.full(fw.n_objects, np.inf)
    done = np.full(fw.n_objects, np.inf)
    tracks = []
    for r, steps in enumerate(res.schedule):
        basket: list[int] = []
        baskets, cells, objs = [()], [int(fw.starts[r])], []
        for st in steps:
            i = -1
            if st.kind in (PICK, TOSS):
                i = int(st.action) - 9
                off[i] = st.t1
                if st.kind == PICK:
                    basket.append(i)
                else:
                    done[i] = st.t1
            elif st.kind == PLACE:
                i = st.action.obj if isinstance(st.action, Place) else basket[0]
                basket.remove(i)
                done[i] = st.t1
            objs.append(i)
            cells.append(int(st.target))
            baskets.append(tuple(basket))
        tracks.append(RobotTrack(np.array([st.t1 for st in steps], dtype=np.float64),
                                 np.array(cells, dtype=np.int64), tuple(baskets), np.array(objs, dtype=np.int64)))
    return FleetReplay(res, tuple(tracks), off, done)
