"""``mcts`` keeps a seconds budget, setup included, in every model and mode; refuses what would not fit.

No wall clock anywhere: every budget here runs on an injected clock that advances by a fixed step
on each read, so a run is deterministic and "time" is the planner's own clock reads. Each test
checks that the planner stops when that clock says so (within ``seconds + grace_seconds(seconds)``
of fake time), that its plan replays, and what ``stats["budget"]`` reports.
"""

import dataclasses

import numpy as np
import pytest

import tidyplan as tp
from conftest import GOLDEN
from tidyplan.model.actions import PICK0
from tidyplan.planners.mcts.fallback import fallback_plan
from tidyplan.planners.base import Budget, grace_seconds
from tidyplan.planners.mcts.planner import MCTSPlanner


class FakeClock:
    """Advances by ``step`` on every read; ``reads`` counts them."""

    def __init__(self, step: float):
        self.step, self.t, self.reads = step, 0.0, 0

    def __call__(self) -> float:
        self.t += self.step
        self.reads += 1
        return self.t


def _golden(name="golden-08.yaml"):
    (sc,) = tp.load_instances(GOLDEN / name)
    world = tp.World.from_scenario(sc)
    return world, tp.CleanupMDP(world)


def _tiny():
    sc = tp.Scenario(width=6, height=6, start=(0, 0), receptacles=(("drawer", (5, 5)), ("bin", (5, 0))),
                     obstacles=((2, 2), (2, 3)),
                     objects=(tp.ObjectSpec((1, 4), "toss", "bin"), tp.ObjectSpec((4, 2), "place", "drawer"),
                              tp.ObjectSpec((3, 4), "place", "drawer")))
    world = tp.World.from_scenario(sc)
    return world, tp.CleanupMDP(world)


