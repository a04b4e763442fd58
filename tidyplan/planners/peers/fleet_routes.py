"""What the fleet peers (``ortools``, ``pyvrp`` on a SPEC 9 instance) share: the routing model,
reading a solver's routes back as trips, and the budgeted frame around one solve.

**The model** is the static model the fleet ``ordering`` prices (``tidyplan.fleet.bound.
static_tables``: set-to-set static distances, objects not blocking, collisions ignored). Its
locations are the robots' starts, the objects and the receptacles; a toss object is one stop at its
object (service ``t_toss``), a place object a pickup at its object and a delivery at its receptacle
(service ``t_pick`` each, one unit of the basket). Robot ``r`` drives ``s_per_cell[r]`` seconds a
cell; routes are open (they end at the last stop, free).

**Execution**: a solver's route per robot is read back as trips (``route_trips``) and executed by
the fleet baseline's machinery (``fleet_baseline(orders=...)``: the same legs, waits and SIPP paths
as the fleet ``ordering``), then judged by ``tidyplan.fleet.judge``. So the peers' figures are the
judge's, on the same path layer as every other fleet planner.

**The budget** is the one contract, ``s + max(0.05 s, 5% of s)``, setup and path layer included:
the solver's time limit is what is left after building the model, less the path layer's guessed
time (``execution_estimate_s``) and a margin for the solver overshooting its limit. Where that guess
alone exceeds the time left (``avoid`` on a large floor: the contract cannot be kept), the solver
gets half of what is left, and the cut says so.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from tidyplan.budget import Budget, BudgetMeter
from tidyplan.fleet.baseline import fleet_baseline
from tidyplan.fleet.bound import StaticTables, static_tables
from tidyplan.fleet.judge import FleetResult, judge
from tidyplan.fleet.plan import FleetPlan
from tidyplan.fleet.world import FleetWorld

#: One route step: ("toss", i), ("pickup", i) or ("delivery", i) for object i.
Step = tuple[str, int]

#: Seconds per floor cell per leg the path layer takes (measured on the 100x100 fleet.yaml floor,
#: a 2-core machine at load 3-7: 2-6 ms a leg under ``avoid``, the numba safe-interval search, and
#: 5-17 ms under ``ignore``, one distance field; both kept at the larger), for the reserve kept for
#: executing the routes.
AVOID_S_PER_CELL_LEG = 2e-6
IGNORE_S_PER_CELL_LEG = 2e-6
#: Cells standing for "no way" in the model (solvers want finite integers).
UNREACHABLE = 1e7
#: Share of the time left for the solver that its time limit takes (the rest: its overshoot and
#: reading the routes back).
SOLVER_SHARE = 0.9
#: The least seconds a solver is given, even when the path layer's guess leaves less.
MIN_SOLVER_S = 0.02
#: Share of the time left the solver gets when the path layer's guess alone exceeds it (under
#: ``avoid`` on large floors): the budget is overrun either way, and a route from no search at all
#: (the fallback) was 28-40% worse than greedy on fleet.yaml.
OVERRUN_SHARE = 0.5


@dataclass(frozen=True)
class RoutingModel:
    """The fleet routing model of the module docstring.

    Attributes:
        dist: float[L, L] static cells between locations: robots' starts (0..k-1), objects
            (k..k+n-1), receptacles (k+n..); into a start it is 0 (routes are open).
        toss: bool[n]; obj_loc[n], rec_loc[n]: each object's location and its receptacle's.
        t_toss, t_pick: handling seconds; s_per_cell: float[k]; capacity: int[k].
    """

    dist: np.ndarray
    toss: np.ndarray
    obj_loc: np.ndarray
    rec_loc: np.ndarray
    t_toss: float
    t_pick: float
    s_per_cell: np.ndarray
    capacity: np.ndarray

    @property
    def n_robots(self) -> int:
        return len(self.s_per_cell)

    @property
    def n_objects(self) -> int:
        return len(self.toss)


def routing_model(fw: FleetWorld, tab: Optional[StaticTables] = None) -> RoutingModel:
    """The ``RoutingModel`` of ``fw`` on its static tables (``static_tables(fw)`` if not given)."""
    tab = tab if tab is not None else static_tables(fw)
    wd = fw.world
    k, n, m = fw.n_robots, fw.n_objects, len(wd.rec_cell)
    L = k + n + m
    D = np.zeros((L, L))
    S, O, R = slice(0, k), slice(k, k + n), slice(k + n, L)
    D[S, O], D[S, R] = tab.start_obj, tab.start_rec
    D[O, O], D[O, R] = tab.obj_obj, tab.obj_rec
    D[R, O], D[R, R] = tab.rec_obj, tab.rec_rec
    D[~np.isfinite(D)] = UNREACHABLE  # no route uses it (every job is reachable: the scenario is feasible)
    D[:, S] = 0.0  # open routes: ending is free
    np.fill_diagonal(D, 0.0)
    return RoutingModel(dist=D, toss=np.asarray(wd.obj_toss, dtype=bool), obj_loc=k + np.arange(n),
                        rec_loc=k + n + np.asarray(wd.obj_rec, dtype=np.int64), t_toss=float(wd.t_toss),
                        t_pick=float(wd.t_pick), s_per_cell=np.asarray(fw.s_per_cell, dtype=float),
                        capacity=np.asarray(fw.capacity, dtype=np.int64))


def route_trips(route: list[Step], capacity: int) -> list[list[int]]:
    """A robot's route as the trips ``fleet_baseline(orders=...)`` executes: the objects picked,
    in route order, cut where the route has delivered every place object of the trip so far, and
    where the trip holds ``capacity`` objects (the baseline counts a toss in its trip)."""
    trips: list[list[int]] = []
    cur: list[int] = []
    open_: set[int] = set()
    for kind, i in route:
        if kind == "delivery":
            open_.discard(i)
            if cur and not open_:
                trips.append(cur)
                cur = []
            continue
        if len(cur) == capacity:
            trips.append(cur)
            cur, open_ = [], set()
        cur.append(int(i))
        if kind == "pickup":
            open_.add(int(i))
    if cur:
        trips.append(cur)
    return trips


def fallback_routes(model: RoutingModel) -> list[list[Step]]:
    """The routes used when a solver found none in its time: a nearest-neighbour tour over the
    objects from robot 0's start, cut into k runs of about equal length, each cut into trips of
    its robot's basket (pick them, then deliver them)."""
    n, k = model.n_objects, model.n_robots
    left, at, tour = set(range(n)), 0, []
    while left:
        i = min(left, key=lambda j: (model.dist[at, model.obj_loc[j]], j))
        tour.append(i)
        left.remove(i)
        at = int(model.obj_loc[i])
    routes = []
    for r, part in enumerate(np.array_split(np.asarray(tour, dtype=np.int64), k)):
        c, route = int(model.capacity[r]), []
        for a in range(0, len(part), c):
            trip = [int(i) for i in part[a:a + c]]
            route += [("toss" if model.toss[i] else "pickup", i) for i in trip]
            route += [("delivery", i) for i in trip if not model.toss[i]]
        routes.append(route)
    return routes


