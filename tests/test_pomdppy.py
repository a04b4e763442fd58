"""The ``pomdppy`` peer: pomdp-py's POMCP on pomcp's macros, particles and judge (docs/observability.md)."""

import builtins
import itertools

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.model.actions import PICK0
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, make_planner
from tidyplan.planners.explore import observing_planners
from tidyplan.study.po_episode import Judge, clairvoyant, map_world, run_po_episode

SMALL_HOME = """\
name: small-home
grid: {size: [16, 14], cell_m: 1.0}
robot: {start: [2, 2]}
receptacles: {bin: [14, 1], box: [1, 12]}
obstacles:
  - {rect: [0, 7, 5, 7]}     # a wall with a door at x 6..8
  - {rect: [9, 7, 15, 7]}
  - {rect: [10, 2, 11, 4]}   # a table
random: {objects: 4, toss: 2, seed: 3, episodes: 3}
observe: {radius: 3, occlusion: true, count_known: true}
"""


@pytest.fixture(scope="module")
def layouts(tmp_path_factory):
    path = tmp_path_factory.mktemp("home") / "small-home.yaml"
    path.write_text(SMALL_HOME)
    return tp.load_instances(path)


def episode(sc, budget=Budget(iterations=24), **params):
    ctl = make_planner("pomdppy", **params).observing_controller(map_world(sc), sc.observe, budget)
    return ctl, run_po_episode(World.from_scenario(sc), ctl, np.random.default_rng(sc.mc_seed), planner="pomdppy")


def test_pomdppy_is_an_observing_planner():
    assert "pomdppy" in observing_planners()


def test_plans_are_judged_valid_on_small_layouts(layouts):
    pytest.importorskip("pomdp_py")
    for sc in layouts:
        ctl, r = episode(sc)
        world = World.from_scenario(sc)
        assert r.t_total >= clairvoyant(sc)[0] - 1e-6       # never better than knowing everything
        assert sorted(set(a - PICK0 for a in r.actions if a >= PICK0)) == list(range(world.n_objects))
        assert ctl.searches > 0 and ctl.model_calls > 0      # pomdp-py's POMCP made decisions
        assert ctl.iterations == 24 * ctl.searches          # equal simulations: the iterations budget, per decision


def test_a_search_is_deterministic(layouts):
    pytest.importorskip("pomdp_py")
    sc = layouts[0]
    a, b = episode(sc)[1], episode(sc)[1]
    assert a.actions == b.actions and a.t_total == b.t_total


def test_a_seconds_budget_is_respected_under_an_injected_clock(layouts):
    pytest.importorskip("pomdp_py")
    ticks = itertools.count(0.0, 0.01)
    budget = Budget(seconds=0.05, clock=lambda: float(next(ticks)))
    ctl, r = episode(layouts[1], budget)
    assert r.t_total > 0 and ctl.searches > 0
    assert ctl.iterations <= 2 * 6 * ctl.searches         # every reading is 10 ms: a few slices of two per decision


def test_without_pomdp_py_the_error_says_how_to_install_it(monkeypatch, layouts):
    real = builtins.__import__

    def no_pomdp_py(name, *a, **k):
        if name == "pomdp_py" or name.startswith("pomdp_py."):
            raise ImportError("no pomdp_py")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_pomdp_py)
    sc = layouts[0]
    with pytest.raises(tp.TidyplanError, match=r"pomdppy planner needs pomdp-py: pip install pomdp-py \(or tidyplan\[pomdp\]\)"):
        make_planner("pomdppy").observing_controller(map_world(sc), sc.observe, None)
    world = World.from_scenario(sc)
    with pytest.raises(tp.TidyplanError, match="pip install pomdp-py"):
        make_planner("pomdppy").plan(tp.CleanupMDP(world))


def test_the_first_decision_follows_a_macro_the_view_allows(layouts):
    pytest.importorskip("pomdp_py")
    sc = layouts[2]
    world = World.from_scenario(sc)
    ctl = make_planner("pomdppy").observing_controller(map_world(sc), sc.observe, Budget(iterations=40))
    a = ctl.act(Judge(world, sc.observe).view(0))
    assert 0 <= a < PICK0 + world.n_objects and ctl.kind in ("job", "look", "tidy", "explore", "carry")


def test_the_peer_step_marks_the_look_sight_and_reveals_the_particle_objects_there(layouts):
    from tidyplan.planners.pomcp.controller import ParticleSet
    from tidyplan.planners.pomcp.model import macro_transition

    sc = layouts[0]
    world = World.from_scenario(sc)
    ctl = make_planner("pomcp").observing_controller(map_world(sc), sc.observe, Budget(iterations=10))
    view = Judge(world, sc.observe).view(0)
    M, rep, *_ = ctl._decision(view, ctl.base._wanted(view))
    ps = ParticleSet(ctl._set_pool, M.u, float(M.p_toss), M.n_rec, ctl.rng, 3)
    ps.grow(3)
    M = ps.into(M)
    looked = 0
    for k in range(3):
        for b in np.flatnonzero(rep >= 0):
            seen, st, found = np.empty_like(M.root_seen), np.empty_like(M.st0), np.zeros(M.u, np.int64)
            cost, cell, n_found, base = macro_transition(M, k, M.root_cell, M.root_seen, M.st0, np.zeros(M.u, np.int64), 0,
                                                         M.n + b, seen, st, found)
            expect = M.root_seen.copy()
            expect[ctl.base.table.cells(int(rep[b]))] = True
            assert cell == rep[b] and (seen == expect).all() and cost > 0
            hit = {i for i in range(M.u) if expect[M.pcell[k, i]] and not M.root_seen[M.pcell[k, i]]}
            assert set(found[:n_found].tolist()) == hit          # every particle object in the new sight, once
            assert (st[M.nk:M.nk + n_found] == 1).all()         # ... is now a job on the floor
            looked += 1
    assert looked >= 3
