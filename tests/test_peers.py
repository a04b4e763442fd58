"""The fair peers: the port-level GTSP encoding both solve, its Noon-Bean (LKH) and disjunction
(OR-Tools) forms, and their plans replayed and optimal on small floors."""

from __future__ import annotations

import numpy as np
import pytest

import tidyplan as tp
from conftest import GOLDEN, GOLDEN_FIGURES
from tidyplan.search import gtsp
from tidyplan.search.evaluate import OrderEvaluator
from tidyplan.search.heldkarp import solve_exact
from tidyplan.search.port_model import build_static
from tidyplan.search.surrogate import tour_cost


def _world(size: int, n: int, seed: int, furniture: bool = True) -> tp.World:
    rng = np.random.default_rng(seed)
    obstacles = sorted({(int(x), int(y)) for x, y in zip(rng.integers(0, size, size), rng.integers(0, size, size))})
    data = {"grid": {"size": size}, "receptacles": ["drawer", "closet", "bin"],
            "obstacles": [list(c) for c in obstacles] if furniture else [],
            "random": {"objects": n, "toss": n // 2, "seed": seed, "episodes": 1}}
    (sc,) = tp.scenario_instances(tp.parse_scenario(data))
    return tp.World.from_scenario(sc)


def _model(world):
    sm = build_static(world, OrderEvaluator(world).comp)
    return sm, gtsp.build(sm)


def _replayed(world, plan) -> float:
    res = tp.simulate(world, plan.actions)
    assert res.valid
    assert res.t_total == pytest.approx(plan.stats["t_total"], abs=1e-6)
    assert sorted(plan.stats["order"]) == list(range(world.n_objects))
    return res.t_total


def _by_hand(sm, order, entry, exit_) -> float:
    """The static port model's cost of an order with fixed ports, summed leg by leg."""
    total, prev = 0.0, None  # prev: ("obj", j, b) or ("rec", r, q)
    for j, b, q in zip(order, entry, exit_):
        if prev is None:
            total += sm.SO[j, b]
        elif prev[0] == "obj":
            total += sm.OO[prev[1], j, prev[2], b]
        else:
            total += sm.RO[prev[1], j, prev[2], b]
        if sm.toss[j]:
            prev = ("obj", j, b)
        else:
            total += sm.RO[sm.rec[j], j, q, b]
            prev = ("rec", sm.rec[j], q)
    return float(total)


# ----------------------------------------------------------------------------- the encoding
@pytest.mark.parametrize("seed", range(3))
def test_gtsp_path_cost_is_the_port_model_cost_of_that_order_and_those_ports(seed):
    world = _world(24, 7, seed)
    sm, g = _model(world)
    rng = np.random.default_rng(seed)
    start, C = gtsp.dense(g, sm)
    for _ in range(20):
        order = [int(j) for j in rng.permutation(world.n_objects)]
        entry = [int(rng.integers(sm.obj_np[j])) for j in order]
        exit_ = [int(rng.integers(sm.rec_np[sm.rec[j]])) if not sm.toss[j] else -1 for j in order]
        nodes = gtsp.nodes_of(g, order, entry, exit_)
        want = _by_hand(sm, order, entry, exit_)
        assert gtsp.path_cost(g, sm, nodes) == pytest.approx(want, abs=1e-9)
        dense = start[nodes[0]] + sum(C[a, b] for a, b in zip(nodes, nodes[1:]))
        assert dense == pytest.approx(want, abs=1e-9)
        assert gtsp.read_path(g, nodes) == (order, entry, exit_)
        # the best ports of an order: the layered shortest path the search prices orders with
        best, path = gtsp.best_ports(g, sm, order)
        assert best == pytest.approx(tour_cost(np.asarray(order), *sm.arrays), abs=1e-9)
        assert best <= want + 1e-9 and gtsp.path_cost(g, sm, path) == pytest.approx(best, abs=1e-9)


def test_the_model_cost_of_the_gtsp_path_is_below_the_exact_evaluation():
    """The GTSP's cost is the static port model's: a lower bound of the real floor's cost of the order
    (objects block there), equal on a floor where no object stands in another's way."""
    for seed in range(3):
        world = _world(24, 7, seed)
        sm, g = _model(world)
        ev = OrderEvaluator(world)
        for order in np.random.default_rng(seed).permuted(np.tile(np.arange(7), (5, 1)), axis=1):
            c = ev.cost(order)
            if np.isfinite(c):
                assert gtsp.best_ports(g, sm, order)[0] <= c + 1e-9
    one = _world(16, 1, 0, furniture=False)  # one object: nothing blocks, the model is exact
    sm, g = _model(one)
    assert gtsp.best_ports(g, sm, [0])[0] == pytest.approx(OrderEvaluator(one).cost([0]), abs=1e-9)


def test_a_gtsp_path_must_keep_place_pairs_together_and_visit_every_cluster_once():
    world = _world(20, 4, 1)
    sm, g = _model(world)
    place = [j for j in range(4) if not sm.toss[j]][0]
    _, path = gtsp.best_ports(g, sm, list(range(4)))
    k = [i for i, v in enumerate(path) if g.kind[v] == 1 and g.job[v] == place][0]
    broken = path[:k] + path[k + 1:] + [path[k]]
    with pytest.raises(ValueError):
        gtsp.read_path(g, broken)
    with pytest.raises(ValueError):
        gtsp.read_path(g, path[:-1])
    assert np.isinf(gtsp.path_cost(g, sm, broken))


def test_noon_bean_tours_cost_the_gtsp_path_plus_a_constant():
    pytest.importorskip("elkai")
    from tidyplan.planners.peers.lkh_planner import gtsp_path, noon_bean

    world = _world(24, 6, 2)
    sm, g = _model(world)
    base = list(range(6))
    ub, _ = gtsp.best_ports(g, sm, base)
    A, scale = noon_bean(g, sm, ub)
    M = int(scale * ub) + 1
    rng = np.random.default_rng(0)
    for _ in range(10):
        order = [int(j) for j in rng.permutation(6)]
        _, path = gtsp.best_ports(g, sm, order)
        tour = [0]
        for v in path:  # enter each cluster at v, run its cycle
            mem = list(g.members[g.cluster[v]])
            k = mem.index(v)
            tour += [u + 1 for u in mem[k:] + mem[:k]]
        cost = sum(A[a, b] for a, b in zip(tour, tour[1:] + [0]))
        assert cost == pytest.approx((g.n_clusters + 1) * M + scale * gtsp.path_cost(g, sm, path), abs=len(tour))
        assert gtsp_path(g, [t for t in tour]) == path
    assert A.max() < 1e7  # below LKH's ATSP-to-TSP constant


def test_ortools_gtsp_route_is_a_gtsp_path_priced_by_the_encoding():
    pytest.importorskip("ortools")
    from tidyplan.planners.peers.ortools_planner import solve_gtsp

    world = _world(24, 6, 3)
    sm, g = _model(world)
    nodes, info = solve_gtsp(g, sm, None, 200)
    order, _, _ = gtsp.read_path(g, nodes)
    assert sorted(order) == list(range(6))
    assert info["objective"] == pytest.approx(gtsp.path_cost(g, sm, nodes), abs=0.01)
    # from a hint, too
    _, hint = gtsp.best_ports(g, sm, list(range(6)))
    nodes2, info2 = solve_gtsp(g, sm, None, 50, hint)
    assert info2["objective"] <= gtsp.path_cost(g, sm, hint) + 0.01


# ----------------------------------------------------------------------------- the planners
PEERS = [("lkh", {}), ("ortools", {}), ("lkh", {"model": "jobs"}), ("ortools", {"model": "jobs"})]


def _needs(name):
    pytest.importorskip("elkai" if name == "lkh" else "ortools")


@pytest.mark.parametrize("name,params", PEERS, ids=[f"{p[0]}-{p[1].get('model', 'ports')}" for p in PEERS])
def test_peer_orders_replay_on_the_golden_set(name, params):
    _needs(name)
    for fig in GOLDEN_FIGURES:
        (sc,) = tp.load_instances(GOLDEN / fig["file"])
        world = tp.World.from_scenario(sc)
        plan = tp.make_planner(name, **params).plan(tp.CleanupMDP(world), tp.Budget(iterations=3))
        t = _replayed(world, plan)
        assert t >= fig["exact_t_total"] - 1e-6
        assert plan.stats["solver_model"] == params.get("model", "ports")


def _model_best(world, sm):
    import itertools

    return min(itertools.permutations(range(world.n_objects)), key=lambda o: tour_cost(np.asarray(o), *sm.arrays))


@pytest.mark.parametrize("name", ["lkh", pytest.param("ortools", marks=pytest.mark.slow)])
def test_port_level_peers_solve_the_model_on_the_golden_set(name):
    """Solved on the port model, the peers reach the model's optimum (brute force over all orders;
    their own GTSP cost) and replay, never below the exact optimum."""
    _needs(name)
    for fig in GOLDEN_FIGURES:
        (sc,) = tp.load_instances(GOLDEN / fig["file"])
        world = tp.World.from_scenario(sc)
        plan = tp.make_planner(name).plan(tp.CleanupMDP(world), tp.Budget(iterations=2000 if name == "ortools" else 20))
        t = _replayed(world, plan)
        sm, _ = _model(world)
        assert t >= fig["exact_t_total"] - 1e-6
        best = tour_cost(np.asarray(_model_best(world, sm)), *sm.arrays)
        assert plan.stats["gtsp_cost"] == pytest.approx(best, abs=0.01), fig["file"]


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow), pytest.param(2, marks=pytest.mark.slow),
                                  pytest.param(3, marks=pytest.mark.slow)])
