"""Issue 25: partial observability at scale. Sight bookkeeping and the frontier search update only
what a new observation changes, and give exactly what scoring every stand cell gave; the sight
tables' memory is bounded; an episode computes the observable cells once."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tidyplan as tp
from tidyplan.model import observe as observe_module
from tidyplan.model.observe import Observe, SightCounts, SightTable, map_sight, observable_cells, sight_cells
from tidyplan.model.paths import distance_field, path_to, reachable_mask
from tidyplan.model.world import World
from tidyplan.planners.base import make_planner
from tidyplan.planners.explore import controller as explore_controller
from tidyplan.planners.explore.controller import ExploreController, _nearest
from tidyplan.study.po_episode import map_world, run_po_episode
from tests.strategies import dense_floor, feasible, tiny_scenarios


class Checked(ExploreController):
    """frontier's controller, checking each frontier search against the full computation it
    replaced: one Dijkstra field over the known floor and every stand cell's gain scored."""

    checks = 0

    def _nearest_frontier(self, view, ent):
        target, path = super()._nearest_frontier(view, ent)
        m = self.map
        dist, parent = distance_field(ent, m.width, m.height, [view.cell])
        cands = self.stand[ent[self.stand]]
        cands = cands[self.table.gain(cands, self._wanted(view)) > 0]
        want = _nearest(cands, dist, m.width, m.s_per_cell)
        assert target == want
        assert path == (path_to(parent, want) if want >= 0 else [])
        Checked.checks += 1
        return target, path


def checked_episode(sc, seed=0):
    ctl = Checked(map_world(sc), sc.observe, make_planner("greedy"), None, name="frontier")
    res = run_po_episode(World.from_scenario(sc), ctl, np.random.default_rng(seed), planner="frontier")
    return ctl, res


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(sc=tiny_scenarios(min_side=4, max_side=12, max_objects=5, max_obstacles=30, reach=(1, 2)),
       radius=st.integers(0, 3), occlusion=st.booleans(), count_known=st.booleans())
def test_the_frontier_search_equals_scoring_every_stand_cell(sc, radius, occlusion, count_known):
    if not feasible(sc):
        return
    sc = replace(sc, observe=Observe(radius=max(1, sc.reach) + radius, occlusion=occlusion, count_known=count_known))
    checked_episode(sc)


def test_the_frontier_search_equals_scoring_on_explore_yaml_with_noise():
    sc = tp.load_instances("scenarios/explore.yaml", episodes=1)[0]
    sc = replace(sc, dynamics=tp.Dynamics(slip=0.1, grasp_fail=0.1, toss_miss=0.3))
    before = Checked.checks
    ctl, res = checked_episode(sc, seed=3)
    assert Checked.checks - before > 100 and res.deviations > 0


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sc=tiny_scenarios(min_side=3, max_side=12, max_obstacles=40, reach=(1, 3)), radius=st.integers(1, 12),
       occlusion=st.booleans(), data=st.data())
def test_sight_counts_kept_by_drops_equal_counts_from_scratch(sc, radius, occlusion, data):
    world = World.from_scenario(sc)
    ob = Observe(radius, occlusion)
    for max_bytes in (observe_module.SIGHT_TABLE_BYTES, 0):
        table = SightTable(world.static_free, world.width, world.height, world.start, ob, max_bytes=max_bytes,
                           reach=sc.reach)
        wanted = np.array(data.draw(st.lists(st.booleans(), min_size=world.n_cells, max_size=world.n_cells)))
        counts = SightCounts(table, wanted)
        for _ in range(3):
            drop = np.flatnonzero(wanted & (np.arange(world.n_cells) % 3 == data.draw(st.integers(0, 2))))
            counts.drop(drop)
            wanted[drop] = False
            assert counts.count[table.stand].tolist() == table.gain(table.stand, wanted).tolist()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sc=tiny_scenarios(min_side=3, max_side=11, max_obstacles=50, reach=(1, 3)), radius=st.integers(1, 12),
       occlusion=st.booleans())
def test_observable_cells_equal_the_union_of_every_stand_cells_sight(sc, radius, occlusion):
    """Dense walls make pockets the robot cannot enter, which lines of sight reach through corners."""
    world = World.from_scenario(sc)
    table = SightTable(world.static_free, world.width, world.height, world.start, Observe(radius, occlusion),
                       reach=sc.reach)
    stand = reachable_mask(world.static_free, world.width, world.height, world.start)
    want = np.zeros(world.n_cells, dtype=bool)
    for p in np.flatnonzero(stand):
        want[sight_cells(table.blocked, world.width, world.height, int(p), radius, occlusion, sc.reach)] = True
    got = observable_cells(world.static_free, world.width, world.height, world.start, table)
    assert got.tolist() == want.tolist()


