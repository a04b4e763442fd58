"""The ``tour`` planner: its local search and its decisions (docs/observability.md)."""

import itertools

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.model.observe import Observe
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, make_planner
from tidyplan.planners.explore import tour as tour_module
from tidyplan.planners.explore.tour import StaticLegs
from tidyplan.planners.explore.tour_kernels import improve_pass, nearest_order, tour_cost
from tidyplan.study.po_episode import Judge, map_world, run_po_episode


def room(observe=Observe(radius=2)) -> tp.Scenario:
    """A 12x8 room with a wall (door at y = 6..7), four objects, two behind it."""
    objs = (tp.ObjectSpec((9, 1), "toss", "bin"), tp.ObjectSpec((10, 5), "place", "box"),
            tp.ObjectSpec((2, 6), "place", "bin"), tp.ObjectSpec((7, 3), "toss", "box"))
    return tp.Scenario(width=12, height=8, start=(1, 1), receptacles=(("bin", (0, 7)), ("box", (11, 0))),
                       objects=objs, obstacles=tuple((5, y) for y in range(6)), observe=observe)


def local_search(cost, n):
    order = nearest_order(cost, n)
    while improve_pass(cost, order, n, 1):
        pass
    return order


@pytest.mark.parametrize("seed", range(40))
def test_local_search_keeps_a_permutation_and_never_loses(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 8))
    cost = rng.random((n + 1, n)) * 10
    start = tour_cost(cost, nearest_order(cost, n), n)
    order = nearest_order(cost, n)
    c = start
    while improve_pass(cost, order, n, 1):  # every applied move lowers the cost
        c2 = tour_cost(cost, order, n)
        assert c2 < c - 1e-12
        c = c2
    assert sorted(order.tolist()) == list(range(n))
    best = min(tour_cost(cost, np.array(p), n) for p in itertools.permutations(range(n)))
    assert best - 1e-9 <= c <= start + 1e-12


@pytest.mark.parametrize("seed", range(20))
def test_local_search_ends_where_no_segment_move_or_reversal_helps(seed):
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(2, 12))
    cost = rng.random((n + 1, n)) * 10
    order = local_search(cost, n)
    c = tour_cost(cost, order, n)
    o = order.tolist()
    for L in range(1, 4):
        for i in range(n - L + 1):
            seg, rest = o[i:i + L], o[:i] + o[i + L:]
            for at in range(len(rest) + 1):
                for s in (seg, seg[::-1]):
                    assert tour_cost(cost, np.array(rest[:at] + s + rest[at:]), n) >= c - 1e-9
    for i, j in itertools.combinations(range(n), 2):
        t = o[:i] + o[i:j + 1][::-1] + o[j + 1:]
        assert tour_cost(cost, np.array(t), n) >= c - 1e-9


def test_static_legs_by_fields_equal_the_all_pairs_table(monkeypatch):
    w = World.from_scenario(room(observe=None))
    stand = np.flatnonzero(w.static_free)
    table = StaticLegs(w, stand)
    assert table.D is not None
    monkeypatch.setattr("tidyplan.model.paths.ALL_PAIRS_BYTES", 0)
    fields = StaticLegs(w, stand)
    assert fields.D is None
    src, dst = stand[::3], stand[::2]
    assert np.allclose(table.matrix(src, dst), fields.matrix(src, dst))


def test_first_decision_follows_the_tour_and_every_episode_is_valid():
    sc = room()
    ctl = make_planner("tour").observing_controller(map_world(sc), sc.observe, Budget(iterations=500))
    judge = Judge(World.from_scenario(sc), sc.observe)
    ctl.act(judge.view(0))
    assert ctl.tours == 1 and ctl.last  # nothing known yet: the tour is all viewpoints
    assert ctl.kind == "look" and ctl.target == -1 - ctl.last[0]
    for seed in range(3):
        c = make_planner("tour").observing_controller(map_world(sc), sc.observe, None)
        res = run_po_episode(World.from_scenario(sc), c, np.random.default_rng(seed), planner="tour")
        assert res.t_total == pytest.approx(res.t_travel + res.t_handling) and c.tours > 0


def test_an_iterations_budget_caps_the_moves_of_a_decision(monkeypatch):
    monkeypatch.setattr(tour_module, "CHUNK", 1)
    sc = room(observe=Observe(radius=1))
    ctl = make_planner("tour").observing_controller(map_world(sc), sc.observe, Budget(iterations=1))
    ctl.act(Judge(World.from_scenario(sc), sc.observe).view(0))
    assert ctl.moves <= 1  # one move of the warm start's search, then the budget is spent


def test_tour_takes_the_all_pairs_table_from_model_paths_not_from_pomcp():
    """The static all-pairs table is the model's (``paths.static_pairs``): a tour episode's
    controller imports no other planner, and pomcp and tour share the one cached table."""
    import subprocess
    import sys

    code = ("import sys, numpy as np\n"
            "from tests.test_tour import room\n"
            "from tidyplan.planners.base import make_planner\n"
            "from tidyplan.study.po_episode import map_world\n"
            "sc = room()\n"
            "ctl = make_planner('tour').observing_controller(map_world(sc), sc.observe, None)\n"
            "assert ctl.legs.D is not None\n"
            "print(sorted(m for m in sys.modules if m.startswith('tidyplan.planners.pomcp.')\n"
            "             and m != 'tidyplan.planners.pomcp.planner'))\n")  # the registry lists pomcp
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
    from tidyplan.model.paths import all_pairs, static_pairs

    sc = room()
    m = map_world(sc)
    tour = make_planner("tour").observing_controller(m, sc.observe, None)
    pomcp = make_planner("pomcp").observing_controller(m, sc.observe, None)
    assert tour.legs.D is pomcp.D is static_pairs(m.static_free, m.width, m.height, tour.base.stand)
    assert np.array_equal(tour.legs.D, all_pairs(m.static_free, m.width, m.height, tour.base.stand))


@pytest.mark.parametrize("seed,m", [(271, 1), (276, 0), (276, 1)])
def test_under_noise_the_endgame_never_gets_an_infeasible_floor(seed, m):
    """Dense floors under observe: and noise where a missed toss landed in a walled-in pocket and
    tour's endgame ordering raised a bare ValueError ('the exact DP found no complete plan');
    misses land only where the object can still be done, so the episode finishes."""
    from dataclasses import replace

    from tests.strategies import dense_floor
    from tidyplan.model.dynamics import Dynamics

    sc = replace(dense_floor(seed), dynamics=Dynamics(slip=0.1, grasp_fail=0.1, toss_miss=0.5))
    ctl = make_planner("tour").observing_controller(map_world(sc), sc.observe, None)
    res = run_po_episode(World.from_scenario(sc), ctl, np.random.default_rng(m), planner="tour")
    assert res.t_total > 0 and res.deviations > 0
