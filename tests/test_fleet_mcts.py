"""The fleet ``mcts`` (issue 21 item 4): UCT over the event-driven joint tree reaches the exact
reference's optimum on tiny fleets, its plans are judged valid and never worse than the fleet
greedy's, it follows the one budget contract (an injected clock), and ``tidyplan run --planner
mcts`` runs a fleet file."""

import pytest

import tidyplan as tp
from tidyplan.budget import grace_seconds
from tidyplan.fleet.baseline import fleet_baseline
from tidyplan.fleet.judge import judge
from tidyplan.planners.mcts.planner import MCTSPlanner

from test_fleet_baseline import _fleets_with_a_greedy_floor
from test_ordering_budget import FakeClock
from test_fleet_run import FLEET_SMALL, run_json


def test_reaches_the_exact_optimum_on_tiny_fleets():
    """Six floors of at most four objects of benchmarks/bench_fleet_exact.py's 40 (both modes,
    both objectives), 300 iterations: the exact reference's optimum on each, judged valid; on some
    the fleet greedy is worse, so the search is what finds it."""
    from tidyplan.fleet.exact import fleet_exact
    from tidyplan.fleet.tiny import tiny_fleets

    floors = [fw for fw in tiny_fleets(0, 40, n_min=2, n_max=6, size=(3, 9)) if fw.n_objects <= 4][:6]
    assert {(fw.collisions, fw.objective) for fw in floors} == {(c, o) for c in ("ignore", "avoid")
                                                                for o in ("makespan", "sum")}
    beat_greedy = 0
    for fw in floors:
        plan, stats = MCTSPlanner().plan_fleet(fw, tp.Budget(iterations=300))
        res = judge(fw, plan)  # raises on an invalid plan
        assert res.t_total == pytest.approx(fleet_exact(fw)[1].t_total, abs=1e-6)
        assert stats["t_total"] == res.t_total and stats["iterations"] <= 300
        beat_greedy += res.t_total < judge(fw, fleet_baseline(fw)).t_total - 1e-9
    assert beat_greedy >= 2


@pytest.mark.parametrize("collisions", ["ignore", "avoid"])
def test_never_worse_than_the_fleet_greedy_and_judged_valid(collisions):
    n_ok = better = 0
    for fw, greedy in _fleets_with_a_greedy_floor(8, collisions, 12):
        plan, stats = MCTSPlanner().plan_fleet(fw, tp.Budget(iterations=40))
        res = judge(fw, plan)  # raises on an invalid plan
        assert res.t_total <= greedy.t_total + 1e-9 and stats["t_total"] == res.t_total
        assert sum(r.objects for r in res.robots) == fw.n_objects
        better += res.t_total < greedy.t_total - 1e-9
        n_ok += 1
    assert n_ok >= 8 and better >= 2


def test_deterministic_under_an_iterations_budget():
    fw = tp.FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    a, sa = MCTSPlanner().plan_fleet(fw, tp.Budget(iterations=15))
    b, sb = MCTSPlanner().plan_fleet(fw, tp.Budget(iterations=15))
    assert a == b and sa["nodes"] == sb["nodes"] and sa["iterations"] == 15


def test_the_budget_contract_with_an_injected_clock():
    """Every clock reading costs 1 ms (0.05 s budget) or 20 ms (1 s budget): the meter's used
    seconds stay within s + grace, greedy, every execution and every judgement included."""
    fw = tp.FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    greedy = judge(fw, fleet_baseline(fw)).t_total
    for secs, step in ((0.05, 1e-3), (1.0, 2e-2)):
        plan, stats = MCTSPlanner().plan_fleet(fw, tp.Budget(seconds=secs, clock=FakeClock(step)))
        assert stats["budget"]["used_s"] <= secs + grace_seconds(secs)
        assert judge(fw, plan).t_total <= greedy + 1e-9
    assert stats["iterations"] >= 1 and stats["budget"]["cut"]


def test_no_budget_left_after_the_greedy_floor_returns_greedy_with_a_cut():
    fw = tp.FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    plan, stats = MCTSPlanner().plan_fleet(fw, tp.Budget(seconds=1.0, clock=FakeClock(10.0)))
    assert plan == fleet_baseline(fw) and stats["chosen"] == "greedy" and stats["iterations"] == 0
    assert any("search" in c for c in stats["budget"]["cut"])


def test_run_planner_mcts_on_a_fleet_file(capsys):
    recs = run_json(capsys, FLEET_SMALL, "--planner", "mcts", "--episodes", "1", "--budget", "20it")
    g, m = (next(r for r in recs if r["planner"] == p) for p in ("greedy", "mcts"))
    assert m["valid"] and m["t_total"] <= g["t_total"] and m["makespan"] == m["t_total"]
    assert m["lower_bound"] == g["lower_bound"] <= m["t_total"] and m["stats"]["iterations"] == 20
