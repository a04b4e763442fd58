"""``greedy``: TidyBot's own strategy, the baseline every planner is compared with (SPEC section 6).

With the gripper empty, go to the object with the shortest collision-free travel time (ties: lowest
index), at the reaching cell with the least travel time (ties: smallest x, then y); pick it; a place
object is then carried to its receptacle's nearest reaching cell. Objects that cannot be reached
now (or whose receptacle cannot be reached once lifted) are skipped until they can. The strategy
itself is ``tidyplan.search.baseline`` (rtdp finishes looping policies with it too): each decision
searches out from the robot only until the nearest object is decided, and a receptacle leg only
out to the receptacle, with the very plan that one full distance field per decision gives.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar, Optional

import numpy as np

from tidyplan.model.mdp import CleanupMDP
from tidyplan.planners.base import Budget, Plan, Planner, register_planner
from tidyplan.search.baseline import baseline_actions


@register_planner("greedy")
@dataclass
class GreedyPlanner(Planner):
    """Nearest-object baseline. It has no parameters and ignores the budget."""

    iteration_means: ClassVar[str] = "nothing: greedy ignores the budget (one pass, no search)"

    def plan(self, mdp: CleanupMDP, budget: Optional[Budget] = None) -> Plan:
        t0 = time.perf_counter()
        actions, order = baseline_actions(mdp)
        return Plan(
            np.array(actions, dtype=np.int64),
            planner=self.name,
            optimal=False,
            stats={"order": order, "wall_s": time.perf_counter() - t0},
        )
