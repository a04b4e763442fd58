"""The order planners under a budget: a fake clock stops them, setup included; the lkh peer; the
pieces the budget relies on (quick legs, bounded evaluations, the fast flood, the memory guard).

No wall-clock asserts: every seconds budget here runs on ``FakeClock``, which advances a fixed
step on every read, so where a planner stops is a function of how often it looks at the clock.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import tidyplan as tp
from conftest import GOLDEN, GOLDEN_FIGURES
import tidyplan.search.budgeted as budgeted
from tidyplan.search.evaluate import OrderEvaluator
from tidyplan.search.order_kernels import flood
from tidyplan.model.paths import reachable_mask
from tidyplan.planners.base import grace_seconds
from tidyplan.planners.peers.lkh_planner import LkhPlanner, atsp_matrix, path_cost, solve_atsp, tour_order
from tidyplan.planners.ordering import OrderingPlanner
from tidyplan.planners.peers.ortools_planner import OrToolsPlanner


class FakeClock:
    """A clock that advances ``step`` seconds on every read."""

    def __init__(self, step: float):
        self.t = 0.0
        self.step = step
        self.reads = 0

    def __call__(self) -> float:
        self.t += self.step
        self.reads += 1
        return self.t


def _random_world(size: int, n_obj: int, seed: int, furniture: bool = True) -> tp.World:
    rng = np.random.default_rng(seed)
    obstacles = sorted({(int(x), int(y)) for x, y in zip(rng.integers(0, size, size * 2), rng.integers(0, size, size * 2))})
    data = {
        "grid": {"size": size},
        "receptacles": ["drawer", "closet", "bin"],
        "obstacles": [list(c) for c in obstacles] if furniture else [],
        "random": {"objects": n_obj, "toss": n_obj // 2, "seed": seed, "episodes": 1},
    }
    (sc,) = tp.scenario_instances(tp.parse_scenario(data))
    return tp.World.from_scenario(sc)


def _replayed(world, plan) -> float:
    res = tp.simulate(world, plan.actions)
    assert res.valid
    assert res.t_total == pytest.approx(plan.stats["t_total"], abs=1e-6)
    assert sorted(plan.stats["order"]) == list(range(world.n_objects))
    return res.t_total


PLANNERS = [("ordering", {"exact_max_s": 0.0}), ("ortools", {}), ("lkh", {})]


def _needs(name: str) -> None:
    if name == "ortools":
        pytest.importorskip("ortools")
    if name == "lkh":
        pytest.importorskip("elkai")


# ----------------------------------------------------------------------------- the fake clock
@pytest.mark.parametrize("name,params", PLANNERS, ids=[p[0] for p in PLANNERS])
@pytest.mark.parametrize("seconds", [0.05, 2.0])
def test_a_fake_clock_stops_the_planner_setup_included(name, params, seconds):
    _needs(name)
    world = _random_world(40, 18, seed=3)
    clock = FakeClock(seconds / 200)
    plan = tp.make_planner(name, **params).plan(tp.CleanupMDP(world), tp.Budget(seconds=seconds, clock=clock))
    _replayed(world, plan)
    rep = plan.stats["budget"]
    assert rep["requested_s"] == seconds
    # the meter started at the first read: everything after it is on the fake clock
    assert rep["used_s"] <= seconds + grace_seconds(seconds)
    assert clock.t <= seconds + grace_seconds(seconds) + 2 * clock.step
    assert isinstance(rep["cut"], list)


@pytest.mark.parametrize("name,params", PLANNERS, ids=[p[0] for p in PLANNERS])
def test_a_budget_too_short_for_the_model_cuts_it_and_still_plans(name, params, monkeypatch):
    """A clock so coarse that the static model cannot fit: the planner says so and returns a plan."""
    _needs(name)
    monkeypatch.setattr(budgeted, "FALLBACK_WORK", 0.0)  # the large-floor path on a small floor
    world = _random_world(40, 18, seed=4)
    clock = FakeClock(0.01)
    plan = tp.make_planner(name, **params).plan(tp.CleanupMDP(world), tp.Budget(seconds=0.2, clock=clock))
    _replayed(world, plan)
    cut = " ".join(plan.stats["budget"]["cut"])
    assert "static port model" in cut
    assert plan.stats["model"] == "octile"
    assert plan.stats["budget"]["used_s"] <= 0.2 + grace_seconds(0.2)
    greedy = tp.make_planner("greedy").plan(tp.CleanupMDP(world))
    assert _replayed(world, plan) <= 1.25 * tp.simulate(world, greedy.actions).t_total


def test_ordering_with_time_searches_and_reports_what_it_did():
    world = _random_world(40, 18, seed=5)
    clock = FakeClock(1e-4)
    plan = tp.make_planner("ordering", exact_max_s=0.0).plan(tp.CleanupMDP(world), tp.Budget(seconds=1.0, clock=clock))
    t = _replayed(world, plan)
    st = plan.stats
    assert st["model"] == "ports" and st["iterations"] > 0
    assert st["budget"]["iterations"] == st["iterations"]
    assert st["lower_bound"] <= t + 1e-6
    # a longer search is never worse than a shorter one whose iterations are a multiple of the
    # checkpoint (default 20 per job, at least 200): the longer one evaluates the same best order there
    every = max(200, 20 * len(world.scenario.objects))
    short = tp.make_planner("ordering", exact_max_s=0.0).plan(tp.CleanupMDP(world), tp.Budget(iterations=every))
    assert t <= _replayed(world, short) + 1e-6 or st["iterations"] < every


def _open_world(size: int, n_obj: int, seed: int) -> tp.World:
    """A ``random:`` floor as docs/scenarios.md writes it: four receptacles, half the objects tossed."""
    data = {"grid": {"size": size}, "receptacles": ["drawer", "closet", "recycling_bin", "storage_box"],
            "random": {"objects": n_obj, "toss": n_obj // 2, "seed": seed, "episodes": 1}}
    (sc,) = tp.scenario_instances(tp.parse_scenario(data))
    return tp.World.from_scenario(sc)


@pytest.mark.parametrize("seed,step", [(1, 0.003), (0, 0.01)])
def test_the_default_budget_bounds_a_60x60_floor_with_20_objects(seed, step):
    """Issue 24: at the default 2 s the final polish spent the time kept for the bound (cut: 'polishing',
    'lower bound', 'port bound (no time left for its setup)'). The bound now starts before the rest
    of the search, and polishing stops where its second stage begins. (A polish reads the clock
    once per evaluation, up to 300 times: 0.9 s of fake time at step 0.003.)"""
    world = _open_world(60, 20, seed)
    clock = FakeClock(step)
    budget = OrderingPlanner.default_budget
    plan = tp.make_planner("ordering").plan(tp.CleanupMDP(world), tp.Budget(seconds=budget.seconds, clock=clock))
    t = _replayed(world, plan)
    st = plan.stats
    assert st["method"] == "lns" and st["model"] == "ports"
    assert "lower_bound" in st, st["budget"]["cut"]
    assert not any(c.startswith(("lower bound", "port bound (no time")) for c in st["budget"]["cut"])
    assert st["port_bound"]["rounds"] >= 1
    assert st["lower_bound"] <= t + 1e-6
    assert 0.0 <= st["gap_to_lower_bound"] < 0.05
    assert st["budget"]["used_s"] <= budget.seconds + grace_seconds(budget.seconds)


def test_iteration_means_is_declared():
    for cls in (OrderingPlanner, OrToolsPlanner, LkhPlanner):
        assert isinstance(cls.iteration_means, str) and cls.iteration_means


# ----------------------------------------------------------------------------- memory guard
def test_max_memory_refuses_or_degrades_before_allocating():
    world = _random_world(40, 18, seed=6)
    floor_b, model_b = budgeted.memory_estimate(world)
    with pytest.raises(tp.PlannerRefusedError, match="max_memory"):
        tp.make_planner("ordering", exact_max_s=0.0, max_memory=floor_b - 1).plan(tp.CleanupMDP(world))
    plan = tp.make_planner("ordering", exact_max_s=0.0, max_memory=floor_b + model_b // 2).plan(
        tp.CleanupMDP(world), tp.Budget(iterations=200))
    _replayed(world, plan)
    assert plan.stats["model"] == "octile"
    assert any("max_memory" in c for c in plan.stats["budget"]["cut"])
    full = tp.make_planner("ordering", exact_max_s=0.0).plan(tp.CleanupMDP(world), tp.Budget(iterations=200))
    assert full.stats["model"] == "ports"


# ----------------------------------------------------------------------------- the lkh peer
def test_atsp_mapping_is_the_job_sequence():
    """On a tiny instance the ATSP path cost of every order equals the job matrix's sum, and LKH-3
    finds the order a brute force over all orders finds."""
    pytest.importorskip("elkai")
    from tidyplan.search.bounds import job_matrix
    from tidyplan.search.port_model import build_static

    world = _random_world(20, 6, seed=7)
    sm = build_static(world, OrderEvaluator(world).comp)
    M = atsp_matrix(sm)
    start, d, _ = job_matrix(sm)
    best = None
    for perm in itertools.permutations(range(6)):
        want = start[perm[0]] + sum(d[a, b] for a, b in zip(perm, perm[1:]))
        assert path_cost(M, perm) == pytest.approx(100 * want, abs=6)
        c = path_cost(M, perm)
        best = c if best is None else min(best, c)
    order = tour_order(solve_atsp(M, runs=3))
    assert sorted(order) == list(range(6))
    assert path_cost(M, order) == best


def test_lkh_order_replays_on_the_golden_set():
    pytest.importorskip("elkai")
    for fig in GOLDEN_FIGURES[:4]:
        (sc,) = tp.load_instances(GOLDEN / fig["file"])
        world = tp.World.from_scenario(sc)
        plan = tp.make_planner("lkh").plan(tp.CleanupMDP(world), tp.Budget(iterations=3))
        t = _replayed(world, plan)
        assert t >= fig["exact_t_total"] - 1e-6
        assert plan.stats["budget"]["iterations"] == plan.stats["runs"] <= 3


def test_lkh_without_elkai_fails_clearly(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_elkai(name, *a, **k):
        if name == "elkai" or name.startswith("elkai."):
            raise ImportError("no elkai")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_elkai)
    world = _random_world(20, 6, seed=8)
    with pytest.raises(tp.TidyplanError, match="pip install elkai"):
        tp.make_planner("lkh").plan(tp.CleanupMDP(world))


# ----------------------------------------------------------------------------- pieces
def test_quick_legs_are_valid_and_never_cheaper_than_exact():
    for seed in (0, 1, 2):
        world = _random_world(40, 15, seed=seed)
        ev = OrderEvaluator(world)
        order = np.random.default_rng(seed).permutation(world.n_objects)
        c_ex, o_ex, a_ex = ev.repaired_plan(order)
        c_q, o_q, a_q = ev.repaired_plan(order, quick=True)
        for c, a in ((c_ex, a_ex), (c_q, a_q)):
            res = tp.simulate(world, a)
            assert res.valid and res.t_total == pytest.approx(c * world.s_per_cell + world.t_handling, abs=1e-6)
        if list(o_q) == list(o_ex):
            assert c_q >= c_ex - 1e-9
        c2, o2 = ev.repaired(order)
        assert c2 == pytest.approx(c_ex, abs=1e-9) and list(o2) == list(o_ex)


def test_a_bounded_evaluation_gives_up():
    world = _random_world(40, 15, seed=9)
    ev = OrderEvaluator(world)
    order = list(range(world.n_objects))
    c, o, a = ev.repaired_plan(order)
    work = ev.last_work
    assert work > 100
    assert ev.repaired_plan(order, max_work=work // 2)[0] == -1.0
    assert ev.repaired_plan(order, max_work=work // 2)[2] is None
    assert ev.repaired_plan(order, max_work=work + 1)[0] == pytest.approx(c)


@pytest.mark.parametrize("seed", range(4))
def test_flood_is_the_legal_move_component(seed):
    rng = np.random.default_rng(seed)
    w, h = 23, 17
    free = rng.random(w * h) > 0.35 + 0.05 * seed
    start = int(np.flatnonzero(free)[0])
    got = flood(free, np.int64(w), np.int64(h), np.int64(start))
    assert np.array_equal(got, reachable_mask(free, w, h, start))
