"""The peers at scale (issue 20, item 5): lkh and ortools search the same static model as
ordering, their orders go through the same exact evaluation, and their calls into solvers that
cannot be interrupted are sized so that setup and solve keep to the budget.

No wall-clock asserts: budgets run on ``FakeClock``; where a solver's own time matters, the solver
is replaced by a stand-in that advances the fake clock by what the real one would take.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import tidyplan as tp
import tidyplan.search.budgeted as budgeted
from tidyplan.budget import grace_seconds
from test_ordering_budget import FakeClock, _replayed  # a clock advancing a step a read; the replay checks


def _world(size: int, n: int, seed: int) -> tp.World:
    """An open ``random:`` floor with three wall segments, as the scale benchmark draws them."""
    q = size // 4
    data = {"grid": {"size": size}, "receptacles": ["drawer", "closet", "recycling_bin", "storage_box"],
            "obstacles": [{"rect": w} for w in ([q, q, 3 * q, q], [q, 2 * q, q, 3 * q], [2 * q, 3 * q, 3 * q, 3 * q])],
            "random": {"objects": n, "toss": n // 2, "seed": seed}}
    (sc,) = tp.scenario_instances(tp.parse_scenario(data))
    return tp.World.from_scenario(sc)


def _within(plan, seconds: float) -> bool:
    return plan.stats["budget"]["used_s"] <= seconds + grace_seconds(seconds)


def test_peers_search_the_port_model_ordering_searches_and_are_evaluated_exactly(monkeypatch):
    """On the large-floor path (a quick plan in hand first, the static model sized on the
    meter), all three planners get the static port model, the peers solve its port level, and
    every order is planned by the exact evaluation."""
    pytest.importorskip("elkai")
    pytest.importorskip("ortools")
    monkeypatch.setattr(budgeted, "FALLBACK_WORK", 0.0)  # the large-floor path on a mid-size floor
    world = _world(40, 18, seed=2)
    got = {}
    for name in ("ordering", "lkh", "ortools"):  # two iterations: the solvers' real seconds stay short
        budget = tp.Budget(seconds=2.0, iterations=2, clock=FakeClock(1e-4))
        plan = tp.make_planner(name, **({"max_trials": 20} if name == "lkh" else {})).plan(tp.CleanupMDP(world), budget)
        _replayed(world, plan)
        assert _within(plan, 2.0)
        got[name] = plan.stats
    assert {n: s["model"] for n, s in got.items()} == {"ordering": "ports", "lkh": "ports", "ortools": "ports"}
    assert got["lkh"]["solver_model"] == got["ortools"]["solver_model"] == "ports"
    for name in ("lkh", "ortools"):  # the solver's order was planned by the exact evaluation (and kept
        # only if it beat the plan in hand: the quick-leg plan made first, or greedy's)
        assert got[name]["exact_evals"] >= 2 and not any("exact evaluation" in c for c in got[name]["budget"]["cut"])
        assert got[name]["plan"] in ("exact", "quick legs", "quick legs (first plan)", "greedy")


def _fake_lkh(clock: FakeClock, per_trial: float, calls: list, dearer: float = 1.0):
    """A stand-in for LKH-3 (``lkh_planner._solve``) that takes ``(14 + trials) * per_trial``
    seconds of the fake clock a run (``trials`` defaulting to the dimension, as LKH's does):
    a fixed part of 14 trials, as measured on the real one; each call ``dearer`` times the last
    (a machine getting busier). Returns the identity tour."""

    def solve(problem, runs, trials, seed, extra="", tour=None):
        n = int(re.search(r"DIMENSION : (\d+)", problem)[1])
        calls.append((runs, trials))
        clock.t += (14 + runs * (trials if trials is not None else n)) * per_trial * dearer ** (len(calls) - 1)
        return list(range(n))

    return solve


def test_lkh_job_level_calls_are_sized_from_a_timing_run(monkeypatch):
    """A trial much slower than the built-in guess (at 300 jobs a full first run took 15 s of a
    10 s budget): the first call is a short timing run, the sized call gets only the trials that
    fit, and the plan keeps to the budget."""
    pytest.importorskip("elkai")
    import tidyplan.planners.peers.lkh_planner as lkh

    world = _world(40, 60, seed=1)
    clock, calls = FakeClock(1e-4), []
    monkeypatch.setattr(lkh, "_solve", _fake_lkh(clock, 0.03, calls))
    plan = tp.make_planner("lkh", model="jobs").plan(tp.CleanupMDP(world), tp.Budget(seconds=2.0, clock=clock))
    _replayed(world, plan)
    assert plan.stats["solver_model"] == "jobs"
    assert calls[0] == (1, 10)  # the timing run: first_trials
    assert _within(plan, 2.0), plan.stats["budget"]


@pytest.mark.parametrize("model", ["jobs", "ports"])
def test_lkh_keeps_to_the_budget_when_trials_get_dearer(model, monkeypatch):
    """Each LKH call 1.6 times dearer a trial than the last (on a busy machine a 300-job run took
    18.98 s of a 10 s budget): calls sized on half the time left, each re-priced, still end in time."""
    pytest.importorskip("elkai")
    import tidyplan.planners.peers.lkh_planner as lkh

    world = _world(40, 60, seed=1)
    clock, calls = FakeClock(1e-4), []
    monkeypatch.setattr(lkh, "_solve", _fake_lkh(clock, 0.002 if model == "ports" else 0.01, calls, dearer=1.6))
    plan = tp.make_planner("lkh", model=model).plan(tp.CleanupMDP(world), tp.Budget(seconds=4.0, clock=clock))
    _replayed(world, plan)
    assert plan.stats["solver_model"] == model
    assert len(calls) >= 2  # the timing run and at least one sized call
    assert _within(plan, 4.0), (calls, plan.stats["budget"])


class _SlowSetup:
    """OR-Tools' routing model whose setup takes ``setup_s`` of the fake clock and whose solve
    takes its whole time limit of it (the real solve is given 20 ms, to keep the test fast)."""

    def __init__(self, routing, clock: FakeClock):
        self._routing, self._clock = routing, clock

    def __getattr__(self, name):
        return getattr(self._routing, name)

    def _spend(self, params):
        limit = params.time_limit.seconds + params.time_limit.nanos * 1e-9
        self._clock.t += limit
        params.time_limit.FromMilliseconds(20)

    def SolveWithParameters(self, params):
        self._spend(params)
        return self._routing.SolveWithParameters(params)

    def SolveFromAssignmentWithParameters(self, hint, params):
        self._spend(params)
        return self._routing.SolveFromAssignmentWithParameters(hint, params)


@pytest.mark.parametrize("model", ["ports", "jobs"])
def test_ortools_counts_its_model_setup_in_the_budget(model, monkeypatch):
    """A routing model that takes 0.4 s to build (at a thousand objects it takes seconds): the
    time limit OR-Tools gets is what is left once it is built, so setup plus search keep to the
    budget."""
    pytest.importorskip("ortools")
    import tidyplan.planners.peers.ortools_planner as ort

    clock = FakeClock(1e-4)
    real = ort._routing_model

    def slow(pywrapcp, M):
        manager, routing, cb = real(pywrapcp, M)
        clock.t += 0.4
        return manager, _SlowSetup(routing, clock), cb

    monkeypatch.setattr(ort, "_routing_model", slow)
    world = _world(40, 18, seed=3)
    plan = tp.make_planner("ortools", model=model).plan(tp.CleanupMDP(world), tp.Budget(seconds=2.0, clock=clock))
    _replayed(world, plan)
    assert plan.stats["solver_model"] == model
    assert _within(plan, 2.0), plan.stats["budget"]


def test_ortools_takes_the_job_level_model_when_the_port_level_setup_would_not_fit(monkeypatch):
    """Where the port-level routing model's setup alone would take the budget (about 6000 routing
    nodes at 500x500/500), OR-Tools solves the job-level model rather than returning the
    nearest-neighbour order unsolved."""
    pytest.importorskip("ortools")
    import tidyplan.planners.peers.ortools_planner as ort

    world = _world(40, 18, seed=3)
    # a setup guess of 5 s for the port level (over 100 routing nodes), none for the job level
    monkeypatch.setattr(ort, "_overhead_s", lambda n_nodes: 5.0 if n_nodes > 100 else 0.05)
    plan = tp.make_planner("ortools").plan(tp.CleanupMDP(world), tp.Budget(seconds=2.0, clock=FakeClock(1e-4)))
    _replayed(world, plan)
    assert plan.stats["model"] == "ports" and plan.stats["solver_model"] == "jobs"
    cut = " ".join(plan.stats["budget"]["cut"])
    assert "job-level model" in cut and "no time left" not in cut
    assert plan.stats["budget"]["iterations"] == 1  # OR-Tools was run
