"""The fleet ``ordering`` (issue 21 item 4): its plans are judged valid and never worse than the
fleet greedy's, it follows the one budget contract (an injected clock), the baseline's ``orders``
hook executes a given assignment, and ``tidyplan run --planner ordering`` runs a fleet file."""

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.budget import grace_seconds
from tidyplan.errors import TidyplanError
from tidyplan.fleet.baseline import fleet_baseline
from tidyplan.fleet.judge import judge
from tidyplan.planners.ordering import OrderingPlanner

from test_fleet_baseline import _random_fleet, corridor
from test_fleet_run import FLEET_SMALL, run_json
from test_ordering_budget import FakeClock



@pytest.mark.parametrize("collisions", ["ignore", "avoid"])
def test_never_worse_than_the_fleet_greedy_and_judged_valid(collisions):
    rng = np.random.default_rng(8)
    n_ok = better = 0
    for _ in range(25):
        try:
            fw = _random_fleet(rng, collisions)
            greedy = judge(fw, fleet_baseline(fw))
        except (tp.ScenarioError, tp.PlannerRefusedError):
            continue  # a deadlock no repair resolves: no greedy floor to compare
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
