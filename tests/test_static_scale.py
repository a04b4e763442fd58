"""The static port model at scale (issue 20 item 2): what it claims exact is exact, the rest are
lower bounds, and under a budget it shrinks ``k_near`` instead of dropping the model.

The reference is networkx's Dijkstra over the static floor's grid graph (obstacles and receptacles
block, objects do not; SPEC section 2's moves; ``test_paths.nx_graph``), independent of the kernels.
"""

import math

import networkx as nx
import numpy as np
import pytest

import tidyplan as tp
from test_paths import nx_graph
from tidyplan.model.paths import clear_field, grid_field, octile, octile_path_free, padded
from tidyplan.search import budgeted
from tidyplan.search.bounds import static
from tidyplan.search.evaluate import OrderEvaluator

TOL = 1e-9


def _floor(size: int, n_obj: int, seed: int, reach: int = 1) -> tp.World:
    """A floor with three wall segments (``benchmarks/bench_scale.py``'s kind) and furniture."""
    q = size // 4
    rng = np.random.default_rng(seed)
    furniture = sorted({(int(x), int(y)) for x, y in zip(rng.integers(0, size, size), rng.integers(0, size, size))})
    data = {"grid": {"size": size}, "receptacles": ["drawer", "closet", "recycling_bin", "storage_box"],
            "obstacles": [{"rect": r} for r in ([q, q, 3 * q, q], [q, 2 * q, q, 3 * q], [2 * q, 3 * q, 3 * q, 3 * q])]
            + [list(c) for c in furniture],
            "random": {"objects": n_obj, "toss": n_obj // 2, "seed": seed, "episodes": 1}, "robot": {"reach": reach}}
    (sc,) = tp.scenario_instances(tp.parse_scenario(data))
    return tp.World.from_scenario(sc)


_GRAPHS: dict = {}


def _ref_field(world, src: int) -> dict:
    """{cell: driving distance} from ``src`` on the static floor (networkx's Dijkstra on the grid
    graph of ``test_paths``, one graph per floor)."""
    key = id(world)
    if key not in _GRAPHS:
        _GRAPHS.clear()
        _GRAPHS[key] = (world, nx_graph(world.static_free, world.width, world.height))
    return nx.single_source_dijkstra_path_length(_GRAPHS[key][1], src)


def _check_model(world, sm, rows: int = 10**9) -> None:
    """SO and RO exact; OO exact where ``OO_exact`` says so, never above the distance elsewhere
    (the OO rows of the first ``rows`` objects)."""
    n = world.n_objects
    ref = _ref_field(world, int(world.start))
    for j in range(n):
        for b in range(sm.obj_np[j]):
            assert sm.SO[j, b] == pytest.approx(ref.get(int(sm.obj_ports[j, b]), math.inf), abs=TOL)
    for r in range(len(world.rec_cell)):
        for q in range(sm.rec_np[r]):
            ref = _ref_field(world, int(sm.rec_ports[r, q]))
            for j in range(n):
                for b in range(sm.obj_np[j]):
                    assert sm.RO[r, j, q, b] == pytest.approx(ref.get(int(sm.obj_ports[j, b]), math.inf), abs=TOL)
    for i in range(min(n, rows)):
        for a in range(sm.obj_np[i]):
            ref = _ref_field(world, int(sm.obj_ports[i, a]))
            for j in range(n):
                for b in range(sm.obj_np[j]):
                    d = ref.get(int(sm.obj_ports[j, b]), math.inf)
                    v = sm.OO[i, j, a, b]
                    if sm.OO_exact[i, j, a, b]:
                        assert v == pytest.approx(d, abs=TOL), (i, j, a, b)
                    else:
                        assert v <= d + TOL, (i, j, a, b, v, d)
                assert np.isinf(sm.OO[i, j, a, sm.obj_np[j]:]).all()  # padding: no such port


@pytest.mark.parametrize("size,n_obj,seed,k_near,reach", [(24, 12, 1, 1, 1), (26, 14, 2, 4, 1), (26, 10, 3, 12, 1),
                                                          (22, 7, 4, 3, 2)])
def test_claimed_exact_entries_equal_dijkstra_and_the_rest_are_below(size, n_obj, seed, k_near, reach):
    world = _floor(size, n_obj, seed, reach)
    assert world.reach == reach
    sm = static.build_static(world, OrderEvaluator(world).comp, k_near)
    assert sm.k_near == k_near
    _check_model(world, sm)
    assert 0.0 < sm.exact_share <= 1.0


def test_every_entry_is_a_lower_bound_where_a_stopped_field_ended_mid_bucket():
    """Before issue 20 a stopped field's radius was its largest settled distance, but Dial settles
    one bucket [b, b + 1) in no order: ports nearer than that radius were left unsettled and got a
    "lower bound" above their distance (on this floor 15.90 for a leg of 15.14 cells)."""
    world = _floor(24, 12, 1)
    sm = static.build_static(world, OrderEvaluator(world).comp, 1)
    n = world.n_objects
    over = 0
    for i in range(n):
        for a in range(sm.obj_np[i]):
            ref = _ref_field(world, int(sm.obj_ports[i, a]))
            for j in range(n):
                for b in range(sm.obj_np[j]):
                    over += sm.OO[i, j, a, b] > ref.get(int(sm.obj_ports[j, b]), math.inf) + TOL
    assert over == 0


def test_grid_field_is_exact_and_its_frontier_bounds_every_unsettled_cell():
    world = _floor(30, 6, 7)
    w, h = world.width, world.height
    fp, W = padded(world.static_free, w, h)
    C = len(fp)
    work = (np.full(C, np.inf), np.full(C, -1, dtype=np.int64), np.empty((3, C), dtype=np.int32),
            np.zeros(C, dtype=np.bool_), np.empty(C, dtype=np.int64))
    target = np.zeros(C, dtype=np.bool_)
    pad = lambda c: (c // w + 1) * W + c % w + 1  # noqa: E731
    src = int(world.start)
    ref = _ref_field(world, src)
    for max_d in (np.inf, 7.0, 12.5):
        dist, lastb, buckets, settled, touched = work
        nt, fr = grid_field(fp, np.int64(W), np.int64(pad(src)), target, 0, max_d, dist, lastb, buckets, settled,
                            touched)
        for c in range(w * h):
            d = ref.get(c, math.inf)
            if settled[pad(c)]:
                assert dist[pad(c)] == pytest.approx(d, abs=TOL)
            else:
                assert d >= fr - TOL, (c, d, fr)
        if max_d == np.inf:
            assert fr == np.inf and nt == len(ref)
        clear_field(dist, lastb, settled, touched, nt)
        assert np.all(np.isinf(dist)) and not settled.any() and np.all(lastb == -1)


def test_octile_path_certificate_is_exact():
    """Where ``octile_path_free`` says an octile path is free, the distance is the octile one."""
    world = _floor(20, 4, 2)
    w = world.width
    free = world.static_free
    cells = [c for c in range(0, world.n_cells, 7) if free[c]]
    hits = 0
    for a in cells[:12]:
        ref = _ref_field(world, a)
        for b in cells:
            if octile_path_free(free, w, a, b):
                hits += 1
                assert ref[b] == pytest.approx(octile(w, a, b), abs=TOL)
    assert hits > 0


class WorkClock:
    """A clock driven by the model's work, not by reads: ``per_field`` seconds per full field,
    ``per_pair`` per (object, nearest object) row of near entries, ``per_row`` per filled row."""

    def __init__(self, per_field: float, per_pair: float, per_row: float):
        self.t = 0.0
        self.per_field, self.per_pair, self.per_row = per_field, per_pair, per_row

    def __call__(self) -> float:
        self.t += 1e-6
        return self.t


def _work_driven(monkeypatch, clock: WorkClock) -> list:
    """Make ``static._Parts``'s calls advance ``clock``; returns the k of every near call."""
    ks = []
    fields, near, fill = static._Parts.fields, static._Parts.near, static._Parts.fill

    def f(self, s0, s1):
        fields(self, s0, s1)
        clock.t += clock.per_field * sum(int(self.rec_np[s // self.P] > s % self.P) if s >= 0 else 1
                                         for s in range(s0, s1))

    def nr(self, k, i0, i1):
        near(self, k, i0, i1)
        ks.append(k)
        clock.t += clock.per_pair * k * (i1 - i0)

    def fl(self, i0, i1):
        fill(self, i0, i1)
        clock.t += clock.per_row * (i1 - i0)

    monkeypatch.setattr(static._Parts, "fields", f)
    monkeypatch.setattr(static._Parts, "near", nr)
    monkeypatch.setattr(static._Parts, "fill", fl)
    return ks


def test_a_timed_build_shrinks_k_near_instead_of_dropping_the_model(monkeypatch):
    """10 s budget, the model's share 4 s: fields 1 s, fill and symmetry 0.5 s, and near entries at
    k_near = 12 another 6 s. The model is built with a smaller k_near (the objects not yet done),
    is still valid, and the stats and the cuts say so."""
    world = _floor(28, 32, 4)
    n = world.n_objects
    n_fields = 1 + int(static._Parts(world, OrderEvaluator(world).comp).rec_np.sum())
    clock = WorkClock(per_field=1.0 / n_fields, per_pair=6.0 / (12 * n), per_row=0.25 / n)
    ks = _work_driven(monkeypatch, clock)
    ev = OrderEvaluator(world)
    meter = tp.Budget(seconds=10.0, clock=clock).start()
    stats: dict = {}
    sm, ports = budgeted.model(world, ev, meter, stats, 12, 0.0, 0.0, 2e9)
    assert ports and stats["model"] == "ports"
    assert 1 <= sm.k_near < 12 and sm.k_near == min(ks) and ks[0] == 12
    assert any("k_near (12 -> " in c for c in meter.report()["cut"])
    assert stats["static_exact_share"] == sm.exact_share > 0
    assert stats["static_model_s"] <= budgeted.STATIC_SHARE * 10.0 + 1.0  # within its share, one chunk late at most
    _check_model(world, sm, rows=6)


def test_a_timed_build_gives_up_only_when_its_fields_cannot_fit(monkeypatch):
    """When the receptacles' fields alone would pass the deadline, the model is dropped (octile)."""
    world = _floor(24, 8, 6)
    clock = WorkClock(per_field=0.5, per_pair=0.0, per_row=0.0)
    _work_driven(monkeypatch, clock)
    meter = tp.Budget(seconds=4.0, clock=clock).start()
    stats: dict = {}
    sm, ports = budgeted.model(world, OrderEvaluator(world), meter, stats, 12, 0.0, 0.0, 2e9)
    assert not ports and stats["model"] == "octile"
    assert any("would not fit the budget" in c for c in meter.report()["cut"])


def test_a_timed_build_with_k_near_0_keeps_the_model():
    """``k_near = 0`` (all of OO lower bounds) is a model, not a give-up: before issue 20 the timed
    build returned its k_near, 0, which also meant "would not fit", and the model was dropped."""
    world = _floor(24, 8, 6)
    meter = tp.Budget(seconds=1000.0, clock=WorkClock(0.0, 0.0, 0.0)).start()
    sm = static.build_static(world, OrderEvaluator(world).comp, 0, meter)
    assert sm is not None and sm.k_near == 0
    assert not sm.OO_exact.any()
    _check_model(world, sm, rows=3)


def test_the_model_of_1000_objects_on_a_million_cells_fits_the_memory_guard():
    """The issue's largest floor (1000x1000, 1000 objects, reach 1: P = 8): the exact evaluation's
    arrays and the static port model (OO, its flags, RO, the sweeps' workspace) fit the default
    ``max_memory`` of 2 GB, so ``budgeted.model`` never drops it for memory there."""

    class Floor:
        n_objects, reach, n_cells, rec_cell = 1000, 1, 1000 * 1000, [0, 1, 2, 3]

    floor_b, model_b = budgeted.memory_estimate(Floor())
    assert model_b >= 9 * 1000**2 * 8**2  # OO (f8) and OO_exact (bool) are counted
    assert floor_b + model_b <= 2e9
