"""Partial observability (SPEC section 8): the sight kernel against a plain reading of the spec,
the knowledge state, and the observe: block of scenario files."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tidyplan as tp
from tidyplan.errors import ScenarioError
from tidyplan.model.observe import Knowledge, Observe, SightTable, observable_cells, sight_cells
from tidyplan.study.files import parse_scenario
from tidyplan.model.world import World
from tests.strategies import tiny_scenarios


# ----------------------------------------------------------------------------- a plain reading of SPEC 8
def bresenham(p, c):
    """Cells of the standard integer Bresenham line p -> c, stepping along the longer axis."""
    (x0, y0), (x1, y1) = p, c
    dx, dy = abs(x1 - x0), abs(y1 - y0)
    sx = 1 if x1 >= x0 else -1
    sy = 1 if y1 >= y0 else -1
    pts = []
    if dx >= dy:
        d, y = 2 * dy - dx, y0
        for i in range(dx + 1):
            pts.append((x0 + i * sx, y))
            if d > 0:
                y += sy
                d -= 2 * dx
            d += 2 * dy
    else:
        d, x = 2 * dx - dy, x0
        for i in range(dy + 1):
            pts.append((x, y0 + i * sy))
            if d > 0:
                x += sx
                d -= 2 * dy
            d += 2 * dx
    assert pts[0] == p and pts[-1] == c
    return pts


def seen_from(sc: tp.Scenario, p, radius: int, occlusion: bool, near: int = 1) -> set:
    """SPEC 8, read literally: Chebyshev radius; with occlusion, one of the two lines is clear of
    obstacle and receptacle cells strictly between its ends, or the cell is within reach."""
    blocking = set(map(tuple, sc.obstacles)) | {c for _, c in sc.receptacles}
    out = set()
    for x in range(sc.width):
        for y in range(sc.height):
            c = (x, y)
            if max(abs(x - p[0]), abs(y - p[1])) > radius:
                continue
            if not occlusion or max(abs(x - p[0]), abs(y - p[1])) <= near or any(not (set(line[1:-1]) & blocking) for line in (bresenham(p, c), bresenham(c, p))):
                out.add(c)
    return out


def _cells(world, idx):
    return {world.xy(int(i)) for i in idx}


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sc=tiny_scenarios(max_side=9, max_obstacles=14), radius=st.integers(1, 9), occlusion=st.booleans(),
       near=st.integers(1, 3), data=st.data())
def test_sight_kernel_matches_spec(sc, radius, occlusion, near, data):
    world = World.from_scenario(sc)
    p = data.draw(st.sampled_from(range(world.n_cells)))
    got = _cells(world, sight_cells(~world.static_free, world.width, world.height, p, radius, occlusion, near))
    assert got == seen_from(sc, world.xy(p), radius, occlusion, near)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sc=tiny_scenarios(max_side=8, max_obstacles=12), radius=st.integers(1, 4), occlusion=st.booleans())
def test_sight_table_precomputed_and_lazy_agree_with_spec(sc, radius, occlusion):
    world = World.from_scenario(sc)
    ob = Observe(radius, occlusion)
    full = SightTable(world.static_free, world.width, world.height, world.start, ob)
    lazy = SightTable(world.static_free, world.width, world.height, world.start, ob, max_bytes=0)
    assert full.precomputed and not lazy.precomputed
    for p in range(world.n_cells):
        want = seen_from(sc, world.xy(p), radius, occlusion)
        assert _cells(world, full.cells(p)) == want
        assert _cells(world, lazy.cells(p)) == want
    unseen = np.zeros(world.n_cells, dtype=bool)
    unseen[::2] = True
    cells = np.arange(world.n_cells)
    assert full.gain(cells, unseen).tolist() == lazy.gain(cells, unseen).tolist() == \
        [int(unseen[full.cells(int(c))].sum()) for c in cells]
    # observable: seen from some cell reachable on the object-free map
    reach = tp.World.from_scenario(replace(sc, objects=()))
    from tidyplan.model.paths import reachable_mask

    stand = reachable_mask(reach.static_free, world.width, world.height, world.start)
    want = set().union(*(seen_from(sc, world.xy(int(p)), radius, occlusion) for p in np.flatnonzero(stand)))
    obs = observable_cells(world.static_free, world.width, world.height, world.start, full)
    assert _cells(world, np.flatnonzero(obs)) == want


def test_occlusion_by_a_wall_and_both_directions():
    # a wall at x = 2 from y = 0..3 hides everything behind it from (0, 0)
    sc = tp.Scenario(width=6, height=4, start=(0, 0), receptacles=(("bin", (5, 3)),),
                     objects=(tp.ObjectSpec((4, 1), "toss", "bin"),), obstacles=tuple((2, y) for y in range(4)))
    world = World.from_scenario(sc)
    seen = _cells(world, sight_cells(~world.static_free, 6, 4, 0, 5, True))
    assert (2, 1) in seen and (3, 0) not in seen and (4, 1) not in seen
    assert (1, 3) in seen  # nothing between
    assert (3, 0) in _cells(world, sight_cells(~world.static_free, 6, 4, 0, 5, True, 3))  # within reach 3
    # the two directions differ on a tie: (0,0)->(2,1) passes (1,0), (2,1)->(0,0) passes (1,1)
    assert bresenham((0, 0), (2, 1))[1] == (1, 0) and bresenham((2, 1), (0, 0))[1] == (1, 1)
    sc2 = tp.Scenario(width=4, height=3, start=(0, 0), receptacles=(("bin", (3, 2)),),
                      objects=(tp.ObjectSpec((3, 0), "toss", "bin"),), obstacles=((1, 0),))
    w2 = World.from_scenario(sc2)
    assert (2, 1) in _cells(w2, sight_cells(~w2.static_free, 4, 3, 0, 3, True))  # one clear line suffices


def test_knowledge_numbers_objects_in_discovery_order():
    sc = tp.Scenario(width=9, height=1, start=(4, 0), receptacles=(("bin", (8, 0)),),
                     objects=(tp.ObjectSpec((0, 0), "toss", "bin"), tp.ObjectSpec((6, 0), "place", "bin"),
                              tp.ObjectSpec((3, 0), "toss", "bin")))
    world = World.from_scenario(sc)
    k = Knowledge(world.n_cells)
    t = SightTable(world.static_free, 9, 1, world.start, Observe(2, True))
    assert k.see(t.cells(4), world.obj_at, world.obj_toss, world.obj_rec) == 2
    assert k.truth_of == [1, 2]  # found together: instance order
    assert [o.cell for o in k.objects] == [6, 3] and k.objects[1].toss and not k.objects[0].toss
    assert k.see(t.cells(2), world.obj_at, world.obj_toss, world.obj_rec) == 1 and k.truth_of == [1, 2, 0]
    assert k.see(t.cells(2), world.obj_at, world.obj_toss, world.obj_rec) == 0


# ----------------------------------------------------------------------------- the observe: block
BASE = {"grid": {"size": 8}, "robot": {"start": [0, 0]}, "receptacles": {"bin": [7, 7]},
        "objects": [{"at": [5, 5], "primitive": "toss", "receptacle": "bin"}]}


def test_observe_block_loads_into_the_instances():
    sf = parse_scenario({**BASE, "observe": {"radius": 3, "count_known": False}})
    sc = tp.scenario_instances(sf)[0]
    assert sc.observe == Observe(radius=3, occlusion=True, count_known=False)
    assert tp.scenario_instances(parse_scenario(BASE))[0].observe is None
    assert parse_scenario({**BASE, "observe": {}}).observe.radius == 6


@pytest.mark.parametrize("observe, robot, field, text", [
    ({"radius": 0}, {}, "observe.radius", "greater than or equal to 1"),
    ({"radius": 2}, {"reach": 3}, "observe.radius", "radius >= max(1, robot.reach) = 3"),
    ({"radius": 2.5}, {}, "observe.radius", "valid integer"),
    ({"occlusion": "yes"}, {}, "observe.occlusion", "valid boolean"),
    ({"count_known": 1}, {}, "observe.count_known", "valid boolean"),
    ({"radius": 3, "occlusoin": True}, {}, "observe.occlusoin", "did you mean 'occlusion'"),
])
def test_observe_block_is_validated(observe, robot, field, text):
    with pytest.raises(ScenarioError) as exc:
        parse_scenario({**BASE, "robot": {"start": [0, 0], **robot}, "observe": observe}, "my.yaml")
    assert exc.value.file == "my.yaml" and exc.value.field == field and text in exc.value.detail


def test_scenario_in_code_is_held_to_the_same_rules():
    sc = tp.scenario_instances(parse_scenario(BASE))[0]
    with pytest.raises(ScenarioError, match="observe.radius"):
        replace(sc, reach=2, observe=Observe(radius=1))
    with pytest.raises(ScenarioError, match="observe"):
        replace(sc, observe={"radius": 3})
    assert replace(sc, reach=2, observe=Observe(radius=2)).observe.radius == 2


def test_planners_that_cannot_observe_are_refused_naming_those_that_can():
    with pytest.raises(ScenarioError) as exc:
        parse_scenario({**BASE, "observe": {"radius": 3}, "planners": ["frontier", "greedy"]}, "my.yaml")
    assert exc.value.field == "planners[1]"
    assert "cannot act under partial observability" in exc.value.detail
    for name in ("frontier", "frontier_ordering", "coverage"):
        assert name in exc.value.detail
    parse_scenario({**BASE, "observe": {"radius": 3}, "planners": ["frontier", "coverage", "frontier_ordering"]})


def test_cli_planner_flag_is_refused_too(write_yaml):
    import yaml

    from tidyplan.study.suite import prepare_study

    p = write_yaml(yaml.safe_dump({**BASE, "observe": {"radius": 3}}))
    with pytest.raises(ScenarioError, match="planner 'ordering'.*use one of: coverage, frontier, frontier_ordering"):
        prepare_study(p, ["ordering"])
    study = prepare_study(p)
    assert [t.planner for t in study.tasks] == ["frontier"]  # the reference under observe:
