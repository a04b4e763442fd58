"""The budget contract: a frozen Budget, None as the only default sentinel, the meter's deadline
and report, and the record's ``stats.budget``; no wall-clock asserts (an injected clock)."""

import dataclasses
import math

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.planners.base import Budget, BudgetMeter, grace_seconds
from tidyplan.study.runner import budget_report


class FakeClock:
    """A clock that advances ``step`` seconds on every read."""

    def __init__(self, step: float = 0.1):
        self.t, self.step, self.reads = 0.0, step, 0

    def __call__(self) -> float:
        self.reads += 1
        self.t += self.step
        return self.t


def test_budget_is_frozen():
    b = Budget(seconds=2.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.seconds = 5.0  # type: ignore[misc]
    assert b.replace(seconds=5.0).seconds == 5.0 and b.seconds == 2.0


def test_planner_defaults_are_not_shared_mutable_state():
    """No planner can change another's default: every class default is a frozen Budget."""
    for name in ("greedy", "vi", "rtdp", "ordering", "mcts"):
        cls = tp.resolve_planner(name)
        with pytest.raises(dataclasses.FrozenInstanceError):
            cls.default_budget.seconds = 123.0


@pytest.mark.parametrize("kw", [{"iterations": 0}, {"iterations": -3}, {"iterations": 2.5}, {"iterations": True},
                                {"seconds": 0}, {"seconds": -1.0}, {"seconds": math.inf}, {"seconds": math.nan},
                                {"seconds": "2"}])
def test_budget_rejects_nonsense(kw):
    with pytest.raises(ValueError, match="Budget"):
        Budget(**kw)


def test_grace():
    assert grace_seconds(0.05) == 0.05 and grace_seconds(0.5) == 0.05
    assert grace_seconds(10.0) == pytest.approx(0.5)


def test_meter_deadline_remaining_and_report():
    clock = FakeClock(0.25)
    m = Budget(seconds=1.0, iterations=10, clock=clock).start()  # t0 = 0.25, deadline 1.25
    assert m.deadline == pytest.approx(1.25)
    assert m.remaining() == pytest.approx(0.75)  # read at 0.5
    assert not m.time_up()  # 0.75
    m.tick(3)
    m.cut("lower bound")
    m.cut("lower bound")
    assert not m.time_up()  # 1.0
    assert m.time_up()  # 1.25
    rep = m.report()
    assert rep["requested_s"] == 1.0 and rep["requested_iterations"] == 10 and rep["iterations"] == 3
    assert rep["cut"] == ["lower bound"]
    assert rep["used_s"] == pytest.approx(1.25)


def test_meter_iterations_without_seconds():
    m = BudgetMeter(Budget(iterations=2))
    assert m.deadline is None and m.remaining() == math.inf and not m.exhausted()
    m.tick(2)
    assert m.exhausted()


def test_none_is_the_default_sentinel():
    """The runner passes None when no budget is given; the planner resolves its own default."""
    seen = []

    class Probe(tp.Planner):
        default_budget = Budget(seconds=3.0)

        def plan(self, mdp, budget=None):
            seen.append(budget)
            seen.append(self.resolve_budget(budget))
            return tp.GreedyPlanner().plan(mdp)

    sc = tp.load_instances("tests/data/golden/golden-00.yaml")[0]
    mdp = tp.CleanupMDP(tp.World.from_scenario(sc))
    Probe().plan(mdp, None)
    assert seen[0] is None and seen[1] == Budget(seconds=3.0)
    rep = budget_report(Probe(), None, 0.01)
    assert rep["default"] and rep["requested_s"] == 3.0 and rep["within"] is True


def test_record_reports_the_budget_that_applied():
    sc = tp.load_instances("tests/data/golden/golden-00.yaml")[0]
    rec = tp.execute(tp.RunTask(sc, "ordering", "ordering", {}, {"iterations": None, "seconds": 0.5}, "s=0.5"))
    b = rec.stats["budget"]
    assert b["requested_s"] == 0.5 and b["used_s"] == rec.plan_s and not b["default"]
    assert b["within"] == (rec.plan_s <= 0.5 + grace_seconds(0.5))
    rec = tp.execute(tp.RunTask(sc, "greedy", "greedy", {}, None, "default"))
    assert rec.stats["budget"]["default"] and rec.stats["budget"]["within"] is None


def test_a_float_plan_is_refused_not_truncated():
    with pytest.raises(tp.InvalidPlanError, match="9.7 is not an integer"):
        tp.Plan(np.array([9.7, 8.0]))
    assert tp.Plan(np.array([], dtype=float)).actions.dtype == np.int64  # an empty plan is fine
    assert tp.Plan([1, 2, 3]).actions.tolist() == [1, 2, 3]
