"""Landmark (ALT) heuristics of the exact evaluation's A* legs (``search/landmarks.py``): the bound
is a consistent lower bound, legs driven with it cost what plain Dijkstra legs cost, and on a floor
with walls they touch far fewer cells."""

from __future__ import annotations

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.model.paths import MOVE_LEN, DX, DY, dijkstra, move_target, port_bound, port_ranges
from tidyplan.search import OrderEvaluator
from tidyplan.search.landmarks import landmark_fields

from test_evaluate_scale import assert_orders_cost_full_dijkstra_legs


def _walled(seed: int, size: int = 28, n_obj: int = 8) -> tp.World:
    """A random floor with two wall segments and scattered furniture: many legs go around a wall
    (A* legs, not ``leg_box``'s)."""
    rng = np.random.default_rng(seed)
    obstacles = sorted({(int(x), int(y)) for x, y in zip(rng.integers(0, size, 30), rng.integers(0, size, 30))})
    a, b = sorted(rng.integers(3, size - 3, 2))
    walls = [{"rect": [2, int(a), size - 6, int(a)]}, {"rect": [int(b) // 2 + 4, int(b) + 1, size - 1, int(b) + 1]}]
    data = {"grid": {"size": size}, "receptacles": ["drawer", "closet", "bin"],
            "obstacles": [list(c) for c in obstacles] + walls,
            "random": {"objects": n_obj, "toss": n_obj // 2, "seed": seed, "episodes": 1},
            "robot": {"reach": 1 + seed % 2}}
    (sc,) = tp.scenario_instances(tp.parse_scenario(data))
    return tp.World.from_scenario(sc)


@pytest.mark.parametrize("seed", range(8))
def test_port_bound_is_a_consistent_lower_bound_under_objects(seed):
    world = _walled(seed)
    ev = OrderEvaluator(world, landmarks=True)
    lm = ev.landmarks
    assert lm.shape[1] >= 1
    rng = np.random.default_rng(seed)
    w, h = world.width, world.height
    free = world.enterable(rng.random(world.n_objects) < 0.5)  # some objects still on the floor
    cells = np.flatnonzero(ev.comp & free)
    dist = np.empty(world.n_cells)
    parent = np.empty(world.n_cells, dtype=np.int64)
    for _ in range(3):
        rp = rng.choice(cells, size=min(4, len(cells)), replace=False).astype(np.int64)
        lo, hi = np.empty(lm.shape[1]), np.empty(lm.shape[1])
        port_ranges(lm, rp, len(rp), lo, hi)
        dijkstra(free, w, h, rp, np.zeros(len(rp)), dist, parent)  # the drive from every cell (moves are symmetric)
        for x in cells:
            hx = port_bound(lm, w, x, rp, len(rp), lo, hi)
            assert hx <= dist[x] + 1e-9
            for d in range(8):  # consistent: it drops by at most one move's length per move
                y = move_target(free, w, h, int(x), d)
                if y >= 0:
                    assert hx <= MOVE_LEN[d] + port_bound(lm, w, y, rp, len(rp), lo, hi) + 1e-9


@pytest.mark.parametrize("seed", range(50))
def test_landmark_legs_cost_what_full_dijkstra_legs_cost_and_replay(seed):
    world = _walled(seed)
    ev = OrderEvaluator(world, landmarks=True)
    order = assert_orders_cost_full_dijkstra_legs(world, ev, np.random.default_rng(seed), 2)
    quick, qorder, qactions = ev.repaired_plan(order, quick=True)  # valid, never below the exact cost
    res = tp.simulate(world, qactions)
    assert res.valid
    assert res.t_total == pytest.approx(quick * world.s_per_cell + world.t_handling, rel=1e-12, abs=1e-6)
    assert quick >= ev.repaired(qorder)[0] - 1e-9


def test_landmark_legs_touch_far_fewer_cells_around_walls():
    """Quick legs across a floor cut by long walls: the octile bound floods each wall's shadow (the
    gain grows with the floor: the shadows grow as its area)."""
    size = 160
    q = size // 4
    data = {"grid": {"size": size}, "receptacles": ["drawer", "closet"],
            "obstacles": [{"rect": [q, q, 3 * q, q]}, {"rect": [q, 2 * q, q, 3 * q]}, {"rect": [2 * q, 3 * q, 3 * q, 3 * q]}],
            "random": {"objects": 40, "toss": 20, "seed": 3, "episodes": 1}}
    (sc,) = tp.scenario_instances(tp.parse_scenario(data))
    world = tp.World.from_scenario(sc)
    order = np.random.default_rng(0).permutation(world.n_objects)
    work = {}
    for lm in (False, True):
        ev = OrderEvaluator(world, landmarks=lm)
        quick, _, _ = ev.repaired_plan(order, quick=True)
        work[lm] = ev.last_work
        assert ev.repaired_plan(order)[0] == pytest.approx(ev.repaired(order)[0], rel=1e-12)
    assert work[True] < 0.7 * work[False], work  # 0.59 here; 0.20 on bench_scale's 1000x1000/1000


def test_landmark_fields_are_static_distances_from_receptacle_ports():
    world = _walled(4)
    ev = OrderEvaluator(world, landmarks=True)
    lm = landmark_fields(world.static_free, ev.comp, world.width, world.height, world.reach, world.rec_cell)
    ports = world.reach_cells(int(world.rec_cell[0]), world.static_free)
    ports = ports[ev.comp[ports]]
    dist = np.empty(world.n_cells)
    dijkstra(world.static_free, world.width, world.height, ports.astype(np.int64), np.zeros(len(ports)), dist,
             np.empty(world.n_cells, dtype=np.int64))
    np.testing.assert_allclose(lm[ev.comp, 0], dist[ev.comp], rtol=1e-12)
    assert landmark_fields(world.static_free, ev.comp, world.width, world.height, world.reach, world.rec_cell,
                           use=False).shape == (world.n_cells, 0)
