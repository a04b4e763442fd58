"""The peers on the same problem as ``ordering`` at scale (issue 20, item 5): lkh and ortools
search the static port model from the start order ``ordering`` starts from, their own searched
order becomes the plan, the record says what they searched, and the budget holds.

No wall-clock asserts: budgets run on ``FakeClock``; exact and quick plans advance it by the cells
they touch at two fixed speeds (the exact legs four times slower a cell than the quick ones, as
measured at 500x500/500: 0.35 s for a quick plan, 1.66 s for an exact one of the same order).
"""

from __future__ import annotations

import numpy as np
import pytest

import tidyplan as tp
import tidyplan.search.budgeted as budgeted
from tidyplan.search.evaluate import OrderEvaluator
from tidyplan.search.surrogate import tour_cost
from test_ordering_budget import FakeClock, _replayed
from test_peers_scale import _within, _world

NEEDS = {"lkh": "elkai", "ortools": "ortools"}


def _timed_evaluations(monkeypatch, world, clock: FakeClock, quick_s: float, exact_slower: float = 4.0) -> None:
    """Make every plan of an order advance ``clock`` by its cells at a quick-leg speed that makes
    the fallback's quick plan take about ``quick_s``, exact legs ``exact_slower`` times slower."""
    ev = OrderEvaluator(world)
    ev.repaired_plan(list(range(world.n_objects)), quick=True)
    quick_rate = ev.last_work / quick_s
    real = OrderEvaluator.repaired_plan

    def timed(self, order, quick=False, max_work=0):
        out = real(self, order, quick=quick, max_work=max_work)
        clock.t += self.last_work / (quick_rate if quick else quick_rate / exact_slower)
        return out

    monkeypatch.setattr(OrderEvaluator, "repaired_plan", timed)


@pytest.mark.parametrize("name", ["lkh", "ortools"])
def test_peers_return_their_searched_order_when_exact_plans_are_slow(name, monkeypatch):
    """The large-floor path (a quick plan in hand first) with exact plans four times slower a
    cell than quick legs: the frame used to plan the start order exactly before the solver ran
    (1.4-3.3 s of a 10 s budget at 500x500/500 and 400x400/1000), which left the solver nothing
    and the first quick plan as the plan, or ran past the budget. Now the solver runs, its order
    (no worse on the model than the start order) is the plan, and the budget holds."""
    pytest.importorskip(NEEDS[name])
    monkeypatch.setattr(budgeted, "FALLBACK_WORK", 0.0)
    world = _world(60, 30, seed=4)
    clock = FakeClock(1e-4)
    _timed_evaluations(monkeypatch, world, clock, quick_s=0.3)  # an exact plan: about 1 s of the 2
    kw = {"max_trials": 20} if name == "lkh" else {}
    budget = tp.Budget(seconds=2.0, iterations=3, clock=clock)  # iterations: the real solve stays short
    plan = tp.make_planner(name, **kw).plan(tp.CleanupMDP(world), budget)
    _replayed(world, plan)
    st = plan.stats
    assert _within(plan, 2.0), st["budget"]
    assert st["plan"] in ("quick legs", "exact"), st["budget"]["cut"]  # the solver's order, not the first plan
    assert st["budget"]["iterations"] >= 1  # the solver ran (main: "no run fits" / "no time left for it")
    assert st["model"] == "ports" and st["solver_start"] in ("insertion", "nearest")
    assert st["solver_cost"] <= st["start_cost"] + 1e-9


@pytest.mark.parametrize("name", ["lkh", "ortools"])
def test_peer_plans_on_a_mid_size_floor_come_from_the_static_port_model(name):
    """A mid-size floor (no fallback: the start order is planned exactly first): the record says
    the solver searched the static port model from ``ordering``'s start order, and what its order
    costs there; the plan replays, and its order is the solver's where that beat the start."""
    pytest.importorskip(NEEDS[name])
    world = _world(60, 24, seed=2)
    kw = {"max_trials": 50} if name == "lkh" else {}
    plan = tp.make_planner(name, **kw).plan(tp.CleanupMDP(world), tp.Budget(iterations=3))  # deterministic
    _replayed(world, plan)
    st = plan.stats
    assert st["model"] == "ports" and st["solver_model"] in ("ports", "jobs")
    assert st["solver_start"] in ("insertion", "nearest")
    assert st["solver_cost"] <= st["start_cost"] + 1e-9
    assert isinstance(st["solver_improved"], bool)
    assert st["plan"] in ("exact", "greedy")


