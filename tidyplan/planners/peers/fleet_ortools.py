"""``ortools`` on a fleet (SPEC 9, issue 21 item 5): OR-Tools' vehicle routing on the fleet
routing model (``tidyplan.planners.peers.fleet_routes``).

One vehicle per robot, each starting at its robot's start and ending at one shared dummy node
(free arcs into it: the routes are open); a time dimension whose transit is the robot's own
drive seconds plus the handling at the node left (milliseconds, no slack); for ``objective:
makespan`` a global span cost on it (the longest route's end, which is what OR-Tools offers for a
makespan) beside the arc costs, for ``sum`` the arc costs alone; a place object is a
pickup-and-delivery pair (same vehicle, pickup first) on a capacity dimension of the robots'
baskets, and a toss needs a free slot. Routes are trips, as the path layer executes them
(``fleet_routes.route_trips``): after a delivery comes another delivery or an empty basket, and a
trip's picks and tosses fit the basket (the path layer counts a toss in its trip). Parallel cheapest insertion, then guided local search for
the time the frame leaves (an iterations budget is its solution limit).
"""

from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from tidyplan.budget import BudgetMeter
from tidyplan.fleet.world import FleetWorld
from tidyplan.planners.peers.fleet_routes import RoutingModel, Step

MS = 1000  # OR-Tools wants integers: milliseconds
#: Weight of the longest route's end against the sum of the arc costs (``objective: makespan``).
SPAN_COEFFICIENT = 100


def _nodes(model: RoutingModel) -> list[Step]:
    """The routing nodes after the k starts: per object a toss, or a pickup then a delivery."""
    out: list[Step] = []
    for i in range(model.n_objects):
        out += [("toss", i)] if model.toss[i] else [("pickup", i), ("delivery", i)]
    return out


def _transits(model: RoutingModel, steps: list[Step]) -> tuple[np.ndarray, np.ndarray]:
    """(location of each node, handling seconds at each node): starts, job nodes, the end last."""
    k = model.n_robots
    loc = [r for r in range(k)] + [int(model.obj_loc[i] if kind != "delivery" else model.rec_loc[i])
                                   for kind, i in steps] + [0]
    service = [0.0] * k + [model.t_toss if kind == "toss" else model.t_pick for kind, _ in steps] + [0.0]
    return np.asarray(loc), np.asarray(service)


def solve_fleet_ortools(model: RoutingModel, fw: FleetWorld, meter: BudgetMeter,
                        time_left: Callable[[], Optional[float]], stats: dict, *, tools: tuple
                        ) -> Optional[list[list[Step]]]:
    """One route per robot from OR-Tools on ``model`` (see the module docstring); None when it
    found no solution within its time. ``tools``: the single-robot planner's ``(import_ortools,
    search_params, solve_in_time)`` (``ortools_planner``, which imports this module)."""
    _import_ortools, _search_params, _solve_in_time = tools
    pywrapcp, enums = _import_ortools()
    k = model.n_robots
    steps = _nodes(model)
    loc, service = _transits(model, steps)
    N = len(loc)
    end = N - 1
    manager = pywrapcp.RoutingIndexManager(N, k, list(range(k)), [end] * k)
    routing = pywrapcp.RoutingModel(manager)
    callbacks = {}
    for r in range(k):
        s = float(model.s_per_cell[r])
        if s not in callbacks:
            T = np.round((s * model.dist[np.ix_(loc, loc)] + service[:, None]) * MS).astype(np.int64)
            T[:, :k] = 0  # never into a start (each vehicle leaves its own)
            T[:, end] = np.round(service * MS).astype(np.int64)  # the last stop's handling, then free
            callbacks[s] = routing.RegisterTransitMatrix(T.tolist())
        routing.SetArcCostEvaluatorOfVehicle(callbacks[s], r)
    per_vehicle = [callbacks[float(model.s_per_cell[r])] for r in range(k)]
    horizon = int(min(2**62, (model.dist.max() * float(model.s_per_cell.max()) + model.t_toss + model.t_pick)
                      * MS * (N + 1)))
    routing.AddDimensionWithVehicleTransits(per_vehicle, 0, horizon, True, "time")
    time_dim = routing.GetDimensionOrDie("time")
    if fw.objective == "makespan":
        time_dim.SetGlobalSpanCostCoefficient(SPAN_COEFFICIENT)
    demand = [0] * k + [1 if kind == "pickup" else -1 if kind == "delivery" else 0 for kind, _ in steps] + [0]
    dem = routing.RegisterUnaryTransitVector(demand)
    routing.AddDimensionWithVehicleCapacity(dem, 0, [int(c) for c in model.capacity], True, "load")
    load = routing.GetDimensionOrDie("load")
    solver = routing.solver()
    for a, (kind, _) in enumerate(steps):
        idx = manager.NodeToIndex(k + a)
        if kind == "toss":
            load.CumulVar(idx).SetMax(int(model.capacity.max()) - 1)  # a toss needs a free slot
        elif kind == "delivery":
            p = manager.NodeToIndex(k + a - 1)
            routing.AddPickupAndDelivery(p, idx)
            solver.Add(routing.VehicleVar(p) == routing.VehicleVar(idx))
            solver.Add(time_dim.CumulVar(p) <= time_dim.CumulVar(idx))
    # the path layer counts a toss in its trip: picks and tosses since the basket was last empty
    # <= capacity (a delivery may reset the count; after one, only deliveries or an empty basket)
    c_max = int(model.capacity.max())
    trip = [0] * k + [-c_max if kind == "delivery" else 1 - c_max if kind == "toss" else 1 for kind, _ in steps] + [0]
    trip_cb = routing.RegisterUnaryTransitVector(trip)
    routing.AddDimensionWithVehicleCapacity(trip_cb, c_max, [int(c) for c in model.capacity], True, "trip")
    trips = routing.GetDimensionOrDie("trip")
    for a, (kind, _) in enumerate(steps):
        if kind == "toss":  # a toss ends its trip only with an empty basket (its slack adds the c_max back)
            idx = manager.NodeToIndex(k + a)
            empty = solver.IsEqualCstVar(load.CumulVar(idx), 0)
            solver.Add(trips.SlackVar(idx) >= c_max - c_max * empty)
    # trips as the path layer executes them: after a delivery, either another delivery or an empty basket
    deliveries = [manager.NodeToIndex(k + a) for a, (kind, _) in enumerate(steps) if kind == "delivery"]
    ends = [routing.End(r) for r in range(k)]
    for d in deliveries:
        then_delivers = solver.IsMemberVar(routing.NextVar(d), deliveries + ends)
        empties = solver.IsEqualCstVar(load.CumulVar(d), 1)
        solver.Add(then_delivers + empties >= 1)
    stats["routing_nodes"] = N
    params = _search_params(pywrapcp, enums, None, meter.budget.iterations)
    sol, searched = _solve_in_time(routing, params, time_left if meter.budget.seconds is not None else None)
    if not searched or sol is None:
        return None
    routes = []
    for r in range(k):
        route, idx = [], sol.Value(routing.NextVar(routing.Start(r)))
        while not routing.IsEnd(idx):
            route.append(steps[manager.IndexToNode(idx) - k])
            idx = sol.Value(routing.NextVar(idx))
        routes.append(route)
    stats["solver_objective_s"] = sol.ObjectiveValue() / MS
    meter.tick(1)
    return routes
