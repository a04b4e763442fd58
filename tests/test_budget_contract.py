"""Budgets that always end (issue 25): ``budget: {}`` is refused in a file and in a ladder, an
anytime planner refuses an unlimited ``Budget()``, a clock that reads NaN is refused, iterations
are bounded to int64, and anything but a Budget or None is a TypeError naming what was given."""

import math

import pytest

import tidyplan as tp
from tidyplan.budget import FiniteClock
from tidyplan.planners.base import Budget

BASE = """\
grid: {size: [5, 4]}
robot: {start: [0, 0]}
receptacles: {bin: [4, 3]}
objects:
  - {at: [2, 1], primitive: place, receptacle: bin}
  - {at: [1, 3], primitive: toss, receptacle: bin}
"""


@pytest.fixture(scope="module")
def mdp():
    sc = tp.Scenario(width=5, height=4, start=(0, 0), receptacles=(("bin", (4, 3)),),
                     objects=(tp.ObjectSpec((2, 1), "place", "bin"), tp.ObjectSpec((1, 3), "toss", "bin")))
    return tp.CleanupMDP(tp.World.from_scenario(sc))


@pytest.mark.parametrize("entry, field", [
    ("{name: pomcp, budget: {}}", "planners[0].budget"),
    ("{name: ordering, budgets: [{seconds: 1}, {}]}", "planners[0].budgets[1]"),
])
def test_an_empty_budget_is_refused_in_a_file(write_yaml, entry, field):
    with pytest.raises(tp.ScenarioError) as ei:
        tp.load_instances(write_yaml(BASE + f"planners: [{entry}]\n"))
    e = ei.value
    assert e.field == field and "give seconds and/or iterations" in e.detail and "leave the budget out" in e.detail
    assert "\n" not in str(e)


@pytest.mark.parametrize("name", ["mcts", "ordering", "frontier_ordering", "tour"])
def test_an_anytime_planner_refuses_an_unlimited_budget(mdp, name):
    planner = tp.make_planner(name)
    with pytest.raises(ValueError, match=rf"^{name}: an unlimited Budget\(\) would never end its search"):
        planner.plan(mdp, Budget())
    with pytest.raises(ValueError, match="unlimited Budget"):
        planner.controller(mdp, Budget())


def test_planners_that_end_by_themselves_take_an_unlimited_budget(mdp):
    for name in ("greedy", "vi", "frontier"):
        assert tp.simulate(mdp.world, tp.make_planner(name).plan(mdp, Budget()).actions).valid


@pytest.mark.parametrize("name", ["greedy", "vi", "ordering", "mcts", "rtdp"])
@pytest.mark.parametrize("bad", ["2s", 2.0, {"seconds": 2}], ids=repr)
def test_a_budget_is_a_budget_or_none(mdp, name, bad):
    planner = tp.make_planner(name)
    with pytest.raises(TypeError, match=rf"^{name}: budget must be a tidyplan.Budget or None .*got {type(bad).__name__}"):
        planner.plan(mdp, bad)
    with pytest.raises(TypeError, match="budget must be a tidyplan.Budget"):
        planner.controller(mdp, budget=bad)


def test_a_nan_clock_is_refused_at_start_and_when_read():
    with pytest.raises(ValueError, match=r"Budget.clock returned nan; a clock must return a finite number"):
        Budget(seconds=1.0, clock=lambda: math.nan).start()
    reads = iter([0.0, 0.5, math.inf])
    meter = Budget(seconds=1.0, clock=lambda: next(reads)).start()
    assert meter.remaining() == pytest.approx(0.5)
    with pytest.raises(ValueError, match="Budget.clock returned inf"):
        meter.time_up()
    with pytest.raises(TypeError, match="Budget.clock"):
        Budget(seconds=1.0, clock="perf_counter")


def test_a_planner_with_a_nan_clock_stops_with_an_error(mdp):
    for name in ("mcts", "ordering"):
        with pytest.raises(ValueError, match="Budget.clock returned nan"):
            tp.make_planner(name).plan(mdp, Budget(seconds=1.0, iterations=50, clock=lambda: math.nan))


def test_the_clock_stays_checked_through_replace_and_reads_what_it_wraps():
    b = Budget(seconds=1.0, clock=lambda: 7)
    assert isinstance(b.clock, FiniteClock) and b.clock() == 7.0
    assert b.replace(seconds=2.0).clock is b.clock  # not wrapped twice


def test_iterations_are_bounded_to_int64():
    assert Budget(iterations=2**63 - 1).iterations == 2**63 - 1
    for bad in (2**63, 2**70):
        with pytest.raises(ValueError, match=r"Budget.iterations: expected an integer in 1\.\.2\*\*63 - 1"):
            Budget(iterations=bad)
