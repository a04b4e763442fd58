"""What the external order solvers (``ortools``, ``lkh``) share around ``search.budgeted.peer_plan``:
the checks that fail a plan before any work, and whether the port-level model fits."""

from __future__ import annotations

from typing import Callable, ClassVar, Optional

import numpy as np

from tidyplan.errors import TidyplanError
import tidyplan.search.budgeted as budgeted
from tidyplan.search import gtsp
from tidyplan.search.surrogate import tour_cost
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, Planner

#: The solver models a peer planner offers: the port-level GTSP and the job-level relaxation.
MODELS = ("ports", "jobs")
#: Most port-level GTSP nodes either peer solves; above, both solve the job-level ATSP, so that
#: side by side they solve the same problem. 200x200/150 has 1791; from 300x300/300 (about 3600)
#: up, LKH's timing run did not fit 10 s and OR-Tools' guided local search from a hint on the port
#: level either barely moved or returned no complete route (300x300/300 seed 3, load 7).
PORT_MAX_NODES = 2500


class PeerPlanner(Planner):
    """Base of the external-solver planners; a subclass is a dataclass with the fields ``model``
    (one of ``MODELS``), ``k_near`` and ``max_memory``."""

    spends_budget: ClassVar[bool] = True

    def _start(self, budget: Optional[Budget], import_solver: Callable[[], object]):
        """The started meter of one plan, after the checks that need no work: a known ``model``,
        the solver installed (a clear error now rather than after the model is built)."""
        if self.model not in MODELS:
            raise TidyplanError(f"{self.name}: model must be 'ports' or 'jobs', not {self.model!r}")
        budget = self.resolve_budget(budget)
        import_solver()
        return budget.start()

    def _ports_fit(self, sm, world: World, meter, instead: str) -> bool:
        """Whether to solve the port-level GTSP: ``model="ports"`` on a port model (the octile
        model has no ports to choose) of at most ``PORT_MAX_NODES`` GTSP nodes whose dense
        matrices (three of ``gtsp.dense_bytes``) fit ``max_memory`` beside the floor's arrays;
        otherwise the meter records the cut and ``instead``."""
        if self.model != "ports" or sm.k_near <= 0:
            return False
        n_nodes = port_nodes(sm)
        if n_nodes > PORT_MAX_NODES:
            meter.cut(f"port-level GTSP ({n_nodes} nodes, over {PORT_MAX_NODES}): {instead}")
            return False
        if 3 * gtsp.dense_bytes(sm) > self.max_memory - budgeted.memory_estimate(world)[0]:
            meter.cut(f"port-level GTSP (over max_memory): {instead}")
            return False
        return True


def port_nodes(sm) -> int:
    """Nodes of the port-level GTSP of ``sm`` (``gtsp.build``): every object port, and every
    receptacle port once per place job (what sizes a solver's dense matrix)."""
    return int(sm.obj_np.sum()) + int(sum(sm.rec_np[sm.rec[j]] for j in range(len(sm.obj_np)) if not sm.toss[j]))


def searched(stats: dict, sm, order) -> list[int]:
    """``order``, the solver's, as ``solve`` returns it, with what it searched in the record:
    ``solver_cost`` (its cost on the model, cells: ports chosen jointly, as ``ordering``'s
    search prices an order) and ``solver_improved`` (whether it beats the start order the
    frame gave the solver, ``stats["start_cost"]``; if not, the plan is the start order's or
    the plan in hand, never a worse one)."""
    order = [int(j) for j in order]
    cost = float(tour_cost(np.asarray(order, dtype=np.int64), *sm.arrays)) if order else 0.0
    stats["solver_cost"] = cost
    stats["solver_improved"] = cost < stats.get("start_cost", float("inf")) - 1e-9
    return order
