"""``ortools``: the job order from Google OR-Tools' vehicle routing solver (optional extra).

One vehicle, capacity 1, starting at the robot and ending at a dummy node (free arcs into it: the
path is open). A toss object is one node that must be reached with an empty gripper; a place
object is a pickup node (its object) paired with a delivery node (its receptacle), on the same
vehicle, pickup first. Arc costs are the static set-to-set distances of
``tidyplan.search.bounds.job_matrix`` (integers, milli-cells). OR-Tools searches with its
parallel cheapest insertion and guided local search for what is left of the budget's seconds
after the model and a reserve for the final exact evaluation (an iterations budget becomes its
solution limit); the order it returns is then evaluated exactly, like any other order, and
backtracked into primitive actions. The frame (a quick fallback plan on large floors, the model
only if it fits, octile distances otherwise, the final evaluation bounded) is
``tidyplan.search.budgeted``'s, shared with ``ordering`` and ``lkh``.

Install with ``pip install ortools`` (``tidyplan[ortools]``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Optional

import numpy as np

from tidyplan.errors import TidyplanError
import tidyplan.search.budgeted as budgeted
from tidyplan.search.bounds import job_matrix
from tidyplan.model.mdp import CleanupMDP
from tidyplan.planners.base import Budget, Plan, Planner, register_planner

SCALE = 1000  # milli-cells: OR-Tools wants integer arc costs
BIG = 10**9


def _import_ortools():
    try:
        from ortools.constraint_solver import pywrapcp, routing_enums_pb2
    except ImportError:
        raise TidyplanError("the ortools planner needs OR-Tools: pip install ortools (or tidyplan[ortools])") from None
    return pywrapcp, routing_enums_pb2


def build_matrix(sm) -> tuple[np.ndarray, list[tuple[str, int]]]:
    """Integer arc costs between the routing nodes and what each node is.

    Nodes: 0 the start, 1 the dummy end, then per object a ``("toss", j)`` node, or a
    ``("pickup", j)`` and a ``("delivery", j)`` node.
    """
    start, d, carry = job_matrix(sm)
    n = len(start)
    kinds: list[tuple[str, int]] = [("start", -1), ("end", -1)]
    for j in range(n):
        if sm.toss[j]:
            kinds.append(("toss", j))
        else:
            kinds += [("pickup", j), ("delivery", j)]
    N = len(kinds)
    # leaving a delivery: from the receptacle; leaving a toss/pickup: from the object
    rec_to_obj = sm.RO.min(axis=(2, 3))  # [m, n]
    M = np.full((N, N), BIG, dtype=np.int64)
    for a, (ka, ja) in enumerate(kinds):
        for b, (kb, jb) in enumerate(kinds):
            if a == b or ka == "end" or kb == "start":
                continue
            if kb == "end":
                M[a, b] = 0
            elif kb == "delivery":
                if ka == "pickup" and ja == jb:
                    M[a, b] = int(round(carry[jb] * SCALE))
            elif ka == "start":
                M[a, b] = int(round(start[jb] * SCALE))
            elif ka == "delivery":
                M[a, b] = int(round(rec_to_obj[sm.rec[ja], jb] * SCALE))
            else:  # toss or pickup -> toss or pickup: object to object
                if ka == "pickup":
                    continue  # the gripper is full: only the own delivery may follow
                M[a, b] = int(round(d[ja, jb] * SCALE))
    M[0, 1] = 0 if n == 0 else BIG
    return M, kinds


def solve_order(sm, seconds: Optional[float], solution_limit: Optional[int]) -> list[int]:
    """The job order of OR-Tools' best route."""
    pywrapcp, enums = _import_ortools()
    M, kinds = build_matrix(sm)
    N = len(kinds)
    manager = pywrapcp.RoutingIndexManager(N, 1, [0], [1])
    routing = pywrapcp.RoutingModel(manager)
    cb = routing.RegisterTransitMatrix(M.tolist())
    routing.SetArcCostEvaluatorOfAllVehicles(cb)
    routing.AddDimension(cb, 0, BIG, True, "dist")
    dist = routing.GetDimensionOrDie("dist")
    demand = [1 if k == "pickup" else -1 if k == "delivery" else 0 for k, _ in kinds]
    dem = routing.RegisterUnaryTransitVector(demand)
    routing.AddDimensionWithVehicleCapacity(dem, 0, [1], True, "load")
    load = routing.GetDimensionOrDie("load")
    solver = routing.solver()
    pick_of = {j: a for a, (k, j) in enumerate(kinds) if k == "pickup"}
    for b, (k, j) in enumerate(kinds):
        idx = manager.NodeToIndex(b) if k != "end" else routing.End(0)
        if k in ("toss", "pickup", "end"):
            load.CumulVar(idx).SetRange(0, 0)  # arrive with an empty gripper
        if k == "delivery":
            p = manager.NodeToIndex(pick_of[j])
            routing.AddPickupAndDelivery(p, idx)
            solver.Add(routing.VehicleVar(p) == routing.VehicleVar(idx))
            solver.Add(dist.CumulVar(p) <= dist.CumulVar(idx))
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = enums.FirstSolutionStrategy.PARALLEL_CHEAPEST_INSERTION
    params.local_search_metaheuristic = enums.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    if seconds is not None:
        params.time_limit.FromMilliseconds(max(1, int(seconds * 1000)))
    if solution_limit is not None:
        params.solution_limit = int(solution_limit)
    if seconds is None and solution_limit is None:
        params.time_limit.FromSeconds(10)
    sol = routing.SolveWithParameters(params)
    if sol is None:
        raise TidyplanError("ortools: OR-Tools found no route")
    order = []
    idx = routing.Start(0)
    while not routing.IsEnd(idx):
        k, j = kinds[manager.IndexToNode(idx)]
        if k in ("toss", "pickup"):
            order.append(j)
        idx = sol.Value(routing.NextVar(idx))
    return order


@register_planner("ortools")
@dataclass
class OrToolsPlanner(Planner):
    """OR-Tools pickup-and-delivery routing; the order is evaluated exactly.

    Parameters:
        k_near: as for ``ordering`` (the static port model's exact neighbourhood).
        max_memory: as for ``ordering`` (bytes of per-cell arrays and the static port model).
    """

    k_near: int = 12
    max_memory: float = 2e9

    default_budget: ClassVar[Budget] = Budget(seconds=10.0)
    spends_budget: ClassVar[bool] = True
    iteration_means: ClassVar[str] = "one OR-Tools solution (its solution_limit)"

    #: Seconds OR-Tools takes beyond its time limit to build the model and return (measured on
    #: the dev machine: 0.02-0.1 s for 60-300 routing nodes); kept out of its limit.
    overhead_s: ClassVar[float] = 0.1

    def plan(self, mdp: CleanupMDP, budget: Optional[Budget] = None) -> Plan:
        budget = self.resolve_budget(budget)
        _import_ortools()  # fail early and clearly without OR-Tools
        meter = budget.start()

        def solve(sm, base, reserve, stats):
            n = len(base)
            secs = None
            if budget.seconds is not None:
                secs = meter.remaining() - reserve - self.overhead_s * (1 + n / 100)
            if secs is not None and secs < 0.01:
                meter.cut("OR-Tools (no time left for it): the model's nearest-neighbour order")
                return base
            t = meter.clock()
            order = solve_order(sm, secs, budget.iterations)
            stats["solver_s"] = meter.clock() - t
            meter.tick(1)
            return order

        actions, stats = budgeted.peer_plan("ortools", mdp, meter, self.k_near, self.max_memory, solve)
        return Plan(actions, planner=self.name, optimal=False, stats=stats)