def test_lkh_runs_start_from_the_best_order_so_far(monkeypatch):
    """Every LKH call is given the best order so far as its initial tour (the first: the start
    order), so its result is never a tour LKH built from nothing with the ascent off (at 500 jobs,
    50 such trials gave a plan 7.6% above the start order's on the model)."""
    pytest.importorskip("elkai")
    import tidyplan.planners.peers.lkh_planner as lkh

    world = _world(40, 20, seed=1)
    seen = []
    real = lkh._solve

    def spy(problem, runs, trials, seed, extra="", tour=None):
        seen.append(tour)
        return real(problem, runs, trials, seed, extra, tour=tour)

    monkeypatch.setattr(lkh, "_solve", spy)
    plan = tp.make_planner("lkh", model="jobs", max_trials=20).plan(tp.CleanupMDP(world), tp.Budget(iterations=3))
    _replayed(world, plan)
    assert len(seen) == 2 and all(t is not None for t in seen)  # the timing run and one more call
    # the first initial tour is the start order (node 0 the robot's start, job j node j + 1)
    assert seen[0][0] == 0 and sorted(seen[0][1:]) == list(range(1, world.n_objects + 1))
    start = [t - 1 for t in seen[0][1:]]
    assert plan.stats["start_cost"] == pytest.approx(float(tour_cost(np.asarray(start), *_model(world).arrays)))


def test_an_lkh_call_without_a_start_does_not_read_the_last_calls_tour_file():
    """elkai's LKH keeps its initial-tour parameters from one call to the next: a call without a
    start after one with a start (whose file is gone) failed with "Cannot open tour file", and
    one after a start-less call would ignore its start. Each call now sets both."""
    pytest.importorskip("elkai")
    import tidyplan.planners.peers.lkh_planner as lkh

    world = _world(40, 20, seed=1)
    for from_start in (True, False, True):
        plan = tp.make_planner("lkh", model="jobs", max_trials=20, from_start=from_start).plan(
            tp.CleanupMDP(world), tp.Budget(iterations=2))
        _replayed(world, plan)
    M = lkh.atsp_matrix(_model(world))
    assert sorted(lkh.solve_atsp(M, 1, 20)) == list(range(len(M)))


def _model(world):
    """The static port model the planners build on ``world`` without a budget."""
    from tidyplan.search.bounds.static import build_static

    return build_static(world, OrderEvaluator(world).comp, 12)


def test_lkh_and_ortools_solve_the_same_job_level_model():
    """Where the port level does not fit, both peers solve one job-level ATSP: OR-Tools' routing
    nodes are the jobs (no pickup-and-delivery pairs, no load dimension) and its arcs are LKH's,
    in milli-cells instead of hundredths (rounding apart)."""
    pytest.importorskip("ortools")
    import tidyplan.planners.peers.lkh_planner as lkh
    import tidyplan.planners.peers.ortools_planner as ort

    world = _world(40, 20, seed=3)
    sm = _model(world)
    L, O = lkh.atsp_matrix(sm), ort.build_matrix(sm)
    n = world.n_objects
    assert O.shape == (n + 2, n + 2)
    real = L[1:, 1:] < lkh.BIG
    assert np.all(np.abs(O[2:, 2:][real] - 10 * L[1:, 1:][real]) <= 10)
    assert np.all(np.abs(O[0, 2:] - 10 * L[0, 1:]) <= 10)
    assert np.all(O[2:, 1] == 0)  # the path ends anywhere, as LKH's free arcs back to the start


@pytest.mark.parametrize("name,module,hint", [
    ("lkh", "elkai", r"the lkh planner needs elkai \(LKH-3\): pip install elkai \(or tidyplan\[lkh\]\)"),
    ("ortools", "ortools", r"the ortools planner needs OR-Tools: pip install ortools \(or tidyplan\[ortools\]\)")])
def test_a_missing_solver_is_named_with_its_install_hint_before_any_work(name, module, hint, monkeypatch):
    """Without the solver's package the planner fails at once with its one-line install hint
    (as before this change), before the fallback plan or the static model is built."""
    import builtins

    real = builtins.__import__

    def missing(mod, *a, **k):
        if mod == module or mod.startswith(module + "."):
            raise ImportError(f"no {module}")
        return real(mod, *a, **k)

    def no_work(*a, **k):
        raise AssertionError("work started before the install hint")

    monkeypatch.setattr(builtins, "__import__", missing)
    monkeypatch.setattr(budgeted, "fallback", no_work)
    monkeypatch.setattr(budgeted, "FALLBACK_WORK", 0.0)
    with pytest.raises(tp.TidyplanError, match=hint):
        tp.make_planner(name).plan(tp.CleanupMDP(_world(40, 12, seed=1)), tp.Budget(seconds=2.0))


def test_above_the_port_level_cap_both_peers_solve_the_job_level_atsp(monkeypatch):
    """Past ``PORT_MAX_NODES`` GTSP nodes both peers solve the job-level ATSP (before, at
    300x300/300 one seed had lkh on the job level and ortools on the port level), and say so."""
    pytest.importorskip("elkai")
    pytest.importorskip("ortools")
    import tidyplan.planners.peers.common as common

    world = _world(40, 18, seed=2)
    monkeypatch.setattr(common, "PORT_MAX_NODES", 50)
    for name in ("lkh", "ortools"):
        plan = tp.make_planner(name).plan(tp.CleanupMDP(world), tp.Budget(seconds=2.0, iterations=2, clock=FakeClock(1e-4)))
        _replayed(world, plan)
        assert plan.stats["model"] == "ports" and plan.stats["solver_model"] == "jobs"
        assert any("over 50" in c for c in plan.stats["budget"]["cut"])
