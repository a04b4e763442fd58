"""``pyvrp`` on a fleet (SPEC 9, issue 21 item 5): PyVRP's iterated local search on the fleet
routing model (``tidyplan.planners.peers.fleet_routes``).

One vehicle type per robot (one vehicle, its start as both start and end depot: edges into a depot
are free, so routes are open), its basket as the capacity; a toss object is a client (service
``t_toss``), a place object a shipment from its object to its receptacle (service ``t_pick`` at
both, amount 1). Durations are tenths of seconds of the robot's own drive (a profile per distinct
speed). PyVRP minimises a sum (here of the routes' durations, ``objective: sum``'s figure); for
``makespan`` it is bisected on the shift duration: a first solve without a limit gives an upper
end, each probe with ``shift_duration = T`` either finds a feasible solution (its longest route
becomes the upper end) or not (``T`` becomes the lower end, from the fleet bound), within slices
of the time the frame leaves.
"""

from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from tidyplan.budget import BudgetMeter
from tidyplan.errors import TidyplanError
from tidyplan.fleet.bound import fleet_lower_bound
from tidyplan.fleet.world import FleetWorld
from tidyplan.planners.peers.fleet_routes import RoutingModel, Step, fallback_routes

MS = 10  # PyVRP wants integers: tenths of seconds (in milliseconds its load penalty stayed too weak: the
#      60-object fleet.yaml had no feasible solution within 6 s; in tenths it has)
#: Solves the makespan bisection plans for (the first, unlimited one included).
PROBES = 6
#: Share of the search time the first (unlimited) solve gets; the probes share the rest equally
#: (the first solve must find a feasible solution: with a sixth of 10 s on the 60-object fleet.yaml
#: it found none).
FIRST_SHARE = 0.4
#: Seconds per routing location squared PyVRP takes before its time limit counts (its first local
#: search: 1.4-1.5 s at 72 locations and 60 objects under a 0.1 s limit, a 2-core machine at load 6).
#: When the time left is below it, the frame's fallback routes are used instead (a cut).
SETUP_S_PER_LOC2 = 3e-4
#: The bisection stops once its interval is this share of the upper end.
BISECT_TOL = 0.005


def import_pyvrp():
    """The ``pyvrp`` module, or a one-line ``TidyplanError`` saying how to install it."""
    try:
        import pyvrp
        import pyvrp.stop  # noqa: F401
    except ImportError:
        raise TidyplanError("the pyvrp planner needs PyVRP: pip install pyvrp (or tidyplan[pyvrp])") from None
    return pyvrp


def build_model(pyvrp, model: RoutingModel, shift_ms: Optional[int] = None):
    """The ``pyvrp.Model`` of ``model`` (every vehicle's shift at most ``shift_ms``), and per client
    and per shipment the object it is."""
    m = pyvrp.Model()
    k, n = model.n_robots, model.n_objects
    L = model.dist.shape[0]
    locs = [m.add_location(0, 0) for _ in range(L)]  # coordinates unused: every edge is given
    speeds = sorted({float(s) for s in model.s_per_cell})
    profiles = {s: m.add_profile() for s in speeds} if len(speeds) > 1 else {speeds[0]: None}
    depots = [m.add_depot(locs[r]) for r in range(k)]
    for r in range(k):
        kw = {} if shift_ms is None else {"shift_duration": int(shift_ms)}
        m.add_vehicle_type(1, capacity=int(model.capacity[r]), start_depot=depots[r], end_depot=depots[r],
                           unit_distance_cost=0, unit_duration_cost=1, profile=profiles[float(model.s_per_cell[r])],
                           **kw)
    clients, shipments = [], []
    for i in range(n):
        if model.toss[i]:
            m.add_client(locs[int(model.obj_loc[i])], delivery=0, pickup=0, service_duration=int(round(model.t_toss * MS)))
            clients.append(i)
        else:
            t = int(round(model.t_pick * MS))
            m.add_shipment(locs[int(model.obj_loc[i])], locs[int(model.rec_loc[i])], pickup_service_duration=t,
                           delivery_service_duration=t, amount=1)
            shipments.append(i)
    for s, prof in profiles.items():
        T = np.round(s * model.dist * MS).astype(np.int64)
        for a in range(L):
            for b in range(L):
                if a != b:
                    m.add_edge(locs[a], locs[b], distance=int(T[a, b]), duration=int(T[a, b]), profile=prof)
    return m, clients, shipments


