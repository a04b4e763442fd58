"""Compute budgets: ``Budget`` (what a caller allows), ``BudgetMeter`` (what has been used) and
``grace_seconds`` (how far past a seconds budget a planner may return).

A leaf module (numpy and the standard library only), so that the planners and the shared search
machinery below them (``tidyplan.search``) meter their work with the same objects without
``search/`` importing ``planners/``. ``tidyplan.planners.base`` re-exports every name.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Optional

import numpy as np

#: Most iterations a budget may ask for: what the kernels count in an int64.
MAX_ITERATIONS = 2**63 - 1


def grace_seconds(seconds: float) -> float:
    """How far past a seconds budget a planner may return: ``max(0.05 s, 5% of seconds)``."""
    return max(0.05, 0.05 * seconds)


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _is_real(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


class FiniteClock:
    """A budget's clock whose every reading is checked: a reading that is not a finite number is
    refused with ``ValueError`` (a NaN clock would make every deadline test false, so a seconds
    budget would never end). ``raw`` is the clock it wraps."""

    __slots__ = ("raw",)

    def __init__(self, raw: Callable[[], float]):
        self.raw = raw

    def __call__(self) -> float:
        t = self.raw()
        if type(t) is float and t - t == 0.0:  # the common case: a finite float (inf - inf and nan - nan are nan)
            return t
        if _is_real(t) and math.isfinite(t):
            return float(t)
        raise ValueError(f"Budget.clock returned {t!r}; a clock must return a finite number of seconds "
                         f"(e.g. time.perf_counter)")

    def __reduce__(self):
        return (FiniteClock, (self.raw,))


@dataclass(frozen=True)
class Budget:
    """Compute budget: iterations and/or wall seconds (either may be None = unlimited).

    Immutable: a planner's default is ``None`` passed to ``plan`` (the only "use the default"
    sentinel), never a shared instance. ``seconds`` covers everything ``plan`` does after it is
    called, setup included; compiling kernels is never planning (``tidyplan.study.warmup``). A planner
    returns by ``seconds + grace_seconds(seconds)``. What one *iteration* is differs per planner
    (docs/plugins.md has the table). ``clock`` is injectable so tests can drive a seconds budget
    deterministically; it is kept wrapped in a ``FiniteClock``, so a reading that is not finite is
    refused wherever it is read. An unlimited ``Budget()`` is refused by the anytime planners, whose
    search would never end (``Planner.needs_limit``).
    """

    iterations: Optional[int] = None
    seconds: Optional[float] = None
    clock: Callable[[], float] = field(default=time.perf_counter, repr=False, compare=False)

    def __post_init__(self) -> None:
        it, sec = self.iterations, self.seconds
        if it is not None and not (_is_int(it) and 1 <= it <= MAX_ITERATIONS):
            raise ValueError(f"Budget.iterations: expected an integer in 1..2**63 - 1 or None, got {it!r}")
        if sec is not None and not (_is_real(sec) and math.isfinite(sec) and sec > 0):
            raise ValueError(f"Budget.seconds: expected a positive finite number or None, got {sec!r}")
        if not isinstance(self.clock, FiniteClock):
            if not callable(self.clock):
                raise TypeError(f"Budget.clock: expected a function returning seconds, got {self.clock!r}")
            object.__setattr__(self, "clock", FiniteClock(self.clock))

    @property
    def unlimited(self) -> bool:
        return self.iterations is None and self.seconds is None

    def start(self) -> "BudgetMeter":
        """A meter whose clock starts now."""
        return BudgetMeter(self)

    def replace(self, **changes: Any) -> "Budget":
        """A copy with some fields changed (the budget itself is frozen)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        return {"iterations": self.iterations, "seconds": self.seconds}


def check_budget(budget: Any, who: str) -> Optional[Budget]:
    """``budget`` itself when it is a ``Budget`` or None; anything else is a ``TypeError`` naming
    ``who`` and what was given (a dict, a number of seconds, a string like ``"2s"``)."""
    if budget is None or isinstance(budget, Budget):
        return budget
    shown = repr(budget)
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    raise TypeError(f"{who}: budget must be a tidyplan.Budget or None (the planner's default), got "
                    f"{type(budget).__name__} {shown}; e.g. Budget(seconds=2) or Budget(iterations=1000)")


class BudgetMeter:
    """Counts iterations and elapsed time against a Budget, from the moment it is made.

    ``deadline`` is the clock reading by which the seconds budget ends (None without one);
    ``remaining()`` the seconds left; ``cut(what)`` notes a piece of work skipped or shortened to
    meet the deadline, and ``report()`` is the record's ``stats.budget``. Every clock reading is
    checked (``FiniteClock``): the meter refuses a clock that is not finite at its start and
    whenever it reads it.
    """

    def __init__(self, budget: Budget):
        if not isinstance(budget, Budget):
            raise TypeError(f"BudgetMeter: expected a tidyplan.Budget, got {type(budget).__name__}")
        self.budget = budget
        self.clock = budget.clock
        self.t0 = budget.clock()
        self.cpu0 = time.process_time()
        self.iterations = 0
        self.deadline: Optional[float] = None if budget.seconds is None else self.t0 + budget.seconds
        self.cuts: list[str] = []

    def cpu_share(self) -> float:
        """CPU seconds this process got per wall second since the meter started, in [0.05, 1]: how
        far a solver's CPU-second limit (LKH-3's ``TIME_LIMIT``) stretches in wall seconds on a
        shared machine. 1.0 unless the meter's clock is the wall clock (``time.perf_counter``): an
        injected clock has no CPU seconds to compare with."""
        if self.clock.raw is not time.perf_counter:
            return 1.0
        wall = self.elapsed
        if wall < 0.05:
            return 1.0
        return min(1.0, max(0.05, (time.process_time() - self.cpu0) / wall))

    def tick(self, n: int = 1) -> None:
        self.iterations += n

    @property
    def elapsed(self) -> float:
        return self.clock() - self.t0

    def remaining(self) -> float:
        """Seconds left of the seconds budget (inf without one; may be negative)."""
        return math.inf if self.deadline is None else self.deadline - self.clock()

    def time_up(self) -> bool:
        return self.deadline is not None and self.clock() >= self.deadline

    def exhausted(self) -> bool:
        b = self.budget
        if b.iterations is not None and self.iterations >= b.iterations:
            return True
        return self.time_up()

    def cut(self, what: str) -> None:
        """Record that ``what`` was skipped or shortened to keep the budget."""
        if what not in self.cuts:
            self.cuts.append(what)

    def report(self) -> dict:
        """``stats.budget``: what was asked, what was used, and what was cut to fit."""
        b = self.budget
        return {"requested_s": b.seconds, "requested_iterations": b.iterations,
                "used_s": self.elapsed, "iterations": self.iterations, "cut": list(self.cuts)}


__all__ = ["Budget", "BudgetMeter", "FiniteClock", "MAX_ITERATIONS", "check_budget", "grace_seconds"]
