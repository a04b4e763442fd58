"""The SPEC baseline (section 6), from any floor state: TidyBot's nearest-object strategy.

With the gripper empty, go to the object with the shortest collision-free travel time (ties: lowest
index), at the reaching cell with the least travel time (ties: smallest x, then y); pick it; a place
object is then carried to its receptacle's nearest reaching cell. Objects that cannot be reached
now (or whose receptacle cannot be reached once lifted) are skipped until they can.

The ``greedy`` planner is this from the initial state; ``rtdp`` finishes a looping policy with it
from the state where the loop starts (so rtdp needs no other planner).
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from tidyplan.errors import TidyplanError
from tidyplan.model.actions import PLACE, pick
from tidyplan.model.legs import plan_leg
from tidyplan.model.paths import nearest_reach_cells


def baseline_actions(mdp, on_floor: Optional[np.ndarray] = None, cell: Optional[int] = None,
                     who: str = "greedy") -> tuple[list[int], list[int]]:
    """(actions, order of the objects picked) of the baseline from robot cell ``cell`` (default the
    start) with the objects of ``on_floor`` (default all) still to do and the gripper empty.
    Raises ``TidyplanError`` (prefixed ``who``) when an object left can never be reached."""
    world = mdp.world
    on_floor = np.ones(world.n_objects, dtype=np.bool_) if on_floor is None else np.array(on_floor, dtype=np.bool_)
    cell = world.start if cell is None else int(cell)
    actions: list[int] = []
    order: list[int] = []
    while on_floor.any():
        dist, _ = mdp.fields.get(on_floor, [cell])
        ent = world.enterable(on_floor)
        floor = np.flatnonzero(on_floor)
        ds, rcs = nearest_reach_cells(dist, ent, world.obj_cell[floor], world.width, world.height, world.reach,
                                      world.s_per_cell)
        keys = np.round(ds * world.s_per_cell, 9)
        best = None
        for j in np.argsort(keys, kind="stable"):  # ascending time, ties by lowest index
            i, rc = int(floor[j]), int(rcs[j])
            if rc < 0:
                break  # this and all later ones are unreachable now
            if not world.obj_toss[i]:
                lifted = on_floor.copy()
                lifted[i] = False
                if plan_leg(mdp, lifted, rc, int(world.rec_cell[world.obj_rec[i]])) is None:
                    continue  # its receptacle is out of reach even once it is lifted: skip for now
            best = i
            break
        if best is None:
            raise TidyplanError(f"{who}: no object can be reached; the scenario is infeasible")
        leg = plan_leg(mdp, on_floor, cell, int(world.obj_cell[best]))
        actions += leg.moves
        actions.append(pick(best))
        on_floor[best] = False
        cell = leg.end
        order.append(best)
        if not world.obj_toss[best]:
            leg = plan_leg(mdp, on_floor, cell, int(world.rec_cell[world.obj_rec[best]]))
            actions += leg.moves
            actions.append(PLACE)
            cell = leg.end
    return actions, order
