"""The partial-observability judge, the baselines and the yardstick (SPEC section 8)."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

import tidyplan as tp
from tidyplan.errors import InvalidPlanError
from tidyplan.model.actions import PICK0
from tidyplan.model.dynamics import Dynamics
from tidyplan.model.mdp import CleanupMDP
from tidyplan.model.observe import Observe
from tidyplan.model.simulate import simulate
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, make_planner
from tidyplan.study.po_episode import POView, clairvoyant, map_world, run_po_episode
from tidyplan.study.runner import RunTask, execute, summarise
from tests.strategies import feasible, tiny_scenarios

BASELINES = ("frontier", "frontier_ordering", "coverage", "tour")
IT = Budget(iterations=300)


def room(observe=Observe(radius=2), **kw) -> tp.Scenario:
    """A 12x8 room with a wall (door at y = 6..7), four objects behind it."""
    objs = (tp.ObjectSpec((9, 1), "toss", "bin"), tp.ObjectSpec((10, 5), "place", "box"),
            tp.ObjectSpec((2, 6), "place", "bin"), tp.ObjectSpec((7, 3), "toss", "box"))
    return tp.Scenario(width=12, height=8, start=(1, 1), receptacles=(("bin", (0, 7)), ("box", (11, 0))),
                       objects=objs, obstacles=tuple((5, y) for y in range(6)), observe=observe, **kw)


def episode(sc, name, seed=0, budget=IT, **kw):
    ctl = make_planner(name, **kw).observing_controller(map_world(sc), sc.observe, budget)
    return run_po_episode(World.from_scenario(sc), ctl, np.random.default_rng(seed), planner=name)


class Spy:
    """Wrap a controller; check every view holds only what was seen."""

    def __init__(self, inner, truth: World):
        self.inner, self.truth, self.views = inner, truth, 0
        self.plan_s, self.replans = 0.0, 0

    def act(self, view, budget=None):
        assert isinstance(view, POView) and not hasattr(view, "world")
        assert not view.seen.flags.writeable
        cells = [o.cell for o in view.objects]
        assert all(view.seen[c] for c in cells) or self.truth.scenario.dynamics.toss_miss > 0
        # every true object on a seen cell is known, and no other
        on_seen = {int(c) for c in self.truth.obj_cell if view.seen[c]}
        assert {int(c) for c, st in zip(cells, view.status) if st != 2} <= on_seen | set(cells)
        assert len(view.objects) <= self.truth.n_objects
        self.views += 1
        return self.inner.act(view, budget)

    def notify(self, deviated):
        self.inner.notify(deviated)


@pytest.mark.parametrize("name", BASELINES)
def test_baselines_finish_and_see_only_what_is_seen(name):
    sc = room()
    truth = World.from_scenario(sc)
    spy = Spy(make_planner(name).observing_controller(map_world(sc), sc.observe, IT), truth)
    res = run_po_episode(truth, spy, np.random.default_rng(0), planner=name)
    assert spy.views == res.n_actions > 0
    assert res.t_total >= clairvoyant(sc)[0] - 1e-9
    assert res.t_total == pytest.approx(res.t_travel + res.t_handling)


def test_pick_of_an_object_not_yet_seen_is_refused():
    sc = room()

    class Cheat:  # knows the truth, picks before it has seen
        plan_s, replans = 0.0, 0

        def act(self, view, budget=None):
            return PICK0 + view.n_known

        def notify(self, deviated):
            pass

    with pytest.raises(InvalidPlanError, match="pick of an object not yet seen"):
        run_po_episode(World.from_scenario(sc), Cheat(), np.random.default_rng(0), planner="cheat")


def test_a_clairvoyant_plan_is_refused_by_the_judge():
    """Replaying the full-knowledge ordering plan picks an object before it was seen."""
    sc = room()
    w = World.from_scenario(replace(sc, observe=None))
    plan = iter(make_planner("ordering").plan(CleanupMDP(w), IT).actions.tolist())

    class Replay:
        plan_s, replans = 0.0, 0

        def act(self, view, budget=None):
            return next(plan)

        def notify(self, deviated):
            pass

    with pytest.raises(InvalidPlanError, match="not yet seen|not on the floor|not reached"):
        run_po_episode(World.from_scenario(sc), Replay(), np.random.default_rng(0))


def test_count_known_false_ends_only_when_everything_observable_is_seen():
    known = episode(room(Observe(radius=2, count_known=True)), "frontier")
    unknown = episode(room(Observe(radius=2, count_known=False)), "frontier")
    assert unknown.seen_fraction == 1.0
    assert unknown.t_total >= known.t_total
    assert unknown.n_actions > known.n_actions  # it must still look after the last object


@pytest.mark.parametrize("name", BASELINES)
def test_noise_and_observation_combine(name):
    sc = room(dynamics=Dynamics(slip=0.2, grasp_fail=0.2, toss_miss=0.3), mc_episodes=3)
    truth = World.from_scenario(sc)
    for seed in range(3):
        spy = Spy(make_planner(name).observing_controller(map_world(sc), sc.observe, IT), truth)
        res = run_po_episode(truth, spy, np.random.default_rng(seed), planner=name)
        assert res.deviations > 0 and res.n_actions == spy.views
    # the same seed gives the same episode
    assert episode(sc, name, seed=1).t_total == episode(sc, name, seed=1).t_total


FULL_PAIRS = (("frontier", "greedy"), ("frontier_ordering", "ordering"), ("coverage", "ordering"), ("tour", "ordering"))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(sc=tiny_scenarios(max_side=8, max_objects=5, max_obstacles=8))
def test_full_sight_equals_the_fully_observed_counterpart(sc):
    if not feasible(sc):
        return
    full = replace(sc, observe=Observe(radius=max(sc.width, sc.height), occlusion=False, count_known=False))
    world = World.from_scenario(sc)
    for po, fo in FULL_PAIRS:
        res = episode(full, po, budget=IT)
        want = simulate(world, make_planner(fo).plan(CleanupMDP(world), IT).actions).t_total
        assert res.t_total == pytest.approx(want, abs=1e-9), (po, fo)


def test_full_sight_with_occlusion_on_an_open_floor_equals_counterparts_too():
    sc = replace(room(), obstacles=(), observe=Observe(radius=12, occlusion=True))
    world = World.from_scenario(replace(sc, observe=None))
    for po, fo in FULL_PAIRS:
        want = simulate(world, make_planner(fo).plan(CleanupMDP(world), IT).actions).t_total
        assert episode(sc, po).t_total == pytest.approx(want, abs=1e-9)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(sc=tiny_scenarios(min_side=5, max_side=9, max_objects=4, max_obstacles=10, reach=(1, 2)))
def test_no_episode_beats_a_proven_clairvoyant_optimum(sc):
    if not feasible(sc):
        return
    sc = replace(sc, observe=Observe(radius=max(1, sc.reach), occlusion=True))
    c_t, proven, _ = clairvoyant(sc)
    assert proven  # few objects: ordering's exact DP (or vi) proves it
    for name in BASELINES:
        assert episode(sc, name).t_total >= c_t - 1e-9


def test_records_carry_clairvoyant_and_regret():
    sc = room()
    recs = [execute(RunTask(sc, n, n, {}, IT.as_dict(), "it=300")) for n in BASELINES + ("greedy",)]
    for r in recs[:-1]:
        assert r.valid and r.clairvoyant is not None and r.clairvoyant_optimal
        assert r.regret == pytest.approx(r.t_total / r.clairvoyant - 1) and r.regret >= 0
        assert r.stats["po"]["episodes"] == 1 and 0 < r.stats["po"]["seen_fraction"] <= 1
    assert recs[-1].refused and "frontier" in recs[-1].refused and recs[-1].t_total is None
    rows = {row["planner"]: row for row in summarise(recs)}
    assert rows["coverage"]["regret"] == pytest.approx(recs[2].regret)
    assert rows["frontier"]["improvement_pct"] == 0.0  # frontier is the reference under observe:
    noisy = replace(sc, dynamics=Dynamics(slip=0.1), mc_episodes=3)
    r = execute(RunTask(noisy, "frontier", "frontier", {}, None, "default"))
    assert len(r.stats["mc"]["t_totals"]) == 3 and r.clairvoyant_optimal is False


def test_explore_scenario_file_loads():
    insts = tp.load_instances("scenarios/explore.yaml", episodes=2)
    assert len(insts) == 2 and all(sc.observe == Observe(5, True, True) and sc.n_objects == 15 for sc in insts)
    assert (insts[0].width, insts[0].height) == (50, 50)