def test_an_episode_computes_the_observable_cells_once_and_shares_its_sight_table(monkeypatch):
    """Issue 25: the judge and the controller each built a sight table and the observable cells
    (three times per episode with tour and pomcp); now one per map, shared."""
    calls = []
    real = observe_module.observable_cells
    monkeypatch.setattr(observe_module, "observable_cells", lambda *a, **k: calls.append(1) or real(*a, **k))
    monkeypatch.setattr(observe_module, "_MAP_SIGHT", {})
    sc = dense_floor(5)
    for name in ("frontier", "tour", "pomcp"):
        ctl = make_planner(name).observing_controller(map_world(sc), sc.observe, None)
        run_po_episode(World.from_scenario(sc), ctl, np.random.default_rng(0), planner=name)
    assert len(calls) == 1
    w = World.from_scenario(sc)
    table, _ = map_sight(w.static_free, w.width, w.height, w.start, sc.observe, w.reach)
    assert ctl.base.table is table


def test_sight_memory_stays_bounded_with_a_radius_as_large_as_the_floor(monkeypatch):
    """Issue 25: ``radius: 200`` on 200x200 took 1.6 GB (every row cached on demand, the observable
    cells computed from them); now rows not precomputed are kept up to ``LAZY_BYTES``. Checked on
    a 60x60 floor with radius 60 (a table of 60^4 pairs, not precomputed under a 10 MB bound) with
    the bound at 1 MB (about 35 rows)."""
    monkeypatch.setattr(observe_module, "LAZY_BYTES", 2**20)
    sc = tp.Scenario(width=60, height=60, start=(1, 1), receptacles=(("bin", (58, 58)),),
                     objects=(tp.ObjectSpec((30, 30), "toss", "bin"),),
                     obstacles=tuple((20, y) for y in range(50)) + tuple((40, y) for y in range(10, 60)))
    w = World.from_scenario(sc)
    table = SightTable(w.static_free, 60, 60, w.start, Observe(60), max_bytes=10 * 2**20)
    assert not table.precomputed and table.estimate_bytes > 10 * 2**20
    observable_cells(w.static_free, 60, 60, w.start, table)
    assert table._lazy_bytes == 0  # the observable cells need no row
    for p in table.stand[::20]:
        assert len(table.cells(int(p))) > 0
    assert 0 < table._lazy_bytes <= 2**20 and 20 < len(table._lazy) < len(table.stand[::20])


def test_a_floor_past_the_memory_guard_is_refused_up_front(monkeypatch):
    from tidyplan.errors import PlannerRefusedError

    monkeypatch.setattr(explore_controller, "memory_limit", lambda: 1_000_000)
    sc = replace(dense_floor(5), width=80, height=80)
    with pytest.raises(PlannerRefusedError, match=r"^frontier: an observe: episode on a 80x80 floor needs about "
                                                  r"\d+ MiB .* over the limit of 1 MiB .*use a smaller grid.size"):
        make_planner("frontier").observing_controller(map_world(sc), sc.observe, None)


def test_tours_static_fields_are_bounded_in_bytes_on_a_big_floor(monkeypatch):
    """Without the all-pairs table tour keeps one static field per source cell: 2048 of them were
    8 GB on 1000x1000; now at most ``FIELDS_BYTES`` (256 fields on a 512x512 floor)."""
    from tidyplan.planners.explore import tour

    def legs(side):
        sc = tp.Scenario(width=side, height=side, start=(0, 0), receptacles=(("bin", (side - 1, side - 1)),),
                         objects=(tp.ObjectSpec((5, 5), "toss", "bin"),))
        m = map_world(sc)
        return m, tour.StaticLegs(m, np.arange(m.n_cells, dtype=np.int64))

    m, big = legs(512)
    assert big.D is None and big.kept == 256 and big.kept * 4 * m.n_cells <= tour.FIELDS_BYTES
    monkeypatch.setattr(tour, "FIELDS_BYTES", 3 * 4 * 90 * 90)
    m, small = legs(90)
    assert small.D is None and small.kept == 3
    for c in range(0, 10 * 90, 90):
        small.matrix(np.array([c]), np.array([0]))
    assert len(small._fields) == 3
