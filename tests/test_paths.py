"""Distance fields: the jitted Dijkstra agrees with networkx on the same 8-grid (no corner cutting)."""

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tidyplan.model.paths import FieldCache, distance_field, moves_along, path_to, reachable_mask

DIRS = [(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)]


def nx_graph(free, w, h):
    g = nx.DiGraph()
    for y in range(h):
        for x in range(w):
            c = y * w + x
            g.add_node(c)
            for dx, dy in DIRS:
                nx_, ny = x + dx, y + dy
                if not (0 <= nx_ < w and 0 <= ny < h) or not free[ny * w + nx_]:
                    continue
                if dx and dy and (not free[y * w + nx_] or not free[ny * w + x]):
                    continue
                g.add_edge(c, ny * w + nx_, weight=math.sqrt(2) if dx and dy else 1.0)
    return g


@st.composite
def grids(draw):
    w = draw(st.integers(1, 9))
    h = draw(st.integers(1, 9))
    free = np.array(draw(st.lists(st.booleans(), min_size=w * h, max_size=w * h)), dtype=bool)
    n_src = draw(st.integers(1, min(3, w * h)))
    src = draw(st.lists(st.integers(0, w * h - 1), min_size=n_src, max_size=n_src, unique=True))
    init = draw(st.lists(st.sampled_from([0.0, 0.5, 1.0, 2.5]), min_size=n_src, max_size=n_src))
    return free, w, h, src, init


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(grids())
def test_dijkstra_matches_networkx(case):
    free, w, h, src, init = case
    dist, parent = distance_field(free, w, h, src, init)
    g = nx_graph(free, w, h)
    g.add_node("S")
    for s, i in zip(src, init):
        g.add_edge("S", s, weight=i)
    ref = nx.single_source_dijkstra_path_length(g, "S")
    for c in range(w * h):
        if c in ref:
            assert dist[c] == np.float64(ref[c]) or abs(dist[c] - ref[c]) < 1e-9
            cells = path_to(parent, c)
            assert cells[0] in src
            # the path's own length equals the distance
            length = sum(math.sqrt(2) if (b % w != a % w and b // w != a // w) else 1.0 for a, b in zip(cells, cells[1:]))
            start_init = init[src.index(cells[0])]
            assert abs(start_init + length - dist[c]) < 1e-9
            assert len(moves_along(cells, w)) == len(cells) - 1
        else:
            assert np.isinf(dist[c])


def test_no_corner_cutting():
    # 2x2 grid, free diagonal cells, blocked off-diagonal: the diagonal move is illegal.
    free = np.array([True, False, False, True])
    dist, _ = distance_field(free, 2, 2, [0])
    assert np.isinf(dist[3])
    assert not reachable_mask(free, 2, 2, 0)[3]
    free[1] = True
    dist, _ = distance_field(free, 2, 2, [0])
    assert dist[3] == 2.0  # around the corner, not sqrt(2)


def test_field_cache_reuses_fields():
    import tidyplan as tp

    sc = tp.Scenario(width=5, height=5, start=(0, 0), receptacles=(("bin", (4, 4)),),
                     objects=(tp.ObjectSpec((2, 2), "toss", "bin"),))
    cache = FieldCache(tp.World.from_scenario(sc))
    floor = np.array([True])
    a = cache.get(floor, [0])
    b = cache.get(floor, [0])
    assert a is b and cache.hits == 1 and cache.misses == 1
    c = cache.get(np.array([False]), [0])
    assert c is not a and cache.misses == 2
    assert np.isinf(a[0][12]) and c[0][12] == 2 * math.sqrt(2)


def test_field_cache_is_bounded_in_bytes():
    """The cache evicts by bytes as well as by count, and always keeps the newest field."""
    import tidyplan as tp
    from tidyplan.model.paths import FieldCache

    sc = tp.load_instances("tests/data/golden/golden-00.yaml")[0]
    world = tp.World.from_scenario(sc)
    on_floor = np.ones(world.n_objects, dtype=bool)
    one = FieldCache(world).get(on_floor, [0])
    per_field = sum(a.nbytes for a in one)
    cache = FieldCache(world, max_bytes=int(2.5 * per_field))
    for src in range(6):
        cache.get(on_floor, [src])
    assert len(cache._fields) == 2 and cache.nbytes == 2 * per_field
    tiny = FieldCache(world, max_bytes=1)
    d, _ = tiny.get(on_floor, [3])
    assert len(tiny._fields) == 1 and np.array_equal(d, cache.get(on_floor, [3])[0])


@pytest.mark.parametrize("seed", range(4))
def test_reachable_mask_is_the_8_move_component(seed):
    # the 4-neighbour flood must find exactly the cells the 8-move Dijkstra (checked against networkx
    # above) reaches: a legal diagonal always has both straight detours free
    rng = np.random.default_rng(seed)
    w, h = 23, 17
    free = rng.random(w * h) > 0.35 + 0.05 * seed
    start = int(np.flatnonzero(free)[0])
    dist, _ = distance_field(free, w, h, [start])
    assert np.array_equal(reachable_mask(free, w, h, start), np.isfinite(dist))
