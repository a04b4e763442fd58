"""The ``planners:`` entries of a scenario file, checked against the planner registry.

``tidyplan.model.scenario`` checks a file's shape without knowing any planner (the model layer
imports none); this module, one layer up, resolves each entry's name and checks its parameters
before anything runs: an unknown name or parameter (with "did you mean"), a value outside the
parameter's declared range (``tidyplan.planners.params``, the same ``Param.problem`` the planner
runs when it is constructed), a planner's own cross-field rules, and, under ``observe:``, a planner
that cannot act without knowing every object. Every problem is a one-line ``ScenarioError`` naming
the file and the field (``planners[2].c``). ``tidyplan.study.files`` runs it on every file it loads.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from typing import Any, Callable, Optional, Sequence

import tidyplan.model.limits as L
from tidyplan.errors import ScenarioError, UnknownPlannerError
from tidyplan.model.scenario import PLANNER_KEYS, PlannerSpec, ScenarioFile, budget_label, import_problem, suggest
from tidyplan.planners.base import available_planners, module_to_import, resolve_planner
from tidyplan.planners.explore import observing_planners
from tidyplan.planners.params import declared


def _param_value_ok(v: Any, depth: int = 0) -> bool:
    """What a file may give an undeclared parameter (a plug-in's): a finite number, a short string,
    true/false, null or a short flat list of those."""
    if v is None or isinstance(v, (bool, int)):
        return True
    if isinstance(v, float):
        return math.isfinite(v)
    if isinstance(v, str):
        return len(v) <= L.MAX_STRING
    if isinstance(v, list) and depth == 0:
        return len(v) <= 1000 and all(_param_value_ok(x, 1) for x in v)
    return False


def planner_parameters(cls: type) -> Optional[list[str]]:
    """The keyword parameters a planner class takes (None when it takes any keyword)."""
    if dataclasses.is_dataclass(cls):
        return [f.name for f in dataclasses.fields(cls) if f.init]
    try:
        sig = inspect.signature(cls)
    except (TypeError, ValueError):
        return None
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        return None
    return [n for n, p in sig.parameters.items() if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]


def check_planner(name: str, params: dict, path: str, fld: str, *, allow_import: bool = False) -> type:
    """Resolve planner ``name`` and check ``params`` against its parameters and their ranges;
    ``module:Class`` names import nothing unless ``allow_import``. Raises ``ScenarioError`` at
    ``fld`` (or ``fld.param``)."""
    problem = import_problem(name, allow_import)
    if problem:
        raise ScenarioError(path, fld, problem)
    mod = module_to_import(name)
    try:
        cls = resolve_planner(name, allow_import=allow_import)
    except UnknownPlannerError as exc:
        if mod is None:
            names = available_planners()
            raise ScenarioError(path, fld, f"unknown planner {L.quote(name)}{suggest(name, names)}, or module:Class") from None
        raise ScenarioError(path, fld, L.clip(exc, 200)) from None
    known = planner_parameters(cls)
    ranges = declared(cls)
    short = name if mod is None else name.rpartition(":")[2]
    for k, v in params.items():
        key = L.quote(k, 40).strip(chr(39))
        if known is not None and k not in known:
            raise ScenarioError(path, f"{fld}.{key}", f"unknown parameter of {short}{suggest(k, list(PLANNER_KEYS) + known)}")
        problem = ranges[k].problem(v) if k in ranges else (
            None if _param_value_ok(v) else f"expected a number, string, true/false or a short list, got {L.quote(v)}")
        if problem:
            raise ScenarioError(path, f"{fld}.{key}", f"{problem} ({short})")
    try:
        cls(**params)
    except Exception as exc:  # a planner's own cross-field checks: refuse now, not at run time
        raise ScenarioError(path, fld, f"bad parameters for planner {L.quote(name)}: {L.clip(exc, 200)}") from None
    return cls


def check_observing_planners(specs: Sequence[PlannerSpec], path: str,
                             fld_of: Callable[[int], str] = lambda i: f"planners[{i}]") -> None:
    """Refuse planners that cannot act under partial observability, naming those that can."""
    for i, s in enumerate(specs):
        try:
            cls = resolve_planner(s.name, allow_import=False)
        except Exception:
            continue  # a module:Class planner without --allow-import is refused elsewhere
        if not callable(getattr(cls, "observing_controller", None)):
            raise ScenarioError(path, fld_of(i), f"planner {L.quote(s.name)} cannot act under partial observability "
                                                 f"(observe:): it needs every object known up front; use one of: "
                                                 f"{', '.join(observing_planners())}")


def check_planner_specs(sf: ScenarioFile, path: str, *, allow_import: bool = False) -> None:
    """Check every ``planners:`` entry of a validated file against the registry (``planners[i]``)
    and, under ``observe:``, that each can act without knowing every object."""
    specs = sf.planners or []
    for i, s in enumerate(specs):
        check_planner(s.name, s.params, path, f"planners[{i}]", allow_import=allow_import)
    check_planner_labels(specs, path)
    if sf.observe is not None and specs:
        check_observing_planners(specs, path)


def check_planner_labels(specs, path: str, fld_of=lambda i: f"planners[{i}]") -> None:
    """Refuse planner entries whose results would be mixed up or misnamed: two entries that share
    a label (their name when they have none) and a budget, and a label that is another planner's
    name (a built-in, an entry point, or another entry of the list), e.g. the reference's."""
    names = set(available_planners()) | {s.name for s in specs}
    seen: dict[tuple, int] = {}
    for i, s in enumerate(specs):
        if s.label != s.name and s.label in names:
            raise ScenarioError(path, f"{fld_of(i)}.label", f"{L.quote(s.label)} is the name of another planner; a "
                                                            f"label must not pass {L.quote(s.name)} off as it: choose "
                                                            f"another label (e.g. {L.quote(s.name + '-' + s.label)})")
        for b in s.budget_ladder():
            key = (s.label, budget_label(b))
            if key in seen and seen[key] == i:
                raise ScenarioError(path, f"{fld_of(i)}.budgets", f"budget {key[1]} is listed twice; drop one")
            if key in seen:
                j = seen[key]
                what = f"{L.quote(s.label)}" + ("" if key[1] == "default" else f" at budget {key[1]}")
                raise ScenarioError(path, fld_of(i), f"{what} is already the label of {fld_of(j)}, so their records "
                                                     f"would be mixed up; give each entry its own label (e.g. label: "
                                                     f"{s.name.rpartition(':')[2]}-{i + 1})")
            seen[key] = i


__all__ = ["check_planner", "check_planner_labels", "check_planner_specs", "check_observing_planners", "planner_parameters"]
