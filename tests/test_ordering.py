"""The ordering planner: exact order evaluation, exact DP, LNS, lower bound, and the ortools peer.

Every figure is the simulator's replay of the returned plan, compared with the golden optimum or a
brute force over all orders (optimal, since any plan is an order plus approach cells).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

import tidyplan as tp
import tidyplan.planners.ordering  # noqa: F401  (registers "ordering")
from conftest import GOLDEN, GOLDEN_FIGURES
from strategies import feasible, tiny_scenarios
from tidyplan.search import OrderEvaluator, evaluate_order, reference_cost, solve_exact

GOLDEN_IDS = [f["file"] for f in GOLDEN_FIGURES]


def _golden(fig):
    (sc,) = tp.load_instances(GOLDEN / fig["file"])
    world = tp.World.from_scenario(sc)
    return world, tp.CleanupMDP(world)


def _cluttered(seed: int, size: int = 30, n_obj: int = 14) -> tp.World:
    """A random instance with furniture, big enough that the planner searches instead of the DP."""
    rng = np.random.default_rng(seed)
    obstacles = tuple((int(x), int(y)) for x, y in zip(rng.integers(0, size, 60), rng.integers(0, size, 60)))
    data = {
        "grid": {"size": size},
        "receptacles": ["drawer", "closet", "bin"],
        "obstacles": [list(c) for c in sorted(set(obstacles))],
        "random": {"objects": n_obj, "toss": n_obj // 2, "seed": seed, "episodes": 1},
    }
    (sc,) = tp.scenario_instances(tp.parse_scenario(data))
    return tp.World.from_scenario(sc)


def _replay(world, plan) -> float:
    res = tp.simulate(world, plan.actions)
    assert res.valid
    return res.t_total


# ----------------------------------------------------------------------------- golden optimum
def test_golden_gaps_with_defaults():
    gaps = []
    for fig in GOLDEN_FIGURES:
        world, mdp = _golden(fig)
        plan = tp.make_planner("ordering").plan(mdp)
        t = _replay(world, plan)
        assert t == pytest.approx(plan.stats["t_total"], abs=1e-6)
        assert t >= fig["exact_t_total"] - 1e-6
        if plan.optimal:  # only when proven: then it must be the optimum
            assert t == pytest.approx(fig["exact_t_total"], abs=1e-6)
        assert plan.stats["lower_bound"] <= t + 1e-6
        gaps.append(t / fig["exact_t_total"] - 1)
    assert np.mean(gaps) <= 0.001 and max(gaps) <= 0.01


def test_golden_gaps_of_the_search_alone():
    """The LNS path (exact DP switched off) on the golden set, with a small iteration budget."""
    gaps = []
    for fig in GOLDEN_FIGURES:
        world, mdp = _golden(fig)
        plan = tp.make_planner("ordering", exact_max_s=0.0).plan(mdp, tp.Budget(iterations=600))
        assert plan.stats["method"] == "lns"
        t = _replay(world, plan)
        lb = plan.stats["lower_bound"]
        assert lb <= fig["exact_t_total"] + 1e-6  # certified: below the optimum
        assert plan.optimal == (t <= lb + 1e-6)
        gaps.append(t / fig["exact_t_total"] - 1)
    assert np.mean(gaps) <= 0.001 and max(gaps) <= 0.01


@pytest.mark.parametrize("fig", GOLDEN_FIGURES[:8], ids=GOLDEN_IDS[:8])
def test_exact_dp_matches_golden(fig):
    world, _ = _golden(fig)
    ev = OrderEvaluator(world)
    cells, order = solve_exact(world, ev)
    assert cells * world.s_per_cell + world.t_handling == pytest.approx(fig["exact_t_total"], abs=1e-6)
    assert ev.cost(order) == pytest.approx(cells, abs=1e-9)


# ----------------------------------------------------------------------------- brute force
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(tiny_scenarios(max_objects=4, max_obstacles=8, reach=(1, 2)))
def test_planner_equals_brute_force_over_orders(sc):
    if not feasible(sc):
        return
    world = tp.World.from_scenario(sc)
    ev = OrderEvaluator(world)
    best = math.inf
    for perm in itertools.permutations(range(world.n_objects)):
        ref = reference_cost(world, perm)  # full tidyplan.model.paths.dijkstra fields, leg by leg
        fast = ev.cost(perm)
        assert (math.isinf(ref) and math.isinf(fast)) or fast == pytest.approx(ref, abs=1e-9)
        best = min(best, ref)
    opt = best * world.s_per_cell + world.t_handling
    plan = tp.make_planner("ordering").plan(tp.CleanupMDP(world))
    assert plan.optimal
    assert _replay(world, plan) == pytest.approx(opt, abs=1e-6)
    lns = tp.make_planner("ordering", exact_max_s=0.0).plan(tp.CleanupMDP(world), tp.Budget(iterations=200))
    assert _replay(world, lns) >= opt - 1e-6


# ----------------------------------------------------------------------------- evaluate_order
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_evaluate_order_equals_simulate_for_random_orders(seed):
    world = _cluttered(seed)
    mdp = tp.CleanupMDP(world)
    rng = np.random.default_rng(seed)
    ev = OrderEvaluator(world)
    for _ in range(5):
        order = rng.permutation(world.n_objects)
        t, actions = evaluate_order(mdp, order)
        if actions is None:  # the order blocks itself; the repaired one never does
            assert math.isinf(t)
            cells, order = ev.repaired(order)
            assert math.isfinite(cells)
            t, actions = evaluate_order(mdp, order)
        assert tp.simulate(world, actions).t_total == pytest.approx(t, abs=1e-6)


def test_evaluate_order_from_a_mid_plan_state():
    world = _cluttered(3)
    mdp = tp.CleanupMDP(world)
    _, order = OrderEvaluator(world).repaired(list(range(world.n_objects)))
    t_all, actions = evaluate_order(mdp, order)
    for k in (len(actions) // 3, len(actions) // 2, len(actions) - 1):
        s, spent = mdp.initial_state, 0.0
        for a in actions[:k]:
            s, sec = mdp.step(s, a)
            spent += sec
        floor = mdp.on_floor(s)
        rest = [int(j) for j in order if floor[j]]  # the rest of the same order, from this state
        t_rest, tail = evaluate_order(mdp, rest, state=s)
        assert tp.simulate(world, list(actions[:k]) + tail).t_total == pytest.approx(spent + t_rest, abs=1e-6)
        assert spent + t_rest <= t_all + 1e-6  # free to re-choose the approach cells from here


def test_an_order_that_blocks_itself_is_inf_and_repairs():
    # Object 1 sits in the only gap of a wall; object 0 lies behind it: 0 before 1 cannot be done.
    sc = tp.Scenario(width=5, height=3, start=(0, 1), receptacles=(("bin", (0, 0)),),
                     obstacles=((2, 0), (2, 2)),
                     objects=(tp.ObjectSpec((4, 1), "toss", "bin"), tp.ObjectSpec((2, 1), "toss", "bin")))
    world = tp.World.from_scenario(sc)
    t, actions = evaluate_order(tp.CleanupMDP(world), [0, 1])
    assert math.isinf(t) and actions is None
    cells, order = OrderEvaluator(world).repaired([0, 1])
    assert list(order) == [1, 0] and math.isfinite(cells)


# ----------------------------------------------------------------------------- search behaviour
def test_deterministic_for_a_seed():
    world = _cluttered(5)
    runs = [tp.make_planner("ordering", seed=s).plan(tp.CleanupMDP(world), tp.Budget(iterations=800))
            for s in (7, 7, 8)]
    assert runs[0].stats["method"] == "lns"
    assert runs[0].stats["order"] == runs[1].stats["order"]
    assert np.array_equal(runs[0].actions, runs[1].actions)
    assert runs[0].stats["iterations"] == 800


@pytest.mark.slow
def test_larger_budget_is_never_worse():
    for seed in (4, 6):
        world = _cluttered(seed, n_obj=16)
        ts = []
        for it in (200, 600, 1800):
            plan = tp.make_planner("ordering", checkpoint=200).plan(tp.CleanupMDP(world), tp.Budget(iterations=it))
            ts.append(_replay(world, plan))
            assert plan.stats["lower_bound"] <= ts[-1] + 1e-6
        assert ts[0] >= ts[1] >= ts[2]
        greedy = _replay(world, tp.make_planner("greedy").plan(tp.CleanupMDP(world)))
        assert ts[-1] <= greedy + 1e-6


def test_one_object():
    sc = tp.Scenario(width=4, height=4, start=(0, 0), receptacles=(("bin", (3, 3)),),
                     objects=(tp.ObjectSpec((2, 2), "place", "bin"),))
    world = tp.World.from_scenario(sc)
    for params in ({}, {"exact_max_s": 0.0}):
        plan = tp.make_planner("ordering", **params).plan(tp.CleanupMDP(world), tp.Budget(iterations=10))
        assert _replay(world, plan) == pytest.approx(plan.stats["t_total"], abs=1e-6)


# ----------------------------------------------------------------------------- ortools peer
def test_ortools_planner_gives_a_valid_exactly_evaluated_plan():
    pytest.importorskip("ortools")
    import tidyplan.planners.peers.ortools_planner  # noqa: F401

    for fig in GOLDEN_FIGURES[:3]:
        world, mdp = _golden(fig)
        plan = tp.make_planner("ortools").plan(mdp, tp.Budget(seconds=0.3))
        t = _replay(world, plan)
        assert t == pytest.approx(plan.stats["t_total"], abs=1e-6)
        assert t >= fig["exact_t_total"] - 1e-6
        assert sorted(plan.stats["order"]) == list(range(world.n_objects))
