"""The planner plug-in interface: ``Planner``, ``Plan``, ``Budget`` and the registry.

A planner holds parameters only (keyword-constructed dataclass fields with defaults);
``plan(mdp, budget)`` returns a ``Plan`` of primitive actions with its statistics. The simulator,
not the planner, says what the plan costs.

Names resolve, in order: the built-in registry (``register_planner``), the ``tidyplan.planners``
entry-point group, then ``package.module:ClassName``.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import time
from dataclasses import dataclass, field
from importlib import metadata
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Optional

import numpy as np

from tidyplan.errors import InvalidPlanError, UnknownPlannerError

if TYPE_CHECKING:  # pragma: no cover - the model is imported only when a planner runs
    from tidyplan.model.mdp import CleanupMDP
    from tidyplan.planners.policy import Controller

ENTRY_POINT_GROUP = "tidyplan.planners"


def grace_seconds(seconds: float) -> float:
    """How far past a seconds budget a planner may return: ``max(0.05 s, 5% of seconds)``."""
    return max(0.05, 0.05 * seconds)


@dataclass(frozen=True)
class Budget:
    """Compute budget: iterations and/or wall seconds (either may be None = unlimited).

    Immutable: a planner's default is ``None`` passed to ``plan`` (the only "use the default"
    sentinel), never a shared instance. ``seconds`` covers everything ``plan`` does after it is
    called, setup included; compiling kernels is never planning (``tidyplan.study.warmup``). A planner
    returns by ``seconds + grace_seconds(seconds)``. What one *iteration* is differs per planner
    (docs/plugins.md has the table). ``clock`` is injectable so tests can drive a seconds budget
    deterministically.
    """

    iterations: Optional[int] = None
    seconds: Optional[float] = None
    clock: Callable[[], float] = field(default=time.perf_counter, repr=False, compare=False)

    def __post_init__(self) -> None:
        it, sec = self.iterations, self.seconds
        if it is not None and (isinstance(it, bool) or not isinstance(it, (int, np.integer)) or it < 1):
            raise ValueError(f"Budget.iterations: expected a positive integer or None, got {it!r}")
        if sec is not None and (isinstance(sec, bool) or not isinstance(sec, (int, float, np.floating))
                                or not math.isfinite(sec) or sec <= 0):
            raise ValueError(f"Budget.seconds: expected a positive finite number or None, got {sec!r}")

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


class BudgetMeter:
    """Counts iterations and elapsed time against a Budget, from the moment it is made.

    ``deadline`` is the clock reading by which the seconds budget ends (None without one);
    ``remaining()`` the seconds left; ``cut(what)`` notes a piece of work skipped or shortened to
    meet the deadline, and ``report()`` is the record's ``stats.budget``.
    """

    def __init__(self, budget: Budget):
        self.budget = budget
        self.clock = budget.clock
        self.t0 = budget.clock()
        self.iterations = 0
        self.deadline: Optional[float] = None if budget.seconds is None else self.t0 + budget.seconds
        self.cuts: list[str] = []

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


@dataclass
class Plan:
    """A planner's answer: primitive action codes (see ``tidyplan.model.actions``) and statistics.

    ``optimal`` is true only when the planner proved the plan time-optimal. ``stats`` holds
    planner-specific numbers (iterations, nodes, lower bounds, ...), JSON-serialisable.
    """

    actions: np.ndarray
    planner: str = ""
    optimal: bool = False
    stats: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        arr = np.asarray(self.actions).ravel()
        if arr.size and arr.dtype.kind not in "iu":
            # a float code would be truncated into another action (9.7 -> pick(0)): a planner bug
            raise InvalidPlanError(0, repr(arr[0].item()) if arr.dtype.kind != "O" else repr(arr[0]),
                                   f"action codes must be integers, got an array of {arr.dtype}", self.planner)
        self.actions = arr.astype(np.int64)


class Planner:
    """Base class of planners. Subclasses are dataclasses of parameters and implement ``plan``;
    ``controller`` gives the closed-loop policy (the re-planning one unless overridden).

    Example::

        @register_planner("my_planner")
        @dataclass
        class MyPlanner(Planner):
            depth: int = 3
            def plan(self, mdp, budget=None):
                ...
                return Plan(actions, planner=self.name)
    """

    name: ClassVar[str] = "planner"
    #: The budget ``plan(mdp, None)`` uses (never mutated; ``Budget`` is frozen).
    default_budget: ClassVar[Budget] = Budget()
    #: True for anytime planners that search until their seconds budget is spent (the CLI then
    #: counts that budget when it warns up front about a long run); False for planners that stop
    #: as soon as they are done and treat the budget as a cap.
    spends_budget: ClassVar[bool] = False

    def plan(self, mdp: "CleanupMDP", budget: Optional[Budget] = None) -> Plan:  # pragma: no cover - interface
        raise NotImplementedError

    def controller(self, mdp: "CleanupMDP", budget: Optional[Budget] = None) -> "Controller":
        """The closed-loop policy of one episode on ``mdp`` (``tidyplan.planners.policy``): by
        default the re-planning controller (follow ``plan``'s deterministic plan, re-plan from
        the actual state after a deviation, each plan under ``budget``). Planners that model the
        noise or keep a search between decisions override it."""
        from tidyplan.planners.policy import ReplanController

        return ReplanController(self, budget, mdp)

    def resolve_budget(self, budget: Optional[Budget]) -> Budget:
        """The budget to plan with: ``budget``, or the planner's default when it is None."""
        return type(self).default_budget if budget is None else budget

    def params(self) -> dict:
        """The planner's parameters as a dict (dataclass fields)."""
        if dataclasses.is_dataclass(self):
            return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return {}


