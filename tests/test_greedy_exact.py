"""The greedy baseline searches only as far as each decision needs (``search.baseline_kernels`` on
``model.wavefront``) and still makes the very plan of one full distance field per decision
(``tests/reference_greedy.py``, the loop as it was): the same objects in the same order, the same
reaching cells and the same moves, on floors full of ties, skips and dead ends."""

from collections import Counter

import numpy as np
import pytest

import tidyplan as tp
from reference_greedy import reference_baseline
from tidyplan.errors import TidyplanError
from tidyplan.model import wavefront as wf
from tidyplan.model.paths import distance_field, moves_along, path_to
from tidyplan.search.baseline import baseline_actions


def random_scenario(rng: np.random.Generator, max_side: int = 15) -> tp.Scenario:
    """A small floor, from sparse to packed (up to 60% of the cells taken), reach 1-3, 1-3 receptacles."""
    w, h = int(rng.integers(3, max_side + 1)), int(rng.integers(3, max_side + 1))
    n_rec = int(rng.integers(1, 4))
    cells = rng.permutation(w * h)[:max(2 + n_rec, int(rng.uniform(0.05, 0.6) * w * h))]
    start, recs, rest = cells[0], cells[1:1 + n_rec], cells[1 + n_rec:]
    n_obj = max(1, int(len(rest) * rng.uniform(0.2, 1.0)))

    def xy(c):
        return int(c % w), int(c // w)

    names = [f"r{i}" for i in range(n_rec)]
    objects = tuple(tp.ObjectSpec(xy(c), "toss" if rng.random() < 0.5 else "place", names[int(rng.integers(n_rec))])
                    for c in rest[:n_obj])
    return tp.Scenario(width=w, height=h, start=xy(start), receptacles=tuple(zip(names, map(xy, recs))),
                       objects=objects, obstacles=tuple(map(xy, rest[n_obj:])), reach=int(rng.choice([1, 1, 1, 2, 3])),
                       v_peak=float(rng.choice([0.45, 1.0, 0.3])), cell_m=float(rng.choice([1.0, 0.5, 0.05, 0.37])))


def walled_scenario(size: int, objects: int, seed: int, cell_m: float = 1.0, reach: int = 1) -> tp.Scenario:
    """The benchmark's floor (three walls, four receptacles), drawn by the ``random:`` machinery."""
    q = size // 4
    walls = [[q, q, 3 * q, q], [q, 2 * q, q, 3 * q], [2 * q, 3 * q, 3 * q, 3 * q]]
    data = {"grid": {"size": size, "cell_m": cell_m}, "receptacles": ["drawer", "closet", "recycling_bin", "storage_box"],
            "obstacles": [{"rect": r} for r in walls], "random": {"objects": objects, "toss": objects // 2, "seed": seed}, "robot": {"reach": reach}}
    return tp.scenario_instances(tp.parse_scenario(data, "<test>"), path="<test>")[0]


def outcome(fn):
    """The plan (actions, order), or the error's message."""
    try:
        return fn()
    except TidyplanError as e:
        return str(e)


@pytest.mark.parametrize("seed", range(4))
def test_same_plan_as_one_full_field_per_decision(seed):
    rng = np.random.default_rng(seed)
    log = Counter()
    for _ in range(50):
        world = tp.World.from_scenario(random_scenario(rng))
        ref = outcome(lambda: reference_baseline(tp.CleanupMDP(world), log=log))
        log["stuck"] += isinstance(ref, str)
        assert outcome(lambda: baseline_actions(tp.CleanupMDP(world))) == ref
    # the sample holds what the partial searches must get right: tied nearest objects, place
    # objects skipped until their receptacle opens, and floors where an object is never reached
    assert log["tie"] > 0 and log["skip"] > 0 and log["stuck"] > 0


def test_same_plan_when_one_receptacle_at_a_time_keeps_its_static_lengths(monkeypatch):
    # a leg starts from its receptacle's static lengths; with room for one, they are dropped and
    # recomputed as the legs alternate between receptacles
    import tidyplan.search.baseline as baseline

    monkeypatch.setattr(baseline, "LOWER_BYTES", 0)
    rng = np.random.default_rng(7)
    log = Counter()
    for _ in range(40):
        world = tp.World.from_scenario(random_scenario(rng))
        ref = outcome(lambda: reference_baseline(tp.CleanupMDP(world), log=log))
        assert outcome(lambda: baseline_actions(tp.CleanupMDP(world))) == ref
        log["recs"] += len(world.rec_cell) > 1 and not isinstance(ref, str) and not world.obj_toss.all()
    assert log["recs"] > 10


def test_same_plan_from_any_state():
    # rtdp finishes its policies with the baseline from the state where a loop starts
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(60):
        world = tp.World.from_scenario(random_scenario(rng))
        on_floor = rng.random(world.n_objects) < 0.6
        free = np.flatnonzero(world.enterable(on_floor))
        cell = int(rng.choice(free))
        ref = outcome(lambda: reference_baseline(tp.CleanupMDP(world), on_floor, cell, who="rtdp"))
        assert outcome(lambda: baseline_actions(tp.CleanupMDP(world), on_floor, cell, who="rtdp")) == ref
        checked += not isinstance(ref, str)
    assert checked > 20


@pytest.mark.parametrize("size, objects, seed, cell_m, reach", [(40, 60, 1, 1.0, 1), (60, 200, 2, 0.05, 1),
                                                               (50, 600, 3, 1.0, 1), (60, 150, 4, 1.0, 2),
                                                               (60, 150, 5, 0.5, 3)])
def test_same_plan_on_walled_floors(size, objects, seed, cell_m, reach):
    world = tp.World.from_scenario(walled_scenario(size, objects, seed, cell_m, reach))
    assert baseline_actions(tp.CleanupMDP(world)) == reference_baseline(tp.CleanupMDP(world))


def _wave_buckets(free, w, h, source, watch, cone_cell=-1, cone_bound=0):
    """Run a wave from ``source`` bucket by bucket; yield (bucket done, dist, parent, hits) each time."""
    W = w + 2
    fp = wf.pad(free, w, h)
    wp = np.zeros(len(fp), dtype=np.uint8)
    wp[wf.pad(watch, w, h)] = 1
    dist, parent, touched, buckets, hits, st = wf.make_wave(len(fp))
    wf.wave_start(dist, parent, touched, buckets, st, wf.pad_cell(source, w))
    inner = np.arange(len(fp)).reshape(h + 2, W)[1:-1, 1:-1].ravel()
    while st[wf.DONE] == 0:
        nh, touched, buckets, hits = wf.wave_bucket(fp, W, dist, parent, touched, buckets, hits, st, wp,
                                                    wf.pad_cell(cone_cell, w) if cone_cell >= 0 else -1, cone_bound)
        par = parent[inner].astype(np.int64)
        par = np.where(par >= 0, (par // W - 1) * w + par % W - 1, par)
        yield int(st[wf.LAST]), dist[inner], par, sorted(int((c // W - 1) * w + c % W - 1) for c in hits[:nh])


@pytest.mark.parametrize("seed", range(3))
def test_wave_is_the_prefix_of_an_exact_dijkstra_field(seed):
    rng = np.random.default_rng(seed)
    for _ in range(40):
        w, h = int(rng.integers(1, 30)), int(rng.integers(1, 30))
        free = rng.random(w * h) > rng.uniform(0.0, 0.5)
        source = int(rng.integers(w * h))
        watch = rng.random(w * h) < 0.2
        full, full_parent = distance_field(free, w, h, [source])  # paths.dial over the whole floor
        for b, dist, parent, hits in _wave_buckets(free, w, h, source, watch):
            done = full < b + 1  # the cells a full field puts in buckets 0..b
            assert np.array_equal(dist[done], full[done]) and np.array_equal(parent[done], full_parent[done])
            assert np.all(dist[~done] >= b + 1)  # nothing beyond is final yet, nor too near
            assert hits == sorted(np.flatnonzero(watch & (np.floor(full) == b)).tolist())
        assert np.array_equal(dist, full) and np.array_equal(parent, full_parent)


@pytest.mark.parametrize("seed", range(3))
def test_a_wave_confined_to_a_cone_is_exact_inside_it(seed):
    # the cone of cone_cell with bound k: cells c with bucket(c) + chebyshev(c, cone_cell) <= k
    rng = np.random.default_rng(100 + seed)
    pruned = 0
    for _ in range(40):
        w, h = int(rng.integers(2, 30)), int(rng.integers(2, 30))
        free = rng.random(w * h) > rng.uniform(0.0, 0.4)
        source, target = (int(c) for c in rng.integers(w * h, size=2))
        full, full_parent = distance_field(free, w, h, [source])
        xs, ys = np.arange(w * h) % w, np.arange(w * h) // w
        cheb = np.maximum(abs(xs - target % w), abs(ys - target // w))
        bound = int(rng.integers(0, w + h))
        inside = np.floor(full) + cheb <= bound  # (never true where full is inf)
        for b, dist, parent, _ in _wave_buckets(free, w, h, source, np.zeros(w * h, dtype=bool), target, bound):
            done = inside & (full < b + 1)
            assert np.array_equal(dist[done], full[done]) and np.array_equal(parent[done], full_parent[done])
        pruned += int(np.isfinite(full).sum() - inside.sum())
    assert pruned > 0  # the cones did leave cells out


def test_a_reused_wave_forgets_its_last_search_and_its_paths_are_dials():
    rng = np.random.default_rng(5)
    w, h = 23, 17
    W = w + 2
    dist, parent, touched, buckets, hits, st = wf.make_wave((w + 2) * (h + 2))
    for _ in range(30):
        free = rng.random(w * h) > 0.3  # a new floor each time: the mask may change between searches
        source = int(rng.integers(w * h))
        fp = wf.pad(free, w, h)
        wf.wave_start(dist, parent, touched, buckets, st, wf.pad_cell(source, w))
        for _ in range(int(rng.integers(1, 60))):
            if st[wf.DONE]:
                break
            _, touched, buckets, hits = wf.wave_bucket(fp, W, dist, parent, touched, buckets, hits, st,
                                                       np.zeros(len(fp), dtype=np.uint8))
        full, full_parent = distance_field(free, w, h, [source])
        ends = np.flatnonzero(full < st[wf.LAST] + 1)
        for end in rng.choice(ends, size=min(5, len(ends)), replace=False):
            moves, n = wf.append_path_moves(parent, W, wf.pad_cell(int(end), w), np.zeros(1, dtype=np.int64), 0)
            assert moves[:n].tolist() == moves_along(path_to(full_parent, int(end)), w)
