"""The fleet ``ordering`` (issue 21 item 4): its plans are judged valid and never worse than the
fleet greedy's, it follows the one budget contract (an injected clock), the baseline's ``orders``
hook executes a given assignment, and ``tidyplan run --planner ordering`` runs a fleet file."""

import dataclasses

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.budget import grace_seconds
from tidyplan.errors import TidyplanError
from tidyplan.fleet.baseline import fleet_baseline
from tidyplan.fleet.judge import judge
from tidyplan.planners.ordering import OrderingPlanner

from test_fleet_baseline import _random_fleet, corridor, _fleets_with_a_greedy_floor
from test_fleet_run import FLEET_SMALL, run_json
from test_ordering_budget import FakeClock



@pytest.mark.parametrize("collisions", ["ignore", "avoid"])
def test_never_worse_than_the_fleet_greedy_and_judged_valid(collisions):
    n_ok = better = 0
    for fw, greedy in _fleets_with_a_greedy_floor(8, collisions, 25):
        plan, stats = OrderingPlanner(seed=1).plan_fleet(fw, tp.Budget(iterations=300))
        res = judge(fw, plan)  # raises on an invalid plan
        assert res.t_total <= greedy.t_total + 1e-9 and stats["t_total"] == res.t_total
        assert sum(r.objects for r in res.robots) == fw.n_objects
        better += res.t_total < greedy.t_total - 1e-9
        n_ok += 1
    assert n_ok >= 15 and better >= 3


def test_deterministic_under_an_iterations_budget():
    fw = tp.FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    a, _ = OrderingPlanner(seed=4).plan_fleet(fw, tp.Budget(iterations=500))
    b, _ = OrderingPlanner(seed=4).plan_fleet(fw, tp.Budget(iterations=500))
    assert a == b


def test_the_budget_contract_with_an_injected_clock():
    """Every clock reading costs 1 ms (10 ms under the 1 s budget, which keeps the test short):
    the meter's used seconds stay within s + grace."""
    fw = tp.FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    greedy = judge(fw, fleet_baseline(fw)).t_total
    for secs, step in ((0.05, 1e-3), (1.0, 1e-2)):
        plan, stats = OrderingPlanner().plan_fleet(fw, tp.Budget(seconds=secs, clock=FakeClock(step)))
        assert stats["budget"]["used_s"] <= secs + grace_seconds(secs)
        assert judge(fw, plan).t_total <= greedy + 1e-9
    assert stats["rounds"] >= 1 and stats["chosen"] in ("search", "refine")
    assert stats["per_object_s"] > 0 and len(stats["executions"]) >= 2  # calibrated halfway, then executed


def test_no_budget_left_after_the_greedy_floor_returns_greedy_with_a_cut():
    fw = tp.FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    plan, stats = OrderingPlanner().plan_fleet(fw, tp.Budget(seconds=1.0, clock=FakeClock(10.0)))
    assert plan == fleet_baseline(fw) and stats["chosen"] == "greedy"
    assert any("search" in c for c in stats["budget"]["cut"])


def test_the_orders_hook_executes_the_given_assignment():
    """Two robots on the corridor: the given orders swap greedy's assignment, and are followed."""
    fw = corridor([(0, 0), (10, 0)], [((8, 0), "toss", "bin"), ((2, 0), "toss", "bin"), ((3, 0), "toss", "bin")],
                  capacity=2)
    plan = fleet_baseline(fw, orders=[[[0]], [[2, 1]]])
    picks = [[a - 9 for a in acts if isinstance(a, int) and a >= 9] for acts in plan.robots]
    assert picks == [[0], [2, 1]]
    assert judge(fw, plan).makespan > judge(fw, fleet_baseline(fw)).makespan
    with pytest.raises(TidyplanError, match="exactly one robot"):
        fleet_baseline(fw, orders=[[[0]], [[2]]])
    with pytest.raises(TidyplanError, match="a basket of 2"):
        fleet_baseline(fw, orders=[[[0, 1, 2]], []])


def test_run_planner_ordering_on_a_fleet_file(capsys):
    recs = run_json(capsys, FLEET_SMALL, "--planner", "ordering", "--episodes", "1", "--budget", "0.5s")
    g, o = (next(r for r in recs if r["planner"] == p) for p in ("greedy", "ordering"))
    assert o["valid"] and o["t_total"] <= g["t_total"] and o["makespan"] == o["t_total"]
    assert o["lower_bound"] == g["lower_bound"] <= o["t_total"] and o["stats"]["budget"]["within"] is not None