@pytest.mark.parametrize("name", ["lkh", "ortools"])
def test_port_level_peers_on_random_small_floors(name, seed):
    """Replayed; never below the exact optimum (the DP); the port model's optimum reached (brute
    force over all orders)."""
    _needs(name)
    world = _world(14, 5 + seed, 10 + seed)
    ev = OrderEvaluator(world)
    opt, _ = solve_exact(world, ev)
    plan = tp.make_planner(name).plan(tp.CleanupMDP(world), tp.Budget(iterations=2000 if name == "ortools" else 20))
    t = _replayed(world, plan)
    sp, th = world.s_per_cell, world.t_handling
    assert t >= opt * sp + th - 1e-6
    sm, _ = _model(world)
    assert plan.stats["gtsp_cost"] == pytest.approx(tour_cost(np.asarray(_model_best(world, sm)), *sm.arrays), abs=0.01)
    if ev.cost(plan.stats["order"]) == pytest.approx(opt, abs=1e-9):
        assert t == pytest.approx(opt * sp + th, abs=1e-6)


def test_a_bad_model_name_is_a_clear_error():
    pytest.importorskip("elkai")
    world = _world(14, 3, 0)
    with pytest.raises(tp.TidyplanError, match=r"lkh\.model: expected one of 'ports', 'jobs', got 'cells'"):
        tp.make_planner("lkh", model="cells").plan(tp.CleanupMDP(world))  # refused when it is constructed
