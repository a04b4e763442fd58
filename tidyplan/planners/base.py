"""The planner plug-in interface: ``Planner``, ``Plan`` and the registry (``Budget``,
``BudgetMeter`` and ``grace_seconds`` live in ``tidyplan.budget`` and are re-exported here).

A planner holds parameters only (keyword-constructed dataclass fields with defaults, each with
its range declared beside it: ``tidyplan.planners.params``); ``plan(mdp, budget)`` returns a
``Plan`` of primitive actions with its statistics. The simulator, not the planner, says what the
plan costs.

Names resolve, in order: the built-in registry (``register_planner``; the package
``tidyplan.planners`` imports every built-in planner when it is first imported, so the registry is
complete before any name is looked up), the ``tidyplan.planners`` entry-point group, then
``package.module:ClassName``.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import inspect
from dataclasses import dataclass, field
from importlib import metadata
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Optional

import numpy as np

from tidyplan.budget import Budget, BudgetMeter, check_budget, grace_seconds  # noqa: F401  (re-exported)
from tidyplan.errors import InvalidPlanError, UnknownPlannerError
from tidyplan.model.actions import plan_codes
from tidyplan.planners.params import check_params

if TYPE_CHECKING:  # pragma: no cover - names for type hints only
    from tidyplan.model.mdp import CleanupMDP
    from tidyplan.planners.policy import Controller

ENTRY_POINT_GROUP = "tidyplan.planners"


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
        # the judge's rule (``model.actions.plan_codes``): a 1-D sequence of integer codes in range;
        # nothing truncated (9.7 -> pick(0)), wrapped (a uint64 code -> a negative one) or flattened
        codes, bad, reason, shown = plan_codes(self.actions)
        if bad >= 0:
            raise InvalidPlanError(bad, shown, reason, self.planner)
        self.actions = codes


def _checking_budget(fn: Callable) -> Callable:
    """``fn`` (a planner's ``plan``, ``controller`` or ``observing_controller``) with its ``budget``
    argument checked first by ``Planner.checked_budget``; ``fn`` itself when it takes none."""
    params = list(inspect.signature(fn).parameters.values())
    pos = next((i for i, p in enumerate(params) if p.name == "budget"), None)
    if pos is None:
        return fn
    default = params[pos].default if params[pos].default is not inspect.Parameter.empty else None

    @functools.wraps(fn)
    def checked(self, *args, **kwargs):
        budget = kwargs["budget"] if "budget" in kwargs else args[pos - 1] if len(args) >= pos else default
        self.checked_budget(budget)
        return fn(self, *args, **kwargs)

    checked._checks_budget = True  # type: ignore[attr-defined]
    return checked


def _checking_params(post_init: Callable) -> Callable:
    """A subclass's own ``__post_init__`` with the declared parameter ranges checked before it."""

    @functools.wraps(post_init)
    def checked(self) -> None:
        check_params(self)
        post_init(self)

    checked._checks_params = True  # type: ignore[attr-defined]
    return checked


class Planner:
    """Base class of planners. Subclasses are dataclasses of parameters and implement ``plan``;
    ``controller`` gives the closed-loop policy (the re-planning one unless overridden).

    Example::

        @register_planner("my_planner")
        @dataclass
        class MyPlanner(Planner):
            depth: int = P.integer(3, 1, 100)      # import tidyplan.planners.params as P
            def plan(self, mdp, budget=None):
                ...
                return Plan(actions, planner=self.name)

    Two contracts hold for every subclass without its code doing anything: the fields declared with
    a range (``tidyplan.planners.params``) are checked when the planner is constructed, before
    the subclass's own ``__post_init__`` (``PlannerParameterError`` naming the parameter); and the
    ``budget`` argument of ``plan``, ``controller`` and ``observing_controller`` is checked before
    the method runs (``checked_budget``: None or a ``Budget``; an unlimited ``Budget()`` is
    refused where ``needs_limit``).
    """

    name: ClassVar[str] = "planner"
    #: The budget ``plan(mdp, None)`` uses (never mutated; ``Budget`` is frozen).
    default_budget: ClassVar[Budget] = Budget()
    #: True for anytime planners that search until their seconds budget is spent (the CLI then
    #: counts that budget when it warns up front about a long run); False for planners that stop
    #: as soon as they are done and treat the budget as a cap.
    spends_budget: ClassVar[bool] = False
    #: True when an unlimited ``Budget()`` would never end the planner's work (an anytime search,
    #: or one handed the budget): such a planner refuses ``Budget()`` with ValueError up front
    #: instead of running forever (``None`` still means its ``default_budget``).
    needs_limit: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        for meth in ("plan", "controller", "observing_controller"):
            fn = cls.__dict__.get(meth)
            if callable(fn) and not getattr(fn, "_checks_budget", False):
                setattr(cls, meth, _checking_budget(fn))
        post = cls.__dict__.get("__post_init__")
        if callable(post) and not getattr(post, "_checks_params", False):
            cls.__post_init__ = _checking_params(post)  # type: ignore[attr-defined]

    def __post_init__(self) -> None:
        check_params(self)

    def plan(self, mdp: "CleanupMDP", budget: Optional[Budget] = None) -> Plan:  # pragma: no cover - interface
        raise NotImplementedError

    def controller(self, mdp: "CleanupMDP", budget: Optional[Budget] = None) -> "Controller":
        """The closed-loop policy of one episode on ``mdp`` (``tidyplan.planners.policy``): by
        default the re-planning controller (follow ``plan``'s deterministic plan, re-plan from
        the actual state after a deviation, each plan under ``budget``). Planners that model the
        noise or keep a search between decisions override it."""
        from tidyplan.planners.policy import ReplanController

        self.checked_budget(budget)
        return ReplanController(self, budget, mdp)

    def checked_budget(self, budget: Any) -> Optional[Budget]:
        """``budget`` when this planner can work under it: None (its default) or a ``Budget``
        (anything else: TypeError naming what was given); an unlimited ``Budget()`` is refused
        with ValueError when ``needs_limit`` (the search would never end)."""
        budget = check_budget(budget, self.name)
        if budget is not None and budget.unlimited and type(self).needs_limit:
            d = type(self).default_budget
            default = ", ".join(f"{k}={v:g}" for k, v in d.as_dict().items() if v is not None) or "unlimited"
            raise ValueError(f"{self.name}: an unlimited Budget() would never end its search; give seconds and/or "
                             f"iterations (e.g. Budget(seconds=2)), or pass None for its default budget ({default})")
        return budget

    def resolve_budget(self, budget: Optional[Budget]) -> Budget:
        """The budget to plan with: ``budget`` (checked by ``checked_budget``), or the planner's
        default when it is None."""
        budget = self.checked_budget(budget)
        return type(self).default_budget if budget is None else budget

    def params(self) -> dict:
        """The planner's parameters as a dict (dataclass fields)."""
        if dataclasses.is_dataclass(self):
            return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return {}


_REGISTRY: dict[str, type] = {}


def register_planner(name: str) -> Callable[[type], type]:
    """Class decorator: make a planner available under ``name`` (no ``:``, which would read as
    ``module:Class``)."""
    if not isinstance(name, str) or not name or ":" in name:
        raise ValueError(f"register_planner: expected a name without ':' (that reads as module:Class), got {name!r}")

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
    return sorted(set(_REGISTRY) | set(_entry_points()))


def module_to_import(name: str) -> Optional[str]:
    """The module that resolving planner ``name`` would import: None for registry and entry-point
    names (and names without ``module:``), else the ``module`` of ``module:Class``."""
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
    """Instantiate a planner by name with keyword parameters. An unknown parameter raises
    ``UnknownPlannerError``; a value outside its declared range ``PlannerParameterError`` (an
    ``UnknownPlannerError`` and a ``ValueError``) naming the parameter. ``allow_import`` as in
    ``resolve_planner``."""
    cls = resolve_planner(name, allow_import=allow_import)
    try:
        return cls(**params)
    except TypeError as exc:
        raise UnknownPlannerError(f"bad parameters for planner {name!r}: {exc}") from None


__all__ = ["Budget", "BudgetMeter", "ENTRY_POINT_GROUP", "Plan", "Planner", "available_planners", "grace_seconds",
           "make_planner", "module_to_import", "register_planner", "resolve_planner"]
