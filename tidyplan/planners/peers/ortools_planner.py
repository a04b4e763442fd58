"""``ortools``: the job order from Google OR-Tools' vehicle routing solver (optional extra).

Default (``model="ports"``): the same approach-cell model ``ordering`` searches, as the port-level
generalized TSP of ``tidyplan.search.gtsp``: one routing node per port option, one disjunction per
cluster (max cardinality 1, a prohibitive penalty), a place job's object and receptacle clusters a
pickup-and-delivery pair of disjunctions on a capacity-1 load; arc costs the port-to-port static
distances (milli-cells, a full matrix: not sparsified). Parallel cheapest insertion gives the first
route up to ``PCI_MAX_NODES`` routing nodes; beyond, the route starts from the port model's
construction (a hint), then guided local search.

``model="jobs"`` (what it solves where the port level does not fit, from 500x500/500 up): the
job-level ATSP LKH-3 solves (``build_matrix``): one vehicle from the robot to a dummy end node
(free arcs into it: the path is open), a node per job, arc costs the static model's set-to-set
distances of ``tidyplan.search.bounds.job_matrix`` (integers, milli-cells; a place job's carry
leg, the same in every order, left out). Guided local search starts from the frame's start order
(the one ``ordering`` starts from) for what is left of the budget's seconds after the model and a
reserve for the final plan (an iterations budget becomes its solution limit); the order it
returns is then planned on the real floor (exactly where that fits, else with quick legs), like
any other order, and backtracked into primitive actions. The frame (a quick fallback plan on
large floors, the model only if it fits, octile distances otherwise, the final plan bounded) is
``tidyplan.search.budgeted``'s, shared with ``lkh``.

Install with ``pip install ortools`` (``tidyplan[ortools]``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, ClassVar, Optional

import numpy as np

from tidyplan.errors import TidyplanError
import tidyplan.search.budgeted as budgeted
from tidyplan.search import gtsp
from tidyplan.search.bounds import job_matrix
from tidyplan.model.mdp import CleanupMDP
from tidyplan.planners.base import Budget, Plan, register_planner
import tidyplan.model.limits as L
import tidyplan.planners.params as P
from tidyplan.planners.peers.common import MODELS, PeerPlanner, port_nodes, searched
from tidyplan.planners.peers.fleet_ortools import solve_fleet_ortools
from tidyplan.planners.peers.fleet_routes import plan_fleet_routes

SCALE = 1000  # milli-cells: OR-Tools wants integer arc costs
BIG = 10**9


def _import_ortools():
    try:
        from ortools.constraint_solver import pywrapcp, routing_enums_pb2
    except ImportError:
        raise TidyplanError("the ortools planner needs OR-Tools: pip install ortools (or tidyplan[ortools])") from None
    return pywrapcp, routing_enums_pb2


def _routing_model(pywrapcp, M: np.ndarray):
    """(index manager, routing model, transit callback) of one vehicle from node 0 to node 1 over
    the arc costs ``M``."""
    manager = pywrapcp.RoutingIndexManager(len(M), 1, [0], [1])
    routing = pywrapcp.RoutingModel(manager)
    cb = routing.RegisterTransitMatrix(M.tolist())
    routing.SetArcCostEvaluatorOfAllVehicles(cb)
    return manager, routing, cb


def _search_params(pywrapcp, enums, seconds: Optional[float], solution_limit: Optional[int]):
    """Parallel cheapest insertion, then guided local search, for ``seconds`` and/or
    ``solution_limit`` solutions (10 s when neither is given)."""
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = enums.FirstSolutionStrategy.PARALLEL_CHEAPEST_INSERTION
    params.local_search_metaheuristic = enums.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    if seconds is not None:
        params.time_limit.FromMilliseconds(max(1, int(seconds * 1000)))
    if solution_limit is not None:
        params.solution_limit = int(solution_limit)
    if seconds is None and solution_limit is None:
        params.time_limit.FromSeconds(10)
    return params


def build_matrix(sm) -> np.ndarray:
    """Integer arc costs (milli-cells) of the job-level routing model: node 0 the start, node 1 the
    dummy end (free arcs into it: the path is open), node 2 + j job j. The arcs are those of LKH's
    job-level ATSP (``lkh_planner.atsp_matrix``, the static model's set-to-set distances of
    ``tidyplan.search.bounds.job_matrix``): from where job i ends to object j's ports; a place job's
    carry leg is the same in every order and left out. One node per job and no load dimension:
    at 500x500/500 guided local search from the start order gained 2.3% on the model in 1 CPU s,
    against 0.05% on the older pickup-and-delivery model (a node per pickup and per delivery)."""
    start, d, _ = job_matrix(sm)
    n = len(start)

    def cost(x):
        x = np.asarray(x, dtype=float)
        return np.where(np.isfinite(x), np.round(np.where(np.isfinite(x), x, 0) * SCALE), BIG).astype(np.int64)

    M = np.full((n + 2, n + 2), BIG, dtype=np.int64)
    M[0, 2:] = cost(start)
    M[2:, 2:] = cost(d)
    M[2:, 1] = 0
    M[0, 1] = 0 if n == 0 else BIG
    np.fill_diagonal(M, 0)
    return M


def _solve_in_time(routing, params, time_left: Optional[Callable[[], float]], hint=None):
    """(OR-Tools' solution or None, whether it searched at all). The model is closed first, so
    that with ``time_left`` (seconds for the search, asked once the model is built) its setup is
    counted rather than added to the budget: under 0.01 s left it does not search. ``hint``
    (a function of the closed model returning an assignment) starts the local search."""
    routing.CloseModelWithParameters(params)
    if time_left is not None:
        secs = time_left()
        if secs < 0.01:
            return None, False
        params.time_limit.FromMilliseconds(max(1, int(secs * 1000)))
    if hint is not None:
        start = hint()
        return (routing.SolveFromAssignmentWithParameters(start, params) if start is not None else None), True
    return routing.SolveWithParameters(params), True


def solve_order(sm, seconds: Optional[float], solution_limit: Optional[int],
                time_left: Optional[Callable[[], float]] = None, initial=None) -> Optional[list[int]]:
    """The job order of OR-Tools' best route on the job-level model (``build_matrix``); with
    ``time_left`` (see ``_solve_in_time``) None when no time is left once the model is built.
    With ``initial`` (a job order) the local search starts from it (so a short time limit still
    ends with a route: at 300 jobs on a busy machine parallel cheapest insertion found none in 2 s)."""
    pywrapcp, enums = _import_ortools()
    manager, routing, _ = _routing_model(pywrapcp, build_matrix(sm))
    hint = None
    if initial is not None:
        hint = lambda: routing.ReadAssignmentFromRoutes([[manager.NodeToIndex(int(j) + 2) for j in initial]], True)  # noqa: E731
    sol, searched = _solve_in_time(routing, _search_params(pywrapcp, enums, seconds, solution_limit), time_left, hint)
    if not searched:
        return None
    if sol is None:
        raise TidyplanError("ortools: OR-Tools found no route")
    order = []
    idx = sol.Value(routing.NextVar(routing.Start(0)))
    while not routing.IsEnd(idx):
        order.append(manager.IndexToNode(idx) - 2)
        idx = sol.Value(routing.NextVar(idx))
    return order


def build_gtsp_matrix(g, sm) -> np.ndarray:
    """Integer arc costs (milli-cells) of the port-level routing model: node 0 the start, node 1
    the dummy end, node 2 + v the GTSP node v (``tidyplan.search.gtsp``); BIG where no plan goes."""
    start, C = gtsp.dense(g, sm)
    N = g.n_nodes
    M = np.full((N + 2, N + 2), BIG, dtype=np.int64)
    M[0, 2:] = np.where(np.isfinite(start), np.round(np.where(np.isfinite(start), start, 0) * SCALE), BIG)
    M[2:, 2:] = np.where(np.isfinite(C), np.round(np.where(np.isfinite(C), C, 0) * SCALE), BIG)
    M[2:, 1] = 0  # the path may end anywhere
    M[0, 1] = 0 if N == 0 else BIG
    np.fill_diagonal(M, 0)
    return M


def solve_gtsp(g, sm, seconds: Optional[float], solution_limit: Optional[int],
               initial=None, time_left: Optional[Callable[[], float]] = None) -> tuple[Optional[list[int]], dict]:
    """(GTSP path of OR-Tools' best route, solver statistics) on the port-level model.

    One disjunction per cluster (max cardinality 1, a prohibitive penalty: every job is done, by
    exactly one port option); a place job's object and receptacle clusters are a pickup and
    delivery pair of disjunctions (``AddPickupAndDeliverySets``) on a capacity-1 load, which with
    toss nodes entered empty-handed forces the receptacle visit right after its pickup. With
    ``initial`` (a GTSP path) the local search starts from it instead of a first-solution
    strategy. With ``time_left`` (see ``_solve_in_time``) the path is None when no time is left
    once the model is built."""
    pywrapcp, enums = _import_ortools()
    M = build_gtsp_matrix(g, sm)
    N = len(M)
    manager, routing, _ = _routing_model(pywrapcp, M)
    demand = [0, 0] + [0 if sm.toss[j] else (1 if k == 0 else -1) for j, k in zip(g.job, g.kind)]
    dem = routing.RegisterUnaryTransitVector(demand)
    routing.AddDimensionWithVehicleCapacity(dem, 0, [1], True, "load")
    load = routing.GetDimensionOrDie("load")
    load.CumulVar(routing.End(0)).SetRange(0, 0)
    penalty = 100 * BIG
    disj = []
    for mem in g.members:
        disj.append(routing.AddDisjunction([manager.NodeToIndex(int(v) + 2) for v in mem], penalty, 1))
    for v in range(g.n_nodes):
        if sm.toss[g.job[v]]:
            load.CumulVar(manager.NodeToIndex(v + 2)).SetRange(0, 0)  # a toss with an empty gripper
    for j in range(len(sm.toss)):
        if g.rec_cluster[j] >= 0:
            routing.AddPickupAndDeliverySets(disj[j], disj[int(g.rec_cluster[j])])
    hint = None if initial is None else (
        lambda: routing.ReadAssignmentFromRoutes([[manager.NodeToIndex(int(v) + 2) for v in initial]], True))
    sol, searched = _solve_in_time(routing, _search_params(pywrapcp, enums, seconds, solution_limit), time_left, hint)
    if not searched:
        return None, {"routing_nodes": N}
    if sol is None:
        raise TidyplanError("ortools: OR-Tools found no route")
    nodes = []
    idx = sol.Value(routing.NextVar(routing.Start(0)))
    while not routing.IsEnd(idx):
        nodes.append(manager.IndexToNode(idx) - 2)
        idx = sol.Value(routing.NextVar(idx))
    return nodes, {"routing_nodes": N, "objective": sol.ObjectiveValue() / SCALE}


#: Routing nodes above which OR-Tools' parallel cheapest insertion is too slow for a first
#: solution (measured: 0.5-2 s at 473 nodes, none within 8 s at 1793): start from a hint instead.
PCI_MAX_NODES = 600
#: Seconds per routing node^2 parallel cheapest insertion needs (none within 0.5 s at 473 nodes).
PCI_S_PER_NODE2 = 4e-6


def _overhead_s(n_nodes: int) -> float:
    """A guess, before anything is built, at the seconds OR-Tools' setup takes (the matrix handed
    over, the model built and closed): measured about 1 s at 1793 routing nodes, 0.05 s at 473.
    Only decides whether to build at all; the time limit is set from the setup as measured."""
    return 0.05 + 3e-7 * n_nodes * n_nodes


#: Most of the time left the port-level model's guessed setup may take (else: the job level).
SETUP_SHARE = 0.75
#: Seconds kept after OR-Tools' time limit, fixed and in proportion to the limit: its overshoot of
#: the limit (0.7 s past a 4.8 s limit at 300 jobs on a busy machine) and reading the route back.
AFTER_LIMIT_S = 0.05
AFTER_LIMIT_SHARE = 0.1


@register_planner("ortools")
@dataclass
class OrToolsPlanner(PeerPlanner):
    """OR-Tools routing on the port-level GTSP of the static port model (or, ``model="jobs"``, the
    job-level pickup-and-delivery model); the order is evaluated exactly.

    Parameters:
        model: "ports" (default: the approach-cell model ``ordering`` searches, a GTSP by
            disjunctions) or "jobs" (set-to-set distances between jobs, the older relaxation).
        k_near: as for ``ordering`` (the static port model's exact neighbourhood).
        max_memory: as for ``ordering`` (bytes of per-cell arrays and the static port model).
    """

    model: str = P.choice("ports", *MODELS)
    k_near: int = P.integer(12, 0, L.MAX_OBJECTS)
    max_memory: float = P.number(2e9, 0, open_lo=True)

    default_budget: ClassVar[Budget] = Budget(seconds=10.0)
    iteration_means: ClassVar[str] = "one OR-Tools solution (its solution_limit)"

    def plan(self, mdp: CleanupMDP, budget: Optional[Budget] = None) -> Plan:
        meter = self._start(budget, _import_ortools)
        budget = meter.budget

        def solve(sm, base, reserve, stats):
            ports = self._ports_fit(sm, mdp.world, meter, "the job-level model")
            if ports and budget.seconds is not None and (
                    _overhead_s(port_nodes(sm) + 2) > SETUP_SHARE * (meter.remaining() - reserve)):
                meter.cut("OR-Tools port-level model (its setup would not fit the time): the job-level model")
                ports = False
            stats["solver_model"] = "ports" if ports else "jobs"
            t = meter.clock()
            g = gtsp.build(sm) if ports else None
            n_nodes = g.n_nodes + 2 if ports else 2 + len(base)
            time_left = None
            if budget.seconds is not None:
                if meter.remaining() - reserve - _overhead_s(n_nodes) < 0.01:
                    meter.cut("OR-Tools (no time left for it): the start order")
                    return searched(stats, sm, base)

                def time_left():  # asked once the model is built: its setup is counted
                    left = meter.remaining() - reserve
                    secs = (left - AFTER_LIMIT_S) / (1 + AFTER_LIMIT_SHARE)
                    stats.update(ortools_setup_s=meter.clock() - t, ortools_limit_s=secs)
                    return secs
            if not ports:
                try:
                    order = solve_order(sm, None, budget.iterations, time_left, initial=base)
                except TidyplanError:  # no route within a short time limit
                    order = []
                if not order and len(base):
                    meter.cut("OR-Tools (no route within its time): the start order")
                    order = base
            else:
                hint = None
                secs = None if time_left is None else meter.remaining() - reserve - _overhead_s(n_nodes)
                if n_nodes > PCI_MAX_NODES or (secs is not None and secs < PCI_S_PER_NODE2 * n_nodes ** 2):
                    # too large (or too little time) for a first solution: the frame's start order
                    # (the better of the model's insertion and nearest-neighbour orders)
                    hint = gtsp.best_ports(g, sm, base)[1]
                    stats["ortools_start"] = f"hint ({stats.get('solver_start', 'start order')})"
                nodes, info = solve_gtsp(g, sm, None, budget.iterations, hint, time_left)
                stats.update(routing_nodes=info["routing_nodes"], gtsp_cost=info.get("objective"))
                try:
                    if nodes is None:
                        raise ValueError("no time left once the model was built")
                    order, entry, exit_ = gtsp.read_path(g, nodes)
                    stats["ports"] = {"entry": entry, "exit": exit_}
                except ValueError:  # no complete route within the time (penalised, dropped jobs)
                    meter.cut("OR-Tools (no complete route within its time): the start order")
                    order = base
            stats["solver_s"] = meter.clock() - t
            meter.tick(1)
            return searched(stats, sm, order)

        actions, stats = budgeted.peer_plan("ortools", mdp, meter, self.k_near, self.max_memory, solve)
        return Plan(actions, planner=self.name, optimal=False, stats=stats)

    def plan_fleet(self, fw, budget: Optional[Budget] = None) -> tuple:
        """A SPEC 9 fleet plan: OR-Tools' k-vehicle routing on the fleet routing model
        (``tidyplan.planners.peers.fleet_ortools``), executed by the fleet path layer. Returns
        ``(FleetPlan, stats)``; the runner judges it."""
        _import_ortools()  # the install hint before any work
        solve = functools.partial(solve_fleet_ortools, tools=(_import_ortools, _search_params, _solve_in_time))
        return plan_fleet_routes(self.name, fw, self.resolve_budget(budget), solve)