def execute_routes(fw: FleetWorld, routes: list[list[Step]], who: str) -> tuple[FleetPlan, FleetResult]:
    """(plan, judged result) of one route per robot, executed by the fleet baseline's path layer.
    Raises what the path layer raises (a deadlock: ``PlannerRefusedError``) or the judge's error."""
    orders = [route_trips(r, int(fw.capacity[q])) for q, r in enumerate(routes)]
    plan = fleet_baseline(fw, who=who, orders=orders)
    return plan, judge(fw, plan, planner=who)


def execution_estimate_s(fw: FleetWorld) -> float:
    """A guess at the seconds the path layer takes to execute a fleet's routes (see the constants)."""
    legs = fw.n_objects + int((~fw.world.obj_toss).sum())  # a leg per pick, at most one per delivery
    per = AVOID_S_PER_CELL_LEG if (fw.collisions == "avoid" and fw.n_robots > 1) else IGNORE_S_PER_CELL_LEG
    return legs * fw.world.width * fw.world.height * per


#: A solver of the frame: (model, fleet world, meter, seconds for its search as a function asked once
#: its model is built, stats) -> one route per robot, or None when it found none.
Solver = Callable[[RoutingModel, FleetWorld, BudgetMeter, Callable[[], Optional[float]], dict],
                  Optional[list[list[Step]]]]


def plan_fleet_routes(name: str, fw: FleetWorld, budget: Budget, solve: Solver) -> tuple[FleetPlan, dict]:
    """The frame of a fleet peer: build the model, let ``solve`` search for what the budget leaves
    after the path layer's reserve, execute its routes and judge them. Returns ``(FleetPlan,
    stats)`` with ``stats["budget"]`` the meter's report, ``t_total`` the judged objective."""
    meter = budget.start()
    stats: dict = {}
    t = meter.clock()
    model = routing_model(fw)
    stats["model_s"] = meter.clock() - t
    reserve = execution_estimate_s(fw)
    stats["execution_reserve_s"] = reserve

    def time_left() -> Optional[float]:
        if budget.seconds is None:
            return None
        left = SOLVER_SHARE * (meter.remaining() - reserve)
        if left < MIN_SOLVER_S:  # the path layer alone would overrun: the contract cannot be kept
            left = max(MIN_SOLVER_S, OVERRUN_SHARE * SOLVER_SHARE * meter.remaining())
            meter.cut(f"{name}'s search (the path layer's guessed {reserve:.1f} s exceed the time left): "
                      f"{left:.2f} s for the solver")
        return left

    t = meter.clock()
    routes = solve(model, fw, meter, time_left, stats) if fw.n_objects else [[] for _ in range(fw.n_robots)]
    stats["solver_s"] = meter.clock() - t
    if routes is None:
        meter.cut(f"{name} (no solution within its time): a nearest-neighbour tour split among the robots")
        routes = fallback_routes(model)
    t = meter.clock()
    plan, res = execute_routes(fw, routes, name)
    stats["execution_s"] = meter.clock() - t
    stats.update(routes=[[f"{k}({i})" for k, i in r] for r in routes], t_total=res.t_total, budget=meter.report())
    return plan, stats