def _routes(sol, k: int, clients: list, shipments: list) -> list[list[Step]]:
    out: list[list[Step]] = [[] for _ in range(k)]
    for rt in sol.routes():
        r = int(rt.vehicle_type())
        for a in rt:
            if a.is_client():
                out[r].append(("toss", clients[a.idx]))
            elif a.is_pickup():
                out[r].append(("pickup", shipments[a.idx]))
            elif a.is_delivery():
                out[r].append(("delivery", shipments[a.idx]))
    return out


def initial_solution(pyvrp, data, routes: list[list[Step]], clients: list, shipments: list):
    """The ``pyvrp.Solution`` of ``routes`` (the frame's fallback routes: trips that fit the
    baskets, so it is feasible), the local search's start."""
    A, T = pyvrp.Activity, pyvrp.ActivityType
    c_of = {i: a for a, i in enumerate(clients)}
    s_of = {i: a for a, i in enumerate(shipments)}
    out = []
    for r, route in enumerate(routes):
        if not route:
            continue
        acts = [A(T.CLIENT, c_of[i]) if kind == "toss" else A(T.PICKUP if kind == "pickup" else T.DELIVERY, s_of[i])
                for kind, i in route]
        out.append(pyvrp.Route(data, acts, r))
    return pyvrp.Solution(data, out)


def _longest(sol) -> int:
    return max((int(rt.duration()) for rt in sol.routes()), default=0)


def solve_fleet_pyvrp(model: RoutingModel, fw: FleetWorld, meter: BudgetMeter,
                      time_left: Callable[[], Optional[float]], stats: dict) -> Optional[list[list[Step]]]:
    """One route per robot from PyVRP on ``model`` (see the module docstring), each solve starting
    from a feasible solution (the frame's fallback routes, then the best so far); None when it found
    no feasible solution within its time."""
    pyvrp = import_pyvrp()
    from pyvrp.stop import MaxIterations, MaxRuntime

    k = model.n_robots
    seed = int(stats.get("seed", 0)) % 2**32  # PyVRP's generator takes 32 bits
    iters = meter.budget.iterations
    first = time_left()
    bisect = fw.objective == "makespan"
    slices = PROBES if bisect else 1

    def stop(secs: Optional[float]):
        if secs is None:
            return MaxIterations(max(1, (iters or 1000 * slices) // slices))
        return MaxRuntime(max(0.005, secs))

    t_search0 = meter.clock()
    setup = SETUP_S_PER_LOC2 * model.dist.shape[0] ** 2
    stats["pyvrp_setup_guess_s"] = setup
    if first is not None and first < setup:
        meter.cut("pyvrp (its setup would not fit the time left)")
        return None
    if first is not None:
        first -= setup
    m, clients, shipments = build_model(pyvrp, model)
    start = initial_solution(pyvrp, m.data(), fallback_routes(model), clients, shipments)
    res = m.solve(initial_solution=start, stop=stop(None if first is None else (FIRST_SHARE * first if bisect else first)), seed=seed,
                  display=False)
    meter.tick(int(res.num_iterations))
    if not res.is_feasible():
        return None
    best = res.best
    probes = [{"shift_s": None, "feasible": True, "longest_s": _longest(best) / MS}]
    if bisect:
        lo = int(fleet_lower_bound(fw, quick=True).makespan * MS * 0.999)  # the bound: no shorter shift is feasible
        hi = _longest(best)
        per = None if first is None else (1 - FIRST_SHARE) * first / (PROBES - 1)
        while hi - lo > BISECT_TOL * hi and len(probes) < PROBES:
            if iters is not None and meter.iterations >= iters:
                break
            if per is not None:
                left = meter.remaining() - stats.get("execution_reserve_s", 0.0)
                if left < 0.5 * per:
                    meter.cut("pyvrp's bisection (the budget's time was spent)")
                    break
                per_now = min(per, left)
            T = (lo + hi) // 2
            mt, _, _ = build_model(pyvrp, model, shift_ms=T)
            got = mt.solve(initial_solution=initial_solution(pyvrp, mt.data(), _routes(best, k, clients, shipments),
                                                             clients, shipments), stop=stop(None if per is None else per_now), seed=seed, display=False)
            meter.tick(int(got.num_iterations))
            ok = got.is_feasible() and _longest(got.best) <= T
            probes.append({"shift_s": T / MS, "feasible": bool(ok), "longest_s": _longest(got.best) / MS})
            if ok:
                best, hi = got.best, _longest(got.best)
            else:
                lo = T
    stats.update(pyvrp_probes=probes, pyvrp_search_s=meter.clock() - t_search0)
    return _routes(best, k, clients, shipments)
