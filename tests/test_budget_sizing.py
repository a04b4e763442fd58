"""Budget sizing after the quick legs got cheap (issue 20): each stage is priced by what it repeats.

Fake clocks only (tests/test_evaluate_scale.py's ``WorkClock``): a step that cannot be interrupted
is charged on the clock, so the sizing rules are checked without timing anything."""

from __future__ import annotations

import pytest

import tidyplan as tp
import tidyplan.search.budgeted as budgeted
from tidyplan.search.evaluate import evaluator_for
from test_evaluate_scale import FakeClock, _scale_floor, _work_clocked

#: Cells the quick fallback plan's legs touch on the 120x120/300 floor.
QUICK_CELLS = 217225


def _charge_insertion(monkeypatch, clock, seconds: float) -> None:
    """The fallback's insertion order (its setup) charged ``seconds`` on ``clock``."""
    insertion = budgeted.insertion

    def charged_insertion(*a, **k):
        clock.t += seconds
        return insertion(*a, **k)

    monkeypatch.setattr(budgeted, "insertion", charged_insertion)


def test_the_quick_plans_price_is_its_legs_not_the_first_plans_setup(monkeypatch):
    """The insertion order (1.0 s here on the clock) is made once; only the quick legs (0.2 s) are
    repeated by a later quick plan, so only they price it (``fallback_s``, the final plan's reserve).
    Before, the setup was timed with the legs and every later stage was over-priced 5x."""
    world = _scale_floor(120, 300)
    clock = _work_clocked(monkeypatch, 0.2 / QUICK_CELLS)
    _charge_insertion(monkeypatch, clock, 1.0)
    ev = evaluator_for(tp.CleanupMDP(world))
    meter = tp.Budget(seconds=10.0, clock=clock).start()
    stats: dict = {}
    inc, _, reserve = budgeted.fallback(world, ev, meter, stats)
    assert inc is not None
    assert 0.2 <= stats["fallback_s"] < 0.3, stats
    assert stats["first_plan_s"] >= 1.2, stats
    assert reserve < 0.5, reserve


def test_greedy_is_priced_by_its_cells_times_jobs_not_only_by_the_quick_legs(monkeypatch):
    """A quick plan of 1 ms no longer says greedy is cheap (greedy scales with cells x jobs: 0.89 s
    against a 0.18 s quick plan on 400x400/1000). At 9e-9 s per cell x job greedy costs 0.039 s on
    120x120/300, over half of a 0.05 s budget: refused (before: priced 2.5 ms and run)."""
    world = _scale_floor(120, 300)
    ran = []
    monkeypatch.setattr(budgeted, "baseline_actions", lambda mdp: ran.append(1))
    meter = tp.Budget(seconds=0.05, clock=FakeClock(1e-6)).start()
    stats = {"fallback_s": 0.001}
    assert budgeted.greedy_floor(tp.CleanupMDP(world), meter, stats) is None
    assert not ran and "greedy_floor" not in stats
    assert any(c.startswith("greedy's plan as the floor") for c in meter.cuts), meter.cuts


def test_the_octile_search_reuses_the_fallbacks_insertion_order(monkeypatch):
    """On the octile model the fallback's plan is already the insertion order: the search starts
    from it instead of rebuilding it (a thousand-job insertion took 0.6 s of a 2 s budget)."""
    import tidyplan.planners.ordering as ordering

    world = _scale_floor(120, 300)
    clock = _work_clocked(monkeypatch, 0.2 / QUICK_CELLS, step=1e-2)  # 10 ms a read keeps the search short
    calls = []
    insertion = ordering.insertion

    def counted(*a, **k):
        calls.append(1)
        return insertion(*a, **k)

    monkeypatch.setattr(ordering, "insertion", counted)
    planner = tp.make_planner("ordering", max_memory=2e6)  # the static model does not fit: octile
    plan = planner.plan(tp.CleanupMDP(world), tp.Budget(seconds=3.0, clock=clock))
    assert plan.stats["model"] == "octile"
    assert not calls
    assert tp.simulate(world, plan.actions).t_total == pytest.approx(plan.stats["t_total"], abs=1e-6)