def test_reaches_the_exact_optimum_on_tiny_fleets():
    """The first ten floors of at most three objects of benchmarks/bench_fleet_exact.py's 40 (both
    modes, both objectives): ``ordering`` under 3000 iterations finds the exact reference's
    optimum on every one. Before its refine step it missed it on two of these (by 19.4% and 19.7%)."""
    from tidyplan.fleet.exact import fleet_exact
    from tidyplan.fleet.tiny import tiny_fleets

    floors = [fw for fw in tiny_fleets(0, 40, n_min=2, n_max=6, size=(3, 9)) if fw.n_objects <= 3][:10]
    assert {(fw.collisions, fw.objective) for fw in floors} == {(c, o) for c in ("ignore", "avoid")
                                                                for o in ("makespan", "sum")}
    for fw in floors:
        plan, _ = OrderingPlanner(seed=0).plan_fleet(fw, tp.Budget(iterations=3000))
        assert judge(fw, plan).t_total == pytest.approx(fleet_exact(fw)[1].t_total, abs=1e-6)


def test_the_static_pricer_prices_each_route_once():
    """Local search prices the same routes again and again (every rescan after a move, every
    round after a kick): ``_Pricer`` memoises a robot's route estimate, and the memo gives what
    pricing afresh gives. (Before the memo each call priced the route again.)"""
    from tidyplan.fleet import ordering as fo

    fw = tp.FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    pr = fo._Pricer(fw, fo.static_tables(fw))
    calls = []
    fresh = pr._robot
    pr._robot = lambda r, objs: calls.append((r, tuple(objs))) or fresh(r, objs)
    route = list(range(fw.n_objects))
    first = pr.robot(0, route)
    assert pr.robot(0, list(route)) == first == fresh(0, route) and calls == [(0, tuple(route))]
    assert pr.robot(1, route) == fresh(1, route) and len(calls) == 2


# -- the compiled route search (tidyplan.fleet.route_search) ------------------------------------
def _py_price(fw, tab, r, objs):
    """The route estimate written out in Python (the rule of ``_Pricer`` before it was compiled):
    trips of the robot's capacity, picks in order, then deliveries nearest receptacle first."""
    wd = fw.world
    s, c = float(fw.s_per_cell[r]), int(fw.capacity[r])
    t, at = 0.0, None
    for a in range(0, len(objs), c):
        trip = objs[a:a + c]
        for i in trip:
            d = tab.start_obj[r, i] if at is None else (tab.obj_obj[at[1], i] if at[0] == "o" else tab.rec_obj[at[1], i])
            t += s * d + (wd.t_toss if wd.obj_toss[i] else wd.t_pick)
            at = ("o", i)
        todo = sorted({int(wd.obj_rec[i]) for i in trip if not wd.obj_toss[i]})
        while todo:
            ds = [tab.obj_rec[at[1], m] if at[0] == "o" else tab.rec_rec[at[1], m] for m in todo]
            j = int(np.argmin(ds))
            m = todo.pop(j)
            t += s * ds[j] + sum(1 for i in trip if not wd.obj_toss[i] and wd.obj_rec[i] == m) * wd.t_pick
            at = ("m", m)
    return t


def _py_objective(fw, tab, routes):
    times = [_py_price(fw, tab, r, routes[r]) for r in range(len(routes))]
    mx, tot = max(times), sum(times)
    return (mx, tot) if fw.objective == "makespan" else (tot, mx)


def _static_fleets(n_floors, seed=5, n_objects=(3, 9)):
    """``_random_fleet``'s ignore-mode fleets (2-4 robots, baskets of 1-3) with objects in
    ``n_objects`` (at least three), and their static tables."""
    from tidyplan.fleet.bound import static_tables

    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n_floors:
        try:
            fw = _random_fleet(rng, "ignore", n_objects=n_objects, size=((6, 14), (5, 12)))
        except tp.ScenarioError:
            continue
        if fw.n_objects >= 3:
            out.append((fw, static_tables(fw)))
    return out


def _brute_neighbours(routes):
    """Every relocate, swap, 2-opt and 2-opt* candidate of ``routes``, written out plainly."""
    k = len(routes)
    for a in range(k):
        for p, i in enumerate(routes[a]):
            base = routes[a][:p] + routes[a][p + 1:]
            for b in range(k):
                src = base if b == a else routes[b]
                for q in range(len(src) + 1):
                    yield [(base if r == a else routes[r]) if r != b else src[:q] + [i] + src[q:] for r in range(k)]
                if b != a:
                    for q, j in enumerate(routes[b]):
                        new = [list(x) for x in routes]
                        new[a][p], new[b][q] = j, i
                        yield new
                        if b > a:
                            new = [list(x) for x in routes]
                            new[a], new[b] = routes[a][:p] + routes[b][q:], routes[b][:q] + routes[a][p:]
                            yield new
            for q in range(p + 2, len(routes[a]) + 1):
                yield [routes[r] if r != a else routes[a][:p] + routes[a][p:q][::-1] + routes[a][q:] for r in range(k)]


class _Iterations:
    """A budget view of ``n`` iterations (what ``descend`` reads)."""

    def __init__(self, n):
        self.n, self.used = n, 0

    def tick(self, m=1):
        self.used += m

    def exhausted(self):
        return self.used >= self.n

    def iterations_left(self):
        return self.n - self.used


