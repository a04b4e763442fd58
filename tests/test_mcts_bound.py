"""mcts on the static port model carries a certified lower bound, as ordering does (issue 10)."""

from pathlib import Path

import pytest

import tidyplan as tp
from tidyplan.planners.base import Budget
from tidyplan.planners.mcts.planner import MCTSPlanner

GOLDEN = Path(__file__).parent / "data" / "golden"


def _scenario(name="golden-05.yaml"):
    (sc,) = tp.load_instances(GOLDEN / name)
    return sc


@pytest.mark.parametrize("budget", [Budget(iterations=50), Budget(seconds=1.0)])
def test_static_mcts_bound_is_below_the_replayed_plan(budget):
    sc = _scenario()
    world = tp.World.from_scenario(sc)
    plan = MCTSPlanner(model="static").plan(tp.CleanupMDP(world), budget)
    st = plan.stats
    t_total = tp.simulate(world, plan.actions).t_total
    assert st["model"] == "static"
    assert st["lower_bound_method"]
    assert 0.0 < st["lower_bound"] <= t_total + 1e-6
    assert st["lower_bound"] >= world.t_handling  # travel bound >= 0
    assert 0.0 <= st["gap_to_lower_bound"] < 1.0
    assert "port_bound" in st


def test_static_mcts_bound_keeps_the_better_bound():
    """The port LP is tried after the assignment relaxation; the better one is kept."""
    world = tp.World.from_scenario(_scenario("golden-08.yaml"))
    st = MCTSPlanner(model="static").plan(tp.CleanupMDP(world), Budget(iterations=30)).stats
    assert st["lower_bound"] >= st["port_bound"]["lower_bound_cells"] * world.s_per_cell + world.t_handling - 1e-6


def test_no_bound_with_zero_share_nor_on_the_exact_model():
    world = tp.World.from_scenario(_scenario())
    st = MCTSPlanner(model="static", bound_share=0.0).plan(tp.CleanupMDP(world), Budget(iterations=30)).stats
    assert "lower_bound" not in st
    st = MCTSPlanner(model="exact").plan(tp.CleanupMDP(world), Budget(iterations=30)).stats
    assert "lower_bound" not in st


def test_record_carries_the_bound():
    sc = _scenario()
    rec = tp.execute(tp.RunTask(sc, "mcts", "mcts", {"model": "static"}, {"iterations": 50, "seconds": None}, "i=50"))
    assert rec.lower_bound is not None and rec.bound_method
    assert rec.lower_bound <= rec.t_total + 1e-6
    assert rec.certified_gap == pytest.approx((rec.t_total - rec.lower_bound) / rec.t_total)