def test_the_port_lagrangians_first_iteration_fits_where_its_price_does(monkeypatch):
    """Issue 20 at 1000x1000/1000, 10 s: 2.8 s were left before the search, the first port
    Lagrangian iteration was priced 1.06 s and its share was 0.83 s, so it got exactly its price,
    less the setup's milliseconds, and never started (the octile bound instead). Here the
    iteration is priced (and charged on the clock) 4 s of a 10 s budget, over the bound's share but
    well within the time left: it must run, be the bound, and the contract must hold."""
    import tidyplan.planners.ordering as ordering
    from tidyplan.budget import grace_seconds
    from tidyplan.search.bounds.lagrangian import PortLagrangian

    price = 4.0
    monkeypatch.setattr(budgeted, "FALLBACK_WORK", 0.0)  # the large-floor path: the bound before the search
    monkeypatch.setattr(ordering, "_lagrangian_s", lambda n, P: price)
    clock = FakeClock(1e-2)  # 10 ms a read keeps the search short
    value = PortLagrangian.value

    def charged_value(self):
        clock.t += price
        return value(self)

    monkeypatch.setattr(PortLagrangian, "value", charged_value)
    world = _scale_floor(80, 30)
    planner = tp.make_planner("ordering", bound="lagrangian", exact_max_s=0.0)
    plan = planner.plan(tp.CleanupMDP(world), tp.Budget(seconds=10.0, clock=clock))
    st = plan.stats
    cuts = st["budget"]["cut"]
    assert st["model"] == "ports", cuts
    assert not any("first iteration" in c for c in cuts), cuts
    assert st["lower_bound_method"].startswith("port Lagrangian"), st["lower_bound_method"]
    assert st["port_bound"]["rounds"] >= 1
    res = tp.simulate(world, plan.actions)
    assert res.t_total == pytest.approx(st["t_total"], abs=1e-6)
    assert st["lower_bound"] <= res.t_total + 1e-6
    assert st["budget"]["used_s"] <= 10.0 + grace_seconds(10.0), cuts


def test_a_static_model_over_max_memory_says_what_it_needs_and_what_it_may_have():
    """At 2000x2000/2000 the static model's cut said only "over max_memory". Its dense table needs
    9 n^2 P^2 bytes (2.30 GB at n = 2000, P = 8), whatever ``k_near``; the cut now names the need
    and the room (max_memory less the exact evaluation's bytes), so a user knows what to raise."""
    world = _scale_floor(80, 30)
    floor_b, model_b = budgeted.memory_estimate(world)
    limit = floor_b + model_b - 1  # one byte short
    planner = tp.make_planner("ordering", max_memory=limit)
    plan = planner.plan(tp.CleanupMDP(world), tp.Budget(seconds=2.0, clock=FakeClock(1e-2)))
    cuts = plan.stats["budget"]["cut"]
    assert plan.stats["model"] == "octile"
    want = f"needs {model_b / 1e9:.3g} GB, {(limit - floor_b) / 1e9:.3g} GB left of max_memory={limit:.3g}"
    assert any(want in c for c in cuts), cuts


@pytest.mark.parametrize("name", ["ordering", "lkh"])
def test_a_first_plan_that_leaves_no_time_for_another_is_returned_with_its_octile_bound(name, monkeypatch):
    """2000x2000/2000 at 10 s: the first plan (setup and quick legs) ended at 9.9 s and left 0.1 s,
    less than one more quick plan (2.9 s). The run went on to greedy's price, the model, the
    search's setup and the octile bound, and ended at 11.2 s, over the contract, with the first
    plan. Here the first plan's setup (1.6 s) and legs (0.3 s) leave 0.1 s of 2 s: nothing else is
    started (no model), the plan is the first one within the contract, and ``ordering`` still
    certifies it with the octile bound, whose setup fits the time left and the grace."""
    pytest.importorskip({"lkh": "elkai"}.get(name, "numpy"))
    from tidyplan.budget import grace_seconds

    world = _scale_floor(120, 300)
    clock = _work_clocked(monkeypatch, 0.3 / QUICK_CELLS)
    _charge_insertion(monkeypatch, clock, 1.6)
    built = []
    monkeypatch.setattr(budgeted, "build_static", lambda *a, **k: built.append(1))
    plan = tp.make_planner(name).plan(tp.CleanupMDP(world), tp.Budget(seconds=2.0, clock=clock))
    st = plan.stats
    cuts = st["budget"]["cut"]
    res = tp.simulate(world, plan.actions)
    assert res.valid and res.t_total == pytest.approx(st["t_total"], abs=1e-6)
    assert 1.8 < st["first_plan_s"] < 2.0, st
    assert not built and "model" not in st, cuts
    assert st["plan"] == "quick legs (first plan)"
    assert "everything after the first plan (no time left for another plan)" in cuts, cuts
    assert st["budget"]["used_s"] <= 2.0 + grace_seconds(2.0), cuts
    if name == "ordering":
        assert "box-octile" in st["lower_bound_method"]
        assert " 0 of " not in st["lower_bound_method"]  # its assignment rows ran on the time left
        assert st["lower_bound"] <= res.t_total + 1e-6