def _random(size, objects, seed=0, **extra):
    data = {"grid": {"size": size}, "receptacles": ["drawer", "closet", "recycling_bin", "storage_box"],
            "random": {"objects": objects, "toss": objects // 2, "seed": seed, "episodes": 1}}
    data.update(extra)
    (sc,) = tp.scenario_instances(tp.parse_scenario(data))
    world = tp.World.from_scenario(sc)
    return world, tp.CleanupMDP(world)


@pytest.fixture(scope="module")
def medium():
    """100x100, 40 objects: the static model."""
    return _random(100, 40, seed=3)


def _check_run(world, mdp, planner, seconds, step):
    """Plan on a fake clock; the plan must replay and the run end within the budget plus grace."""
    clock = FakeClock(step)
    plan = planner.plan(mdp, Budget(seconds=seconds, clock=clock))
    res = tp.simulate(world, plan.actions)
    assert res.valid
    assert res.t_total == pytest.approx(plan.stats["t_total"], abs=1e-6)
    rep = plan.stats["budget"]
    assert set(rep) == {"requested_s", "requested_iterations", "used_s", "iterations", "cut"}
    assert rep["requested_s"] == seconds and rep["iterations"] == plan.stats["iterations"]
    assert clock.t <= seconds + grace_seconds(seconds)  # the last read of the clock, the report included
    assert rep["used_s"] <= clock.t
    return plan, clock


CASES = [("exact", "jobs", "golden"), ("static", "jobs", "golden"), ("exact", "primitive", "tiny"),
         ("auto", "jobs", "medium")]


@pytest.mark.parametrize("model,mode,floor", CASES)
@pytest.mark.parametrize("seconds,step", [(0.05, 0.001), (0.5, 0.004), (1.0, 0.005)])
def test_a_seconds_budget_holds_on_a_fake_clock(model, mode, floor, seconds, step, medium):
    world, mdp = {"golden": _golden, "tiny": _tiny}.get(floor, lambda: medium)()
    plan, clock = _check_run(world, mdp, MCTSPlanner(model=model, mode=mode), seconds, step)
    assert plan.stats["model"] == ("static" if floor == "medium" else model)


@pytest.mark.parametrize("model,mode,floor", CASES)
def test_setup_counts_against_the_budget(model, mode, floor, medium):
    # every read moves the clock by a whole budget: the deadline has passed by the planner's first
    # timing decision, so only the fallback (made before anything else) can be returned
    world, mdp = {"golden": _golden, "tiny": _tiny}.get(floor, lambda: medium)()
    clock = FakeClock(10.0)
    plan = MCTSPlanner(model=model, mode=mode).plan(mdp, Budget(seconds=1.0, clock=clock))
    res = tp.simulate(world, plan.actions)
    assert res.valid  # the fallback itself, or (exact model) the same plan made by the fallback from the start
    assert res.t_total == pytest.approx(plan.stats["fallback"]["t_total"], abs=1e-6)
    assert plan.stats["budget"]["cut"], plan.stats["budget"]
    assert plan.stats["iterations"] == 0
    assert clock.reads <= 12  # it stopped at once instead of working through its steps


@pytest.mark.slow
def test_more_fake_time_buys_search_and_a_better_plan(medium):
    world, mdp = medium
    short, _ = _check_run(world, mdp, MCTSPlanner(), 0.05, 0.001)
    long, _ = _check_run(world, mdp, MCTSPlanner(), 5.0, 0.0005)
    assert short.stats["budget"]["cut"] and short.stats["fallback"]["used"]
    assert long.stats["iterations"] > 0 and not long.stats["fallback"]["used"]
    assert long.stats["t_total"] < short.stats["t_total"]


def test_iteration_budgets_are_per_decision_and_cut_nothing():
    world, mdp = _golden("golden-05.yaml")
    plan = MCTSPlanner().plan(mdp, Budget(iterations=50))
    assert plan.stats["budget"]["cut"] == [] and plan.stats["budget"]["requested_iterations"] == 50
    assert plan.stats["iterations"] <= 50 * plan.stats["decisions"]
    assert "per decision" in MCTSPlanner.iteration_means and "\n" not in MCTSPlanner.iteration_means


def test_none_is_the_only_default_sentinel():
    p = MCTSPlanner()
    assert p._budget(None, "exact") is MCTSPlanner.default_budget
    assert p._budget(None, "static") is MCTSPlanner.static_budget
    equal = Budget(iterations=MCTSPlanner.default_budget.iterations)
    assert p._budget(equal, "static") is equal  # an explicit budget is never swapped for the default


def test_act_keeps_a_seconds_budget_per_call():
    world, mdp = _golden("golden-04.yaml")
    planner = MCTSPlanner()
    ctl = planner.controller(mdp)
    s, acts = mdp.initial_state, []
    while not mdp.is_terminal(s):
        clock = FakeClock(0.001)
        a = ctl.act(s, Budget(seconds=0.02, clock=clock))
        assert clock.t <= 0.02 + grace_seconds(0.02)
        s, _ = mdp.step(s, a)
        acts.append(a)
    assert tp.simulate(world, acts).valid


# ----------------------------------------------------------------------------- under noise
def test_open_loop_controller_stops_each_decision_at_its_seconds():
    from tidyplan.study.closed_loop import run_episode

    (sc,) = tp.load_instances(GOLDEN.parent / "stochastic-small.yaml")
    world = tp.World.from_scenario(sc)
    mdp = tp.CleanupMDP(world)
    clock = FakeClock(1.0)
    ctl = MCTSPlanner(stochastic_iterations=500).controller(mdp, Budget(seconds=2.5, clock=clock))
    ep = run_episode(world, ctl, np.random.default_rng(0))
    assert np.isfinite(ep.t_total) and ctl.replans > 0
    assert ctl.cut_decisions == sum(1 for d in ctl.decisions)  # every sampled decision hit the clock first
    assert all(d["nodes"] < 500 for d in ctl.decisions)
    # chunked and whole searches grow the same tree: without a clock limit the result is unchanged
    a = MCTSPlanner(stochastic_iterations=200, seed=2).controller(mdp)
    b = MCTSPlanner(stochastic_iterations=200, seed=2).controller(mdp, Budget(iterations=200, seconds=1e9,
                                                                              clock=FakeClock(1e-6)))
    ea, eb = run_episode(world, a, np.random.default_rng(1)), run_episode(world, b, np.random.default_rng(1))
    assert ea.t_total == eb.t_total and ea.path == eb.path and b.cut_decisions == 0


# ----------------------------------------------------------------------------- memory
def test_refuses_a_floor_that_would_not_fit_before_allocating(monkeypatch):
    world, mdp = _random(600, 20, seed=1)
    import tidyplan.planners.mcts.planner as mod

    def boom(*a, **k):
        raise AssertionError("allocated before refusing")

    monkeypatch.setattr(mod, "fallback_plan", boom)
    monkeypatch.setattr(mod, "PortSearch", boom)
    monkeypatch.setattr(mod, "ExactSearch", boom)
    with pytest.raises(tp.PlannerRefusedError, match=r"MiB.*max_memory=1e\+07") as exc:
        MCTSPlanner(max_memory=1e7).plan(mdp)
    assert "600x600" in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(tp.PlannerRefusedError, match="max_memory"):
        MCTSPlanner(max_memory=1e7, model="exact").plan(_random(600, 5, seed=1)[1])


def test_huge_reach_is_planned_not_crashed():
    # a fuzzer's input: reach far past the grid (the job fields once allocated a (2r+1)^2 box);
    # the loader now caps reach (limits.MAX_REACH), and the largest allowed one still plans
    from tidyplan.model.limits import MAX_REACH

    with pytest.raises(tp.ScenarioError, match="reach"):
        _random(12, 4, seed=2, robot={"reach": 10**9})
    world, mdp = _random(12, 4, seed=2, robot={"reach": MAX_REACH})
    assert world.reach == MAX_REACH
    for model in ("exact", "static"):
        try:
            plan = MCTSPlanner(model=model).plan(mdp, Budget(iterations=50))
        except tp.PlannerRefusedError as exc:  # a clean refusal, never a crash
            assert f"reach {MAX_REACH}" in str(exc)
        else:
            assert tp.simulate(world, plan.actions).valid


def test_huge_reach_on_many_objects_is_refused():
    world, mdp = _random(120, 60, seed=2, robot={"reach": 60})
    with pytest.raises(tp.PlannerRefusedError, match="ports"):
        MCTSPlanner().plan(mdp, Budget(seconds=1.0))


# ----------------------------------------------------------------------------- the fallback
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fallback_replays_and_prices_itself(seed):
    world, mdp = _random(40, 12, seed=seed, obstacles=[{"rect": [10, 10, 25, 12]}])
    fb = fallback_plan(world, FakeClock(0.001))
    res = tp.simulate(world, fb.actions)
    assert res.valid and sorted(fb.order) == list(range(12))
    assert res.t_total == pytest.approx(fb.seconds, abs=1e-6)
    assert fb.settled > 0 and fb.rate > 0
    # from a later state, carrying a place object: it places it first, then finishes
    greedy = tp.make_planner("greedy").plan(mdp)
    s = mdp.initial_state
    k = next(i for i, a in enumerate(greedy.actions) if a >= PICK0 and not world.obj_toss[a - PICK0])
    for a in greedy.actions[: k + 1]:
        s, _ = mdp.step(s, int(a))
    on = np.array([((s.done >> j) & 1) == 0 and j != s.carried for j in range(12)])
    tail = fallback_plan(world, FakeClock(0.001), on, s.cell, s.carried)
    full = list(greedy.actions[: k + 1]) + tail.actions
    assert tp.simulate(world, full).valid