def test_the_compiled_pricer_gives_the_python_rule():
    """``RouteTables.price`` (numba) equals the route estimate written out in Python on random
    routes of random fleets with baskets of 1-3."""
    from tidyplan.fleet.route_search import RouteTables

    rng = np.random.default_rng(2)
    for fw, tab in _static_fleets(12):
        rt = RouteTables(fw, tab)
        for _ in range(5):
            r = int(rng.integers(fw.n_robots))
            objs = [int(i) for i in rng.permutation(fw.n_objects)[:int(rng.integers(0, fw.n_objects + 1))]]
            assert rt.price(r, objs) == pytest.approx(_py_price(fw, tab, r, objs), abs=1e-9)


def test_the_descent_ends_at_a_local_optimum_and_never_worsens_the_estimate():
    """On random fleets of 8-14 objects (both objectives), ``descend`` from a random assignment
    returns routes whose estimate (priced in Python) is no worse than the start's, holding every
    object once, where no relocate, swap, 2-opt or 2-opt* candidate (enumerated in Python) is
    better. (Without its 2-opt* move the kernel fails this.)"""
    from tidyplan.fleet.route_search import RouteTables, descend

    rng = np.random.default_rng(4)
    checked = improved = 0
    for fw, tab in _static_fleets(14, n_objects=(8, 15)):
        for objective in ("makespan", "sum"):
            fw2 = dataclasses.replace(fw, objective=objective)
            start = [[] for _ in range(fw2.n_robots)]
            for i in rng.permutation(fw2.n_objects):
                start[int(rng.integers(fw2.n_robots))].append(int(i))
            got, priced = descend(RouteTables(fw2, tab), start, _Iterations(10**7), rng)
            assert sorted(i for r in got for i in r) == list(range(fw2.n_objects)) and priced > 0
            before, after = _py_objective(fw2, tab, start), _py_objective(fw2, tab, got)
            assert after <= tuple(x + 1e-9 for x in before)
            improved += after < tuple(x - 1e-9 for x in before)
            rt = RouteTables(fw2, tab)  # the compiled pricer (the test above checks it) keeps this fast
            for cand in _brute_neighbours(got):
                times = [rt.price(r, cand[r]) for r in range(fw2.n_robots)]
                v = (max(times), sum(times)) if objective == "makespan" else (sum(times), max(times))
                assert not (v[0] < after[0] - 1e-6 or (v[0] <= after[0] + 1e-6 and v[1] < after[1] - 1e-6)), cand
            checked += 1
    assert checked == 28 and improved >= 10


def test_the_descent_stops_at_its_iterations():
    """``descend`` prices no more candidates than its view allows (a budget of 7 ends it early)."""
    from tidyplan.fleet.route_search import RouteTables, descend

    fw, tab = _static_fleets(1, seed=11)[0]
    routes = [list(range(fw.n_objects))] + [[] for _ in range(fw.n_robots - 1)]
    view = _Iterations(7)
    _, priced = descend(RouteTables(fw, tab), routes, view, np.random.default_rng(0), chunk=3)
    assert priced == view.used and 7 <= priced < 7 + 3 * 2 * fw.n_objects * fw.n_robots


def test_the_split_of_a_tour_is_optimal_against_brute_force():
    """``split_tour`` (dynamic programming over cut points) gives the best estimate of every way to
    cut the tour into one consecutive segment per robot (robots in index order), enumerated."""
    import itertools

    from tidyplan.fleet import ordering as fo

    rng = np.random.default_rng(6)
    for fw, tab in _static_fleets(10, seed=9):
        for objective in ("makespan", "sum"):
            fw2 = dataclasses.replace(fw, objective=objective)
            pr = fo._Pricer(fw2, tab)
            tour = [int(i) for i in rng.permutation(fw2.n_objects)]
            k, n = fw2.n_robots, len(tour)
            best = min(_py_objective(fw2, tab, [tour[a:b] for a, b in zip((0,) + cuts, cuts + (n,))])
                       for cuts in itertools.combinations_with_replacement(range(n + 1), k - 1))
            got = fo.split_tour(pr, tour)
            assert [i for seg in got for i in seg] == tour and len(got) == k
            assert _py_objective(fw2, tab, got)[0] == pytest.approx(best[0], abs=1e-9)


def test_the_calibrated_estimate_adds_its_seconds_per_object():
    """``_Pricer.calibrate(d)`` adds ``d`` seconds per object to a route's estimate, also for a
    route priced (and memoised) before it, and ``calibrate(0)`` gives the static estimate back."""
    from tidyplan.fleet import ordering as fo

    fw = tp.FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    pr = fo._Pricer(fw, fo.static_tables(fw))
    route = list(range(fw.n_objects))[::2]
    plain = pr.robot(1, route)
    pr.calibrate(7.5)
    assert pr.robot(1, route) == pytest.approx(plain + 7.5 * len(route), abs=1e-9)
    pr.calibrate(0.0)
    assert pr.robot(1, route) == pytest.approx(plain, abs=1e-9)
