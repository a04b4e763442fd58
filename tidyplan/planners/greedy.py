"""``greedy``: TidyBot's own strategy, the baseline every planner is compared with (SPEC section 6).

With the gripper empty, go to the object with the shortest collision-free travel time (ties: lowest
index), at the reaching cell with the least travel time (ties: smallest x, then y); pick it; a place
object is then carried to its receptacle's nearest reaching cell. Objects that cannot be reached
now (or whose receptacle cannot be reached once lifted) are skipped until they can.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar, Optional

import numpy as np

from tidyplan.model.actions import PLACE, pick
from tidyplan.errors import TidyplanError
from tidyplan.model.legs import plan_leg
from tidyplan.model.paths import nearest_reach_cells
from tidyplan.model.mdp import CleanupMDP
from tidyplan.planners.base import Budget, Plan, Planner, register_planner


@register_planner("greedy")
@dataclass
class GreedyPlanner(Planner):
    """Nearest-object baseline. It has no parameters and ignores the budget."""

    iteration_means: ClassVar[str] = "nothing: greedy ignores the budget (one pass, no search)"

    def plan(self, mdp: CleanupMDP, budget: Optional[Budget] = None) -> Plan:
        t0 = time.perf_counter()
        world = mdp.world
        on_floor = np.ones(world.n_objects, dtype=np.bool_)
        cell = world.start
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
                raise TidyplanError("greedy: no object can be reached; the scenario is infeasible")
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
        return Plan(
            np.array(actions, dtype=np.int64),
            planner=self.name,
            optimal=False,
            stats={"order": order, "wall_s": time.perf_counter() - t0},
        )