_REGISTRY: dict[str, type] = {}


def register_planner(name: str) -> Callable[[type], type]:
    """Class decorator: make a planner available under ``name``."""

    def deco(cls: type) -> type:
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return deco


def _entry_points() -> dict[str, Any]:
    try:
        eps = metadata.entry_points(group=ENTRY_POINT_GROUP)
    except TypeError:  # pragma: no cover - Python < 3.10
        eps = metadata.entry_points().get(ENTRY_POINT_GROUP, [])
    return {ep.name: ep for ep in eps}


def available_planners() -> list[str]:
    """Names of built-in and entry-point planners."""
    from tidyplan.planners import _builtin  # noqa: F401  (registers the built-ins)

    return sorted(set(_REGISTRY) | set(_entry_points()))


def module_to_import(name: str) -> Optional[str]:
    """The module that resolving planner ``name`` would import: None for registry and entry-point
    names (and names without ``module:``), else the ``module`` of ``module:Class``."""
    available_planners()  # registers the built-ins
    if name in _REGISTRY or ":" not in name or name in _entry_points():
        return None
    return name.partition(":")[0]


def resolve_planner(name: str, *, allow_import: bool = True) -> type:
    """The planner class for a registry name, an entry-point name or ``module:Class``.

    ``module:Class`` imports ``module``; with ``allow_import=False`` such a name is refused
    without importing anything (registry and entry-point names always resolve). The Python API
    and ``--planner`` on the command line are the user's own choice, so they default to allowing
    it; names read from scenario files are gated earlier, by the loader (``allow_import=False``
    there unless the user passes ``--allow-import``)."""
    from tidyplan.planners import _builtin  # noqa: F401

    if name in _REGISTRY:
        return _REGISTRY[name]
    eps = _entry_points()
    if name in eps:
        return eps[name].load()
    if ":" in name:
        mod, _, attr = name.partition(":")
        if not allow_import:
            raise UnknownPlannerError(f"planner {name!r} would import module {mod!r}, and importing is not allowed "
                                      f"here; pass --allow-import (allow_import=True) if you trust it")
        try:
            cls = getattr(importlib.import_module(mod), attr)
        except (ImportError, AttributeError, ValueError, TypeError) as exc:
            raise UnknownPlannerError(f"cannot load planner {name!r}: {exc}") from None
        if not (isinstance(cls, type) and callable(getattr(cls, "plan", None))):
            raise UnknownPlannerError(f"{name!r} is not a planner class (it needs a plan(mdp, budget) method)")
        return cls
    raise UnknownPlannerError(
        f"unknown planner {name!r}; expected one of: {', '.join(available_planners())}, or module:Class"
    )


def make_planner(name: str, *, allow_import: bool = True, **params: Any) -> Planner:
    """Instantiate a planner by name with keyword parameters; bad parameters raise UnknownPlannerError.

    ``allow_import`` as in ``resolve_planner``."""
    cls = resolve_planner(name, allow_import=allow_import)
    try:
        return cls(**params)
    except TypeError as exc:
        raise UnknownPlannerError(f"bad parameters for planner {name!r}: {exc}") from None
