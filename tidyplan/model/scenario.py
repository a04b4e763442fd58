"""Scenario files (SPEC section 7): validated loading and the concrete, immutable instances.

A *scenario file* (``ScenarioFile``, pydantic) is what the user writes; it may describe random
instances. A ``Scenario`` is one concrete instance: every cell fixed, ready to compile into a World.
Every validation failure becomes a ``ScenarioError`` naming the file, the field and the fix. A
``Scenario`` built in code is checked by the same rules (the same field models and the same
``Layout`` of cells) as one loaded from a file. Limits live in ``tidyplan.model.limits``.

The ``planners:`` entries are checked here for their shape (names, budgets, labels) and for the
import gate (a ``module:Class`` name is refused unless ``allow_import``, decided from the name
alone); their names and parameters are checked against the planner registry one layer up, by
``tidyplan.planners.specs`` (which ``tidyplan.study.files``, the loader of ``tidyplan.load_scenario``,
``tidyplan.parse_scenario``, ``tidyplan.load_instances`` and the command line, runs on every file),
so that nothing in ``tidyplan.model`` imports a planner.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Optional, Union

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    PrivateAttr,
    Tag,
    ValidationError,
    field_validator,
    model_validator,
)
from typing_extensions import Annotated

import tidyplan.model.limits as L
from tidyplan.model.dynamics import DETERMINISTIC, Dynamics
from tidyplan.model.observe import Observe
from tidyplan.errors import ScenarioError
from tidyplan.model.hints import did_you_mean, suggest  # noqa: F401  (re-exported: planners.specs, study)

Cell = tuple[int, int]
Rect = tuple[int, int, int, int]


# ----------------------------------------------------------------------------- concrete instances
@dataclass(frozen=True)
class ObjectSpec:
    """One object on the floor: its cell, primitive (``toss``/``place``) and receptacle name."""

    cell: Cell
    primitive: Literal["toss", "place"]
    receptacle: str
    name: str = ""


@dataclass(frozen=True)
class RobotSpec:
    """One robot of a fleet (SPEC section 9): its start cell and its own speed, reach and basket
    (``robot:``'s values unless its ``fleet.robots`` entry overrides them)."""

    start: Cell
    v_peak: float = 0.45
    reach: int = 1
    capacity: int = 1


@dataclass(frozen=True)
class Fleet:
    """Several robots on one floor (SPEC section 9): every robot resolved, robot 0 first (its start
    is the scenario's ``start``), the collision mode and the objective a record reports as t_total."""

    robots: tuple[RobotSpec, ...]
    collisions: Literal["avoid", "ignore"] = "avoid"
    objective: Literal["makespan", "sum"] = "makespan"

    @property
    def n_robots(self) -> int:
        return len(self.robots)


@dataclass(frozen=True)
class Scenario:
    """One concrete cleanup instance: the world of SPEC section 1 with every cell fixed.

    Construction validates it exactly as a file is validated (bounds, distinct cells, known
    receptacles, value ranges, memory) and raises ``ScenarioError`` naming the field.
    """

    width: int
    height: int
    start: Cell
    receptacles: tuple[tuple[str, Cell], ...]
    objects: tuple[ObjectSpec, ...]
    obstacles: tuple[Cell, ...] = ()
    cell_m: float = 1.0
    v_peak: float = 0.45
    t_toss: float = 4.0
    t_pick: float = 2.5
    reach: int = 1
    name: str = "scenario"
    episode: int = 0
    seed: Optional[int] = None
    dynamics: Dynamics = DETERMINISTIC
    mc_episodes: int = 1
    mc_seed: int = 0
    observe: Optional[Observe] = None  # None: every object is known from the start
    #: objects the robot may carry at once (``robot.capacity``, SPEC 9); 1 is section 3 exactly
    capacity: int = 1
    #: several robots (``fleet:``, SPEC 9); None: the one robot of sections 1-8
    fleet: Optional[Fleet] = None
    #: the map this floor was resampled from (tidyplan.model.maps.MapFrame): metres and pictures
    map_frame: Any = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        validate_scenario(self)

    @property
    def n_objects(self) -> int:
        return len(self.objects)

    @property
    def n_toss(self) -> int:
        return sum(o.primitive == "toss" for o in self.objects)

    @property
    def is_fleet(self) -> bool:
        """Whether SPEC section 9 applies (a ``fleet:`` or a basket larger than one object): the
        single-robot planners and ``simulate`` do not model it; ``tidyplan.fleet`` does."""
        return self.fleet is not None or self.capacity != 1

    @property
    def robots(self) -> tuple[RobotSpec, ...]:
        """Every robot, resolved: the fleet's, or the one robot of ``start`` and ``robot:``."""
        if self.fleet is not None:
            return self.fleet.robots
        return (RobotSpec(self.start, self.v_peak, self.reach, self.capacity),)

    def receptacle_index(self, name: str) -> int:
        for i, (rname, _) in enumerate(self.receptacles):
            if rname == name:
                return i
        raise KeyError(name)


# ----------------------------------------------------------------------------- field types
def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _cell(value: Any) -> Cell:
    if isinstance(value, (list, tuple)) and len(value) == 2 and all(_is_int(v) for v in value):
        return (int(value[0]), int(value[1]))
    raise ValueError(f"expected a cell [x, y] of two integers, got {L.quote(value)}")


CellField = Annotated[Cell, BeforeValidator(_cell)]


def _size(value: Any) -> Cell:
    if _is_int(value):
        value = [value, value]
    if not isinstance(value, (list, tuple)):
        raise ValueError(f"expected an integer or [W, H], got {L.quote(value)}")
    w, h = _cell(value)
    if not (1 <= w <= L.MAX_SIDE and 1 <= h <= L.MAX_SIDE):
        raise ValueError(f"expected sizes in 1..{L.MAX_SIDE}, got {L.quote(list(value))}")
    return (w, h)


def _obstacle(value: Any) -> Rect:
    """An obstacle entry: a cell [x, y] or {rect: [x0, y0, x1, y1]} (inclusive), kept as a rect."""
    if isinstance(value, dict):
        if set(value) != {"rect"}:
            extra = [k for k in value if k != "rect"]
            hint = did_you_mean(str(extra[0]), ["rect"]) if extra else ""
            raise ValueError(f"expected {{rect: [x0, y0, x1, y1]}}, got keys {L.quote(sorted(map(str, value)))}{hint}")
        r = value["rect"]
        if not (isinstance(r, (list, tuple)) and len(r) == 4 and all(_is_int(v) for v in r)):
            raise ValueError(f"rect: expected four integers [x0, y0, x1, y1], got {L.quote(r)}")
        x0, y0, x1, y1 = (int(v) for v in r)
        if x1 < x0 or y1 < y0:
            raise ValueError(f"rect: expected x0 <= x1 and y0 <= y1, got {L.quote(list(r))}")
        return (x0, y0, x1, y1)
    try:
        x, y = _cell(value)
    except ValueError:
        raise ValueError(f"expected a cell [x, y] or {{rect: [x0, y0, x1, y1]}}, got {L.quote(value)}") from None
    return (x, y, x, y)


def _at_least(lo: float):
    def check(v: float) -> float:
        if v < lo:
            raise ValueError(f"Input should be at least {lo:g} (got {v:g})")
        return v

    return AfterValidator(check)


def Int(lo: int, hi: int, default: Any = ...) -> Any:
    """A strict integer field in ``lo..hi`` (bools, floats and strings refused)."""
    return Field(default, strict=True, ge=lo, le=hi)


def Float(lo: float, hi: float, default: Any = ..., *, open_low: bool = False, open_high: bool = False) -> Any:
    """A strict, finite float field in the range (ints accepted, bools and strings refused)."""
    kw: dict = {"gt" if open_low else "ge": lo, "lt" if open_high else "le": hi}
    return Field(default, strict=True, allow_inf_nan=False, **kw)


Name = Annotated[str, Field(strict=True, min_length=1, max_length=L.MAX_STRING)]
Seed = Annotated[int, Int(0, L.MAX_SEED)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class GridModel(_Model):
    size: Annotated[Cell, BeforeValidator(_size)]
    cell_m: Annotated[float, Float(0, L.CELL_M[1], 1.0, open_low=True), _at_least(L.CELL_M[0])] = 1.0
    #: a ROS map_server map file (docs/maps.md); its size and resolution give size and cell_m
    map: Optional[Annotated[str, Field(strict=True, min_length=1, max_length=4096)]] = None
    unknown: Literal["blocked", "free"] = "blocked"
    inflate_m: Annotated[float, Float(0, L.CELL_M[1])] = 0.0


class RobotModel(_Model):
    start: Optional[CellField] = None
    v_peak: Annotated[float, Float(0, L.V_PEAK[1], 0.45, open_low=True), _at_least(L.V_PEAK[0])] = 0.45
    t_toss: Annotated[float, Float(0, L.MAX_HANDLING_S)] = 4.0
    t_pick: Annotated[float, Float(0, L.MAX_HANDLING_S)] = 2.5
    reach: Annotated[int, Int(1, L.MAX_REACH)] = 1
    capacity: Annotated[int, Int(1, L.MAX_CAPACITY)] = 1


class FleetRobotModel(_Model):
    """One entry of ``fleet.robots`` as a list: its start and what it overrides of ``robot:``."""

    start: Optional[CellField] = None
    v_peak: Optional[Annotated[float, Float(0, L.V_PEAK[1], open_low=True), _at_least(L.V_PEAK[0])]] = None
    reach: Optional[Annotated[int, Int(1, L.MAX_REACH)]] = None
    capacity: Optional[Annotated[int, Int(1, L.MAX_CAPACITY)]] = None


def _robots(value: Any) -> Any:
    """``fleet.robots``: a count or a list of entries, each checked here so that one message says
    what is wrong (not one per branch of the union)."""
    if _is_int(value) and 1 <= value <= L.MAX_ROBOTS:
        return value
    if isinstance(value, list) and 1 <= len(value) <= L.MAX_ROBOTS:
        return value
    raise ValueError(f"expected a number of robots in 1..{L.MAX_ROBOTS} or a list of 1..{L.MAX_ROBOTS} entries "
                     f"{{start: [x, y], v_peak, reach, capacity}}, got {L.quote(value)}")


def _robots_branch(value: Any) -> str:
    return "count" if _is_int(value) else "list"


class FleetModel(_Model):
    """Several robots on one floor (SPEC section 9, docs/fleets.md)."""

    robots: Optional[Annotated[Union[Annotated[int, Tag("count")], Annotated[list[FleetRobotModel], Tag("list")]],
                               Discriminator(_robots_branch), BeforeValidator(_robots)]] = None
    starts: Optional[list[CellField]] = Field(None, min_length=1, max_length=L.MAX_ROBOTS)
    collisions: Literal["avoid", "ignore"] = "avoid"
    objective: Literal["makespan", "sum"] = "makespan"

    @property
    def n_robots(self) -> int:
        """How many robots: the count, the list's length, or (neither given) one per start."""
        if isinstance(self.robots, list):
            return len(self.robots)
        if self.robots is not None:
            return self.robots
        return len(self.starts) if self.starts is not None else 1


class ObjectModel(_Model):
    at: CellField
    primitive: Literal["toss", "place"]
    receptacle: Name
    name: Optional[Name] = None


class RandomModel(_Model):
    objects: Annotated[int, Int(1, L.MAX_OBJECTS)]
    toss: Annotated[int, Int(0, L.MAX_OBJECTS)] = 0
    seed: Seed = 0
    episodes: Annotated[int, Int(1, L.MAX_EPISODES)] = 1


class SweepSetting(_Model):
    """One setting of a sweep's explicit ``settings:`` list: a square floor of ``size`` cells a
    side, ``objects`` objects, and its own ``cell_m`` (default: the file's ``grid.cell_m``)."""

    size: Annotated[int, Int(3, L.MAX_SIDE)]
    objects: Annotated[int, Int(1, L.MAX_OBJECTS)]
    cell_m: Optional[Annotated[float, Float(0, L.CELL_M[1], open_low=True), _at_least(L.CELL_M[0])]] = None


class SweepModel(_Model):
    """A scalability study: one random scenario per setting, ``seeds`` instances each. The settings
    are either the cross product ``size`` x ``objects`` (at ``grid.cell_m``) or the explicit list
    ``settings`` (each a size, an object count and optionally a cell size); ``points`` lists them."""

    size: Optional[list[Annotated[int, Int(3, L.MAX_SIDE)]]] = Field(None, min_length=1, max_length=100)
    objects: Optional[list[Annotated[int, Int(1, L.MAX_OBJECTS)]]] = Field(None, min_length=1, max_length=100)
    settings: Optional[list[SweepSetting]] = Field(None, min_length=1, max_length=100)
    toss_fraction: Annotated[float, Float(0, 1)] = 0.5
    seeds: Annotated[int, Int(1, L.MAX_EPISODES)] = 3
    seed: Seed = 0
    #: fleets (SPEC 9): robot counts and basket sizes, crossed with every setting above
    robots: Optional[list[Annotated[int, Int(1, L.MAX_ROBOTS)]]] = Field(None, min_length=1, max_length=100)
    capacity: Optional[list[Annotated[int, Int(1, L.MAX_CAPACITY)]]] = Field(None, min_length=1, max_length=100)

    def fleet_points(self) -> list[tuple[Optional[int], Optional[int]]]:
        """(robots, capacity) of every fleet point (robots outer), None where the sweep does not
        vary it; ``[(None, None)]`` for a sweep that varies neither."""
        return [(k, c) for k in self.robots or (None,) for c in self.capacity or (None,)]

    def points(self, cell_m: float) -> list[tuple[int, int, float]]:
        """(size, objects, cell_m) of every setting, in the file's order (the cross product: sizes
        outer, object counts inner); ``cell_m`` is the file's, for settings that give none."""
        if self.settings is not None:
            return [(s.size, s.objects, cell_m if s.cell_m is None else s.cell_m) for s in self.settings]
        return [(size, n, cell_m) for size in self.size or () for n in self.objects or ()]


class DynamicsModel(_Model):
    """Outcome noise (docs/dynamics.md) and the Monte Carlo evaluation that goes with it."""

    slip: Annotated[float, Float(0, 1, open_high=True)] = 0.0
    grasp_fail: Annotated[float, Float(0, 1, open_high=True)] = 0.0
    toss_miss: Annotated[float, Float(0, 1, open_high=True)] = 0.0
    episodes: Annotated[int, Int(1, L.MAX_MC_EPISODES)] = 100
    seed: Seed = 0


class ObserveModel(_Model):
    """Partial observability (docs/observability.md): sight radius, occlusion, known object count."""

    radius: Annotated[int, Int(1, L.MAX_SIDE)] = 6
    occlusion: Annotated[bool, Field(strict=True)] = True
    count_known: Annotated[bool, Field(strict=True)] = True


class BudgetModel(_Model):
    """One budget of a file: iterations and/or seconds; at least one (an empty budget would be
    unlimited, and an anytime planner would never return)."""

    iterations: Optional[Annotated[int, Int(1, L.MAX_ITERATIONS)]] = None
    seconds: Optional[Annotated[float, Float(0, L.MAX_SECONDS, open_low=True)]] = None

    @model_validator(mode="after")
    def _not_empty(self) -> "BudgetModel":
        if self.iterations is None and self.seconds is None:
            raise ValueError(EMPTY_BUDGET)
        return self


#: Why a budget with neither field is refused, and what to write instead.
EMPTY_BUDGET = ("an empty budget sets no limit; give seconds and/or iterations (e.g. {seconds: 2}), or leave "
                "the budget out for the planner's default")


MODELS: dict[str, type] = {
    "grid": GridModel, "robot": RobotModel, "objects": ObjectModel, "random": RandomModel, "sweep": SweepModel,
    "settings": SweepSetting,
    "dynamics": DynamicsModel, "observe": ObserveModel, "budget": BudgetModel, "budgets": BudgetModel,
    "fleet": FleetModel, "robots": FleetRobotModel,
}


# ----------------------------------------------------------------------------- planners
@dataclass(frozen=True)
class PlannerSpec:
    """A planner named in a scenario file: registry name or ``module:Class``, parameters, and
    either one budget or a ladder of budgets (one run per budget)."""

    name: str
    params: dict = field(default_factory=dict)
    budget: Optional[BudgetModel] = None
    budgets: Optional[tuple[BudgetModel, ...]] = None
    label_: Optional[str] = None

    @property
    def label(self) -> str:
        return self.label_ or self.name

    def budget_ladder(self) -> tuple[Optional[BudgetModel], ...]:
        """The budgets to run: the ladder, or the single budget (None = the planner's default)."""
        return self.budgets if self.budgets else (self.budget,)

    @property
    def imports(self) -> Optional[str]:
        """The module a ``module:Class`` name would import (None for other names: registered
        names never hold a ``:``)."""
        return import_of(self.name)


PLANNER_KEYS = ("name", "budget", "budgets", "label")


def budget_label(b: Optional[BudgetModel]) -> str:
    """Short, exact label of a budget: ``default``, ``it=1000``, ``s=2``, ``it=1000,s=0.05``.

    Two different budgets never share a label (it is part of a record's key): seconds are
    written as short as ``:g`` where that is exact, else in full (``s=0.05000001``)."""
    if b is None:
        return "default"
    parts = ([f"it={b.iterations}"] if b.iterations is not None else []) + ([f"s={_exact(b.seconds)}"] if b.seconds is not None else [])
    return ",".join(parts) or "default"


def _exact(x: float) -> str:
    short = f"{x:g}"
    return short if float(short) == x else repr(float(x))


def import_of(name: str) -> Optional[str]:
    """The module a planner name would import: the ``module`` of ``module:Class``, else None
    (registry names never hold a ``:``; ``tidyplan.planners.base.register_planner`` refuses one)."""
    return name.partition(":")[0] if ":" in name else None


def import_problem(name: str, allow_import: bool) -> Optional[str]:
    """Why a file may not name planner ``name`` without ``allow_import``: it would import a module."""
    mod = import_of(name)
    if mod is None or allow_import:
        return None
    return (f"planner {L.quote(name)} would import module {L.quote(mod)}; a scenario file imports no code unless "
            f"you opt in: pass --allow-import (allow_import=True in Python) if you trust this file")


def _budget(value: Any, path: str, fld: str) -> BudgetModel:
    if not isinstance(value, dict):
        raise ScenarioError(path, fld, f"expected {{iterations: N, seconds: S}}, got {L.quote(value)}")
    try:
        return BudgetModel.model_validate(value)
    except ValidationError as err:
        raise _from_validation_error(path, err, prefix=fld, model=BudgetModel) from None


def parse_planner(value: Any, path: str, fld: str, *, allow_import: bool = False,
                  check: bool = True) -> PlannerSpec:
    """One entry of ``planners:`` as a PlannerSpec, with every problem of its shape at its exact
    field; ``check``: also refuse a ``module:Class`` name unless ``allow_import`` (the name and
    parameters are checked against the registry by ``tidyplan.planners.specs.check_planner``)."""
    if isinstance(value, str):
        name, rest = value, {}
    elif isinstance(value, dict):
        if "name" not in value:
            raise ScenarioError(path, f"{fld}.name", "required field is missing; give the planner's name "
                                                     "(e.g. {name: mcts, budget: {seconds: 1}})")
        name, rest = value["name"], value
    else:
        raise ScenarioError(path, fld, f"expected a planner name or {{name: NAME, budget: {{...}} or budgets: [...], "
                                       f"...params}}, got {L.quote(value)}")
    if not isinstance(name, str) or not name or len(name) > L.MAX_STRING:
        raise ScenarioError(path, f"{fld}.name" if isinstance(value, dict) else fld,
                            f"expected a planner name of 1..{L.MAX_STRING} characters, got {L.quote(name)}")
    params = {k: v for k, v in rest.items() if k not in PLANNER_KEYS}
    if rest.get("budget") is not None and rest.get("budgets") is not None:
        raise ScenarioError(path, fld, "give either budget: or budgets:, not both")
    budget = _budget(rest["budget"], path, f"{fld}.budget") if rest.get("budget") is not None else None
    budgets = None
    if rest.get("budgets") is not None:
        bl = rest["budgets"]
        if not isinstance(bl, list) or not bl or len(bl) > L.MAX_BUDGETS:
            raise ScenarioError(path, f"{fld}.budgets", f"expected a list of 1..{L.MAX_BUDGETS} "
                                                        f"{{iterations: N, seconds: S}}, got {L.quote(bl)}")
        budgets = tuple(_budget(b, path, f"{fld}.budgets[{j}]") for j, b in enumerate(bl))
    label = rest.get("label")
    if label is not None and not (isinstance(label, str) and 0 < len(label) <= L.MAX_STRING):
        raise ScenarioError(path, f"{fld}.label", f"expected a string of 1..{L.MAX_STRING} characters, got {L.quote(label)}")
    if check:
        problem = import_problem(name, allow_import)
        if problem:
            raise ScenarioError(path, fld, problem)
    return PlannerSpec(name, params, budget, budgets, label)


def _planner(value: Any) -> Any:
    """Pydantic hook for ``planners:`` entries (shape only; names are checked by the loader)."""
    if isinstance(value, PlannerSpec):
        return value
    try:
        return parse_planner(value, "", "", check=False)
    except ScenarioError as exc:
        raise ValueError(exc.detail) from None


# ----------------------------------------------------------------------------- the file model
class ScenarioFile(_Model):
    """The validated content of one scenario YAML file."""

    name: Optional[Name] = None
    grid: GridModel
    robot: RobotModel = RobotModel()
    receptacles: Union[dict[Name, CellField], list[Name]]
    obstacles: list[Annotated[Rect, BeforeValidator(_obstacle)]] = Field([], max_length=L.MAX_OBSTACLE_ENTRIES)
    objects: Optional[list[ObjectModel]] = Field(None, max_length=L.MAX_OBJECTS)
    random: Optional[RandomModel] = None
    sweep: Optional[SweepModel] = None
    dynamics: Optional[DynamicsModel] = None
    observe: Optional[ObserveModel] = None
    fleet: Optional[FleetModel] = None
    planners: Optional[list[Annotated[PlannerSpec, BeforeValidator(_planner)]]] = Field(None, max_length=L.MAX_PLANNERS)
    _frame: Any = PrivateAttr(default=None)  # the MapFrame of grid.map (None without a map)

    @field_validator("receptacles", mode="before")
    @classmethod
    def _receptacles_shape(cls, v: Any) -> Any:
        if isinstance(v, dict):
            if not v:
                raise ValueError("expected at least one receptacle")
            if len(v) > L.MAX_RECEPTACLES:
                raise ValueError(f"expected at most {L.MAX_RECEPTACLES} receptacles, got {len(v)}")
            return v
        if isinstance(v, list):
            if not v or not all(isinstance(n, str) for n in v):
                raise ValueError("expected a mapping {name: [x, y]} or a non-empty list of names")
            if len(v) > L.MAX_RECEPTACLES:
                raise ValueError(f"expected at most {L.MAX_RECEPTACLES} receptacles, got {len(v)}")
            if len(set(v)) != len(v):
                raise ValueError(f"receptacle names must be distinct, got {L.quote(v)}")
            return v
        raise ValueError(f"expected a mapping {{name: [x, y]}} or a list of names, got {L.quote(v)}")

    @property
    def size(self) -> Cell:
        return self.grid.size

    @property
    def map_frame(self) -> Any:
        """The ``tidyplan.model.maps.MapFrame`` of ``grid.map`` (None without a map)."""
        return self._frame

    @property
    def obstacle_cells(self) -> tuple[Cell, ...]:
        """Every obstacle cell once, in file order (a rect row by row in x, then y), then the map's
        blocked cells in row order."""
        return rects_to_cells(self.obstacles, self.size[0], self._frame)


def rects_to_cells(rects, width: int, frame: Any = None) -> tuple[Cell, ...]:
    """The cells of inclusive rects, first occurrence kept, in order (x outer, y inner per rect),
    then a map frame's blocked cells."""
    lin = _rect_indices(rects, width)
    if frame is not None:
        lin = np.concatenate([lin, frame.blocked_cells().astype(np.int64)])
    if not len(lin):
        return ()
    _, first = np.unique(lin, return_index=True)
    lin = lin[np.sort(first)]
    return tuple(zip((lin % width).tolist(), (lin // width).tolist()))


def _rect_indices(rects, width: int) -> np.ndarray:
    parts = []
    for x0, y0, x1, y1 in rects:
        xs = np.arange(x0, x1 + 1, dtype=np.int64)
        ys = np.arange(y0, y1 + 1, dtype=np.int64)
        parts.append((ys[None, :] * width + xs[:, None]).ravel())
    return np.concatenate(parts) if parts else np.empty(0, dtype=np.int64)


# ----------------------------------------------------------------------------- one set of cell rules
class Layout:
    """The cells of one floor: bounds, obstacles (a mask) and items that each need their own cell.

    Used for files and for ``Scenario`` objects alike, so both follow the same rules."""

    def __init__(self, path: str, width: int, height: int, n_objects: int = 0, size_field: str = "grid.size"):
        self.path, self.w, self.h = path, width, height
        problem = L.floor_problem(width, height, n_objects)
        if problem:
            raise ScenarioError(path, size_field, problem)
        self.blocked = np.zeros(width * height, dtype=np.bool_)
        self.taken: dict[Cell, str] = {}

    def inside(self, c: Cell, fld: str) -> None:
        if not (0 <= c[0] < self.w and 0 <= c[1] < self.h):
            raise ScenarioError(self.path, fld, f"cell {L.quote(list(c))} is outside the {self.w}x{self.h} grid "
                                                f"(x in 0..{self.w - 1}, y in 0..{self.h - 1})")

    def add_rects(self, rects, fld_of) -> None:
        """Obstacles as inclusive rects; each checked against the bounds before it is expanded."""
        area = 0
        for i, (x0, y0, x1, y1) in enumerate(rects):
            for c in ((x0, y0), (x1, y1)):
                self.inside(c, fld_of(i))
            area += (x1 - x0 + 1) * (y1 - y0 + 1)
            if area > L.MAX_OBSTACLE_CELLS:
                raise ScenarioError(self.path, fld_of(i), f"obstacles cover more than {L.MAX_OBSTACLE_CELLS} cells "
                                                          f"(tidyplan.model.limits.MAX_OBSTACLE_CELLS); use fewer or smaller rects")
            self.blocked.reshape(self.h, self.w)[y0:y1 + 1, x0:x1 + 1] = True

    def add_cells(self, cells: np.ndarray, fld: str) -> None:
        """Obstacles as an (n, 2) integer array of cells."""
        if len(cells) > L.MAX_OBSTACLE_CELLS:
            raise ScenarioError(self.path, fld, f"{len(cells)} obstacle cells, over the limit of {L.MAX_OBSTACLE_CELLS}")
        bad = (cells[:, 0] < 0) | (cells[:, 0] >= self.w) | (cells[:, 1] < 0) | (cells[:, 1] >= self.h)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            self.inside((int(cells[i, 0]), int(cells[i, 1])), f"{fld}[{i}]")
        self.blocked[cells[:, 1] * self.w + cells[:, 0]] = True

    def claim(self, c: Cell, fld: str) -> None:
        self.inside(c, fld)
        if c in self.taken:
            raise ScenarioError(self.path, fld, f"cell {list(c)} is already taken by {self.taken[c]}; every item needs its own cell")
        if self.blocked[c[1] * self.w + c[0]]:
            raise ScenarioError(self.path, fld, f"cell {list(c)} is already taken by an obstacle; every item needs its own cell")
        self.taken[c] = fld

    @property
    def n_free(self) -> int:
        return self.w * self.h - int(self.blocked.sum()) - len(self.taken)


# ----------------------------------------------------------------------------- Scenario validation
_SCENARIO_FIELDS = {("grid", "size"): "width/height", ("grid", "cell_m"): "cell_m", ("robot", "v_peak"): "v_peak",
                    ("robot", "t_toss"): "t_toss", ("robot", "t_pick"): "t_pick", ("robot", "reach"): "reach",
                    ("robot", "capacity"): "capacity"}


def _scenario_where(sc: Any) -> str:
    name = getattr(sc, "name", None)
    return f"Scenario {L.quote(name, 40)}" if isinstance(name, str) else "Scenario"


def validate_scenario(sc: Scenario) -> None:
    """Check a concrete instance with the file's rules; raise ``ScenarioError`` naming the field."""
    where = _scenario_where(sc)
    if not (isinstance(sc.name, str) and len(sc.name) <= L.MAX_STRING):
        raise ScenarioError(where, "name", f"expected a string of at most {L.MAX_STRING} characters, got {L.quote(sc.name)}")
    for model, key, data in ((GridModel, "grid", {"size": [sc.width, sc.height], "cell_m": sc.cell_m}),
                             (RobotModel, "robot", {"v_peak": sc.v_peak, "t_toss": sc.t_toss, "t_pick": sc.t_pick,
                                                    "reach": sc.reach, "capacity": sc.capacity})):
        try:
            model.model_validate(data)
        except ValidationError as err:
            e = err.errors(include_url=False)[0]
            fld = _SCENARIO_FIELDS.get((key, e["loc"][0]), str(e["loc"][0]))
            raise ScenarioError(where, fld, _error_text(e)) from None
    if not isinstance(sc.dynamics, Dynamics):
        raise ScenarioError(where, "dynamics", f"expected a tidyplan.Dynamics, got {L.quote(sc.dynamics)}")
    try:
        DynamicsModel.model_validate({"slip": sc.dynamics.slip, "grasp_fail": sc.dynamics.grasp_fail,
                                      "toss_miss": sc.dynamics.toss_miss, "episodes": sc.mc_episodes,
                                      "seed": sc.mc_seed})
    except ValidationError as err:
        e = err.errors(include_url=False)[0]
        fld = {"episodes": "mc_episodes", "seed": "mc_seed"}.get(e["loc"][0], f"dynamics.{e['loc'][0]}")
        raise ScenarioError(where, fld, _error_text(e)) from None
    _validate_observe(sc, where)
    for fld, v, lo, hi, opt in (("episode", sc.episode, 0, L.MAX_SEED, False), ("seed", sc.seed, 0, L.MAX_SEED, True)):
        if (v is None and opt) or (_is_int(v) and lo <= v <= hi):
            continue
        raise ScenarioError(where, fld, f"expected an integer in {lo}..{hi}{' or None' if opt else ''}, got {L.quote(v)}")
    if not isinstance(sc.receptacles, (tuple, list)) or not sc.receptacles or len(sc.receptacles) > L.MAX_RECEPTACLES:
        raise ScenarioError(where, "receptacles", f"expected 1..{L.MAX_RECEPTACLES} (name, (x, y)) pairs, got {L.quote(sc.receptacles)}")
    if not isinstance(sc.objects, (tuple, list)) or len(sc.objects) > L.MAX_OBJECTS:
        raise ScenarioError(where, "objects", f"expected at most {L.MAX_OBJECTS} ObjectSpec, got {L.quote(sc.objects)}")
    lay = Layout(where, sc.width, sc.height, len(sc.objects), size_field="width/height")
    if len(sc.obstacles):
        try:
            cells = np.asarray(sc.obstacles)
        except (ValueError, TypeError):
            cells = np.empty(0)
        if cells.ndim != 2 or cells.shape[1] != 2 or not np.issubdtype(cells.dtype, np.integer):
            raise ScenarioError(where, "obstacles", f"expected a tuple of (x, y) integer cells, got {L.quote(sc.obstacles)}")
        lay.add_cells(cells.astype(np.int64), "obstacles")
    names: list[str] = []
    for i, rc in enumerate(sc.receptacles):
        if not (isinstance(rc, (tuple, list)) and len(rc) == 2 and isinstance(rc[0], str)
                and 0 < len(rc[0]) <= L.MAX_STRING):
            raise ScenarioError(where, f"receptacles[{i}]", f"expected (name, (x, y)) with a name of 1..{L.MAX_STRING} "
                                                            f"characters, got {L.quote(rc)}")
        if rc[0] in names:
            raise ScenarioError(where, f"receptacles[{i}]", f"receptacle names must be distinct; {L.quote(rc[0])} is given twice")
        names.append(rc[0])
        lay.claim(_scenario_cell(rc[1], where, f"receptacles[{i}]"), f"receptacles[{i}] ({rc[0]})")
    lay.claim(_scenario_cell(sc.start, where, "start"), "start")
    for i, o in enumerate(sc.objects):
        fld = f"objects[{i}]"
        if not isinstance(o, ObjectSpec):
            raise ScenarioError(where, fld, f"expected an ObjectSpec, got {L.quote(o)}")
        if o.primitive not in ("toss", "place"):
            raise ScenarioError(where, f"{fld}.primitive", f"expected 'toss' or 'place', got {L.quote(o.primitive)}")
        if o.receptacle not in names:
            raise ScenarioError(where, f"{fld}.receptacle", f"{L.quote(o.receptacle)} is not a receptacle; expected one "
                                                            f"of: {', '.join(names)}")
        if not (isinstance(o.name, str) and len(o.name) <= L.MAX_STRING):
            raise ScenarioError(where, f"{fld}.name", f"expected a string of at most {L.MAX_STRING} characters, got {L.quote(o.name)}")
        lay.claim(_scenario_cell(o.cell, where, f"{fld}.cell"), f"{fld}.cell")
    _validate_fleet(sc, where, lay)


def _validate_fleet(sc: Scenario, where: str, lay: Layout) -> None:
    """A concrete ``Fleet``: resolved robots with valid fields, robot 0 on ``start``, every other
    start on its own free cell (``lay`` holds every item of the instance)."""
    fl = sc.fleet
    if fl is None:
        return
    if not isinstance(fl, Fleet):
        raise ScenarioError(where, "fleet", f"expected a tidyplan Fleet or None, got {L.quote(fl)}")
    if not isinstance(fl.robots, tuple) or not 1 <= len(fl.robots) <= L.MAX_ROBOTS:
        raise ScenarioError(where, "fleet.robots", f"expected a tuple of 1..{L.MAX_ROBOTS} RobotSpec, got {L.quote(fl.robots)}")
    for fld, v, allowed in (("collisions", fl.collisions, ("avoid", "ignore")), ("objective", fl.objective, ("makespan", "sum"))):
        if v not in allowed:
            raise ScenarioError(where, f"fleet.{fld}", f"expected {' or '.join(map(repr, allowed))}, got {L.quote(v)}")
    for r, rb in enumerate(fl.robots):
        fld = f"fleet.robots[{r}]"
        if not isinstance(rb, RobotSpec):
            raise ScenarioError(where, fld, f"expected a RobotSpec, got {L.quote(rb)}")
        try:
            FleetRobotModel.model_validate({"start": rb.start, "v_peak": rb.v_peak, "reach": rb.reach,
                                            "capacity": rb.capacity})
        except ValidationError as err:
            e = err.errors(include_url=False)[0]
            raise ScenarioError(where, f"{fld}.{e['loc'][0]}", _error_text(e)) from None
        if r == 0:
            if tuple(rb.start) != tuple(sc.start):
                raise ScenarioError(where, f"{fld}.start", f"robot 0 starts at {list(rb.start)} but the scenario's start "
                                                           f"is {list(sc.start)}; robot 0 starts on start")
            continue
        lay.claim(tuple(rb.start), f"{fld}.start")


def _validate_observe(sc: Scenario, where: str) -> None:
    found = observe_problem(sc.observe, sc.reach if _is_int(sc.reach) else 1)
    if found:
        raise ScenarioError(where, *found)


def observe_problem(ob: Any, reach: int) -> Optional[tuple[str, str]]:
    """(field, why) when ``ob`` is not a valid ``Observe`` for a robot of ``reach`` (the file's
    rules: ``ObserveModel`` and ``observe_radius_problem``), else None; None is valid (fully observed)."""
    if ob is None:
        return None
    if not isinstance(ob, Observe):
        return "observe", f"expected a tidyplan Observe or None, got {L.quote(ob)}"
    try:
        ObserveModel.model_validate({"radius": ob.radius, "occlusion": ob.occlusion, "count_known": ob.count_known})
    except ValidationError as err:
        e = err.errors(include_url=False)[0]
        return f"observe.{e['loc'][0]}", _error_text(e)
    problem = observe_radius_problem(ob.radius, reach)
    return ("observe.radius", problem) if problem else None


def observe_radius_problem(radius: int, reach: int) -> Optional[str]:
    """SPEC 8: radius >= max(1, reach), so every cell a move or pick could touch was seen first."""
    if radius < max(1, reach):
        return (f"radius {radius} is less than the robot's reach {reach}; the robot must see every cell it can "
                f"touch: use radius >= max(1, robot.reach) = {max(1, reach)}")
    return None


def _scenario_cell(c: Any, where: str, fld: str) -> Cell:
    try:
        return _cell(c)
    except ValueError as exc:
        raise ScenarioError(where, fld, str(exc)) from None


# ----------------------------------------------------------------------------- loading
_NOISE = ("function-", "tuple[", "dict[", "list[", "union[", "json-or-python", "constrained-", "lax-or-strict",
          "nullable[", "literal[")


def _fmt_loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in ("int", "float", "str", "bool", "none", "list", "dict") or part.startswith(_NOISE):
            continue  # pydantic's internal union/validator branch names are noise for the user
        else:
            out += ("." if out else "") + L.quote(part, 60).strip("'")
    return out or "(top level)"


def _error_text(e: dict) -> str:
    msg = e["msg"]
    if msg.startswith("Value error, "):
        return msg[len("Value error, "):]
    if e["type"] == "missing":
        return "required field is missing"
    if "input" in e and e["type"] not in ("value_error",):
        hint = ""
        if e["type"] in ("float_type", "int_type") and isinstance(e["input"], str) and "e" in e["input"].lower():
            try:
                float(e["input"])
                hint = ("; YAML read it as text: write numbers unquoted, with a dot and a signed exponent "
                        "(1.0e+9, not 1e9)")
            except ValueError:
                pass
        return f"{msg} (got {L.quote(e['input'])}){hint}"
    return msg


def _model_at(loc: tuple, root: type) -> Optional[type]:
    """The model class whose keys live at ``loc`` (None where it is not a model)."""
    model: Any = root
    for part in loc:
        if isinstance(part, int) or (isinstance(part, str) and (part.startswith(_NOISE) or part in ("list", "dict"))):
            continue
        if model is None or part not in getattr(model, "model_fields", {}):
            return None
        model = MODELS.get(part) if root is ScenarioFile or part in MODELS else None
    return model


def _from_validation_error(path: str, err: ValidationError, prefix: str = "", model: type = None) -> ScenarioError:
    """The one error to show first: an unknown key (with "did you mean"), else the most specific one."""
    root = model or ScenarioFile
    errors = err.errors(include_url=False)
    extra = [e for e in errors if e["type"] == "extra_forbidden"]
    missing = [e for e in errors if e["type"] == "missing"]
    e = extra[0] if extra else max(errors, key=lambda e: len(e["loc"]))
    fld = _fmt_loc(tuple(e["loc"]))
    if prefix:
        fld = prefix if fld == "(top level)" else f"{prefix}.{fld}"
    if e["type"] == "extra_forbidden":
        ploc = tuple(e["loc"][:-1])
        parent = _fmt_loc(ploc)
        parent = (prefix if parent == "(top level)" else f"{prefix}.{parent}") if prefix else parent
        parent = "at the top level" if parent == "(top level)" else f"in {parent}"
        pmodel = _model_at(ploc, root)
        allowed = list(getattr(pmodel, "model_fields", {})) if pmodel else []
        key = e["loc"][-1]
        msg = f"unknown key {L.quote(key, 60)} {parent}" + (suggest(key, allowed) if allowed else "")
    else:
        msg = _error_text(e)
    more = len(errors) - 1 - (1 if extra and missing else 0)  # a misspelt key is also a missing one
    tail = f" ({more} more problem(s) after fixing this)" if more > 0 else ""
    return ScenarioError(path, fld, msg + tail)


def _grid_frame(body: dict, path: str, base_dir: Optional[Path]) -> tuple[dict, Any]:
    """``grid: {map: ...}`` loaded and resampled (the grid's size and cell_m then come from it), or
    the plain grid's metre frame; ``(body, None)`` where the grid itself is malformed (pydantic
    reports it). ``grid.map`` is relative to ``base_dir`` (``parse_scenario``'s: ``load_scenarios``
    passes the file's folder; default the working directory)."""
    from tidyplan.model.points import MetreFrame

    grid = body.get("grid")
    if not isinstance(grid, dict):
        return body, None
    if grid.get("map") is None:
        for k in ("unknown", "inflate_m"):
            if k in grid:
                raise ScenarioError(path, f"grid.{k}", "applies to a map only; add grid.map (a ROS map_server map "
                                                       "file) or remove it")
        try:
            g = GridModel.model_validate(grid)
        except ValidationError:
            return body, None
        return body, MetreFrame((0.0, 0.0), g.cell_m)
    if "size" in grid:
        raise ScenarioError(path, "grid.size", "a map gives the grid's size; give either grid.size or grid.map")
    try:
        g = GridModel.model_validate({**grid, "size": 1})
    except ValidationError as err:
        raise _from_validation_error(path, err, prefix="grid", model=GridModel) from None
    from tidyplan.model.maps import load_map_frame, read_map_yaml

    mp = Path(g.map)
    if not mp.is_absolute():
        mp = (base_dir if base_dir is not None else Path(".")) / mp
    try:
        info = read_map_yaml(mp)
        cell_m = grid.get("cell_m", info.resolution)
        if cell_m < info.resolution * (1 - 1e-9):
            raise ScenarioError(path, "grid.cell_m", f"{cell_m:g} m is finer than the map's resolution "
                                                     f"{info.resolution:g} m; use cell_m >= {info.resolution:g}")
        frame = load_map_frame(info, cell_m, unknown_free=g.unknown == "free", inflate_m=g.inflate_m)
    except ScenarioError as exc:
        if exc.file == path:
            raise
        raise ScenarioError(path, "grid.map", str(exc)) from None  # names the scenario file and the map's
    grid = {**grid, "size": [frame.width, frame.height], "cell_m": frame.cell_m}
    return {**body, "grid": grid}, frame


_MAP_WHY = {1: "occupied on the map", 2: "unknown on the map (give grid.unknown: free to drive there)"}


def _resolve_metres(body: dict, frame: Any, path: str) -> tuple[dict, Any]:
    """Every ``{m: [x, y]}`` of the file replaced by its cell; on a map, the robot's start (or,
    without one, the largest free region) picks the one free region that is kept."""
    from tidyplan.model.points import is_metres, point_to_cell, rect_to_cells

    grid = body.get("grid") or {}
    try:
        w, h = _size(grid.get("size"))
    except (ValueError, TypeError):
        return body, None
    on_map = frame is not None and hasattr(frame, "blocked")

    keep_from: Optional[Cell] = None
    before = frame.blocked if on_map else None  # blocked before the region rule

    def why(c: Cell) -> Optional[str]:
        if not on_map or not frame.blocked[c[1], c[0]]:
            return None
        cls = int(frame.classes[c[1], c[0]])
        if cls == 1 or (cls == 2 and grid.get("unknown", "blocked") == "blocked"):
            return _MAP_WHY[cls]
        if not before[c[1], c[0]]:
            return (f"not connected to the robot's start {list(keep_from)}" if keep_from is not None
                    else "outside the largest free region of the map (give robot.start to choose the region)")
        return f"within grid.inflate_m {grid.get('inflate_m', 0):g} m of a blocked cell"

    def cell(v: Any, fld: str) -> Any:
        return point_to_cell(v, frame, w, h, path, fld, why) if is_metres(v) else v

    body = dict(body)
    robot = body.get("robot")
    if isinstance(robot, dict) and robot.get("start") is not None:
        robot = {**robot, "start": cell(robot["start"], "robot.start")}
        body["robot"] = robot
        st = robot["start"]
        if (isinstance(st, (list, tuple)) and len(st) == 2 and all(_is_int(v) for v in st)
                and 0 <= st[0] < w and 0 <= st[1] < h and not (on_map and frame.blocked[st[1], st[0]])):
            keep_from = (int(st[0]), int(st[1]))
    if on_map:
        from tidyplan.model.maps import keep_region

        frame = frame.with_blocked(keep_region(frame.blocked, keep_from))
    if isinstance(body.get("receptacles"), dict):
        body["receptacles"] = {k: cell(v, f"receptacles.{L.quote(k, 40).strip(chr(39))}")
                               for k, v in body["receptacles"].items()}
    if isinstance(body.get("objects"), list):
        body["objects"] = [{**o, "at": cell(o["at"], f"objects[{i}].at")} if isinstance(o, dict) and "at" in o else o
                           for i, o in enumerate(body["objects"])]
    if isinstance(body.get("obstacles"), list):
        def obstacle(v: Any, i: int) -> Any:
            if not is_metres(v):
                return v
            m = v.get("m")
            if isinstance(m, list) and len(m) == 4:
                return {"rect": rect_to_cells(v, frame, w, h, path, f"obstacles[{i}]")}
            return point_to_cell(v, frame, w, h, path, f"obstacles[{i}]")

        body["obstacles"] = [obstacle(v, i) for i, v in enumerate(body["obstacles"])]
    return body, (frame if on_map else None)


def parse_scenario(data: Any, path: str = "<scenario>", *, allow_import: bool = False,
                   base_dir: Optional[Path] = None) -> ScenarioFile:
    """Validate already-parsed YAML data; raise ``ScenarioError`` naming ``path`` and the field.

    The ``planners:`` entries are checked for their shape and a ``module:Class`` name is refused
    unless ``allow_import=True`` (nothing is imported here); ``tidyplan.study.files.parse_scenario``
    (``tidyplan.parse_scenario``) also checks their names and parameters against the registry."""
    if data is None:
        raise ScenarioError(path, "", "file is empty; expected a mapping with grid, receptacles and objects (or random)")
    if not isinstance(data, dict):
        raise ScenarioError(path, "", f"expected a mapping at the top level, got {type(data).__name__}")
    planners = data.get("planners")
    body = {k: v for k, v in data.items() if k != "planners"}
    body, frame = _grid_frame(body, path, base_dir)
    if frame is not None:
        body, frame = _resolve_metres(body, frame, path)
    try:
        sf = ScenarioFile.model_validate(body)
    except ValidationError as err:
        raise _from_validation_error(path, err) from None
    sf._frame = frame
    if planners is not None:
        if not isinstance(planners, list) or len(planners) > L.MAX_PLANNERS:
            raise ScenarioError(path, "planners", f"expected a list of at most {L.MAX_PLANNERS} planners, got {L.quote(planners)}")
        specs = [parse_planner(p, path, f"planners[{i}]", allow_import=allow_import) for i, p in enumerate(planners)]
        sf = sf.model_copy(update={"planners": specs})
    check_semantics(sf, path)
    return sf


def _read_documents(path: Union[str, Path]) -> list:
    from tidyplan.model.safe_yaml import load_documents, read_text

    docs = load_documents(read_text(path), str(path))
    return [d for d in docs if d is not None] or [None]


def load_scenarios(path: Union[str, Path], *, allow_import: bool = False) -> list[ScenarioFile]:
    """Read and validate a scenario YAML file (SPEC section 7); a file may hold several scenarios
    as YAML documents separated by ``---`` (e.g. the paper's settings). Unnamed ones are named after
    the file (``stem``, or ``stem-K`` for document K of several). ``module:Class`` planners are
    refused unless ``allow_import``; names and parameters are checked against the registry by
    ``tidyplan.study.files.load_scenarios``, which the command line and ``tidyplan.load_*`` use."""
    docs = _read_documents(path)
    stem = Path(path).stem
    out = []
    for k, data in enumerate(docs):
        label = str(path) if len(docs) == 1 else f"{path} (document {k + 1})"
        sf = parse_scenario(data, label, allow_import=allow_import, base_dir=Path(path).parent)
        if sf.name is None:
            sf = sf.model_copy(update={"name": stem if len(docs) == 1 else f"{stem}-{k + 1}"})
        out.append(sf)
    names = [sf.name for sf in out]
    if len(set(names)) != len(names):
        raise ScenarioError(str(path), "name", f"scenario names must be distinct within a file, got {L.quote(names)}")
    return out


def load_scenario(path: Union[str, Path], *, allow_import: bool = False) -> ScenarioFile:
    """Read and validate a file holding exactly one scenario."""
    sfs = load_scenarios(path, allow_import=allow_import)
    if len(sfs) != 1:
        raise ScenarioError(str(path), "", f"expected one scenario, found {len(sfs)} YAML documents; use load_scenarios")
    return sfs[0]


def file_layout(sf: ScenarioFile, path: str) -> Layout:
    """The Layout of a file's fixed cells (obstacles, receptacles given as cells, the start)."""
    w, h = sf.size
    n = len(sf.objects) if sf.objects is not None else (sf.random.objects if sf.random is not None else 0)
    lay = Layout(path, w, h, n)
    lay.add_rects(sf.obstacles, lambda i: f"obstacles[{i}]")
    if sf.map_frame is not None:
        lay.blocked |= sf.map_frame.blocked.ravel()
    if isinstance(sf.receptacles, dict):
        for rname, c in sf.receptacles.items():
            lay.claim(c, f"receptacles.{L.quote(rname, 40).strip(chr(39))}")
    if sf.robot.start is not None:
        lay.claim(sf.robot.start, "robot.start")
    return lay


def check_sweep_form(sw: SweepModel, path: str) -> None:
    """A sweep gives either the cross product (``size`` and ``objects``) or ``settings``."""
    if sw.settings is not None:
        for key in ("size", "objects"):
            if getattr(sw, key) is not None:
                raise ScenarioError(path, f"sweep.{key}", "give either size: and objects: (every pair of them) or "
                                                          "settings: (a list of {size, objects, cell_m}), not both; "
                                                          f"remove sweep.{key} or sweep.settings")
        return
    for key in ("size", "objects"):
        if getattr(sw, key) is None:
            raise ScenarioError(path, f"sweep.{key}", "required field is missing; give size: and objects: lists "
                                                      "(e.g. sweep: {size: [25, 50], objects: [5, 10]}) or a "
                                                      "settings: list (e.g. settings: [{size: 100, objects: 40}])")


def check_semantics(sf: ScenarioFile, path: str) -> None:
    """Cross-field rules pydantic cannot express per field: bounds, distinct cells, names, counts."""
    _check_fleet_modes(sf, path)
    if sf.sweep is not None:
        if sf.map_frame is not None:
            raise ScenarioError(path, "sweep", "a sweep changes the grid size, a map fixes it; remove grid.map or sweep:")
        if sf.objects is not None or sf.random is not None:
            raise ScenarioError(path, "sweep", "a sweep draws its own random instances; remove objects: and random:")
        if not isinstance(sf.receptacles, list):
            raise ScenarioError(path, "receptacles", "a sweep changes the grid size; give receptacles as a list of names")
        _check_sweep_fleet(sf, path)
        w, h = sf.size
        Layout(path, w, h).add_rects(sf.obstacles, lambda i: f"obstacles[{i}]")
        check_sweep_form(sf.sweep, path)
        for k, (size, n, _) in enumerate(sf.sweep.points(sf.grid.cell_m)):
            problem = L.floor_problem(size, size, n)
            if problem:
                where = f"sweep.settings[{k}].size" if sf.sweep.settings is not None else "sweep.size"
                raise ScenarioError(path, where, problem.replace("grid.size", where))
        return
    if sf.observe is not None:
        problem = observe_radius_problem(sf.observe.radius, sf.robot.reach)
        if problem:
            raise ScenarioError(path, "observe.radius", problem)
    if not isinstance(sf.receptacles, dict) and sf.random is None:
        raise ScenarioError(path, "receptacles", "a list of names is only allowed with random: instances; give {name: [x, y]}")
    if sf.objects is None and sf.random is None:
        raise ScenarioError(path, "objects", "required field is missing; give an objects: list, a random: or a sweep: section")
    if sf.objects is not None and sf.random is not None:
        raise ScenarioError(path, "random", "give either objects: or random:, not both")
    lay = file_layout(sf, path)
    names = list(sf.receptacles)
    if sf.objects is not None:
        if not sf.objects:
            raise ScenarioError(path, "objects", "expected at least one object")
        for i, o in enumerate(sf.objects):
            lay.claim(o.at, f"objects[{i}].at")
            if o.receptacle not in names:
                raise ScenarioError(path, f"objects[{i}].receptacle", f"{L.quote(o.receptacle)} is not a receptacle; "
                                                                      f"expected one of: {', '.join(names)}")
        if sf.robot.start is None and lay.n_free < 1:
            raise ScenarioError(path, "robot.start", f"no free cell is left for the robot on the {lay.w}x{lay.h} grid; "
                                                     f"give a larger grid.size or fewer items")
    n_drawn_starts = _check_fleet_starts(sf, path, lay)
    if sf.objects is not None and n_drawn_starts > lay.n_free:
        raise ScenarioError(path, "fleet.robots", f"{n_drawn_starts} robot start(s) to draw, but the {lay.w}x{lay.h} "
                                                  f"grid has only {max(0, lay.n_free)} free cell(s) left; give fewer "
                                                  f"robots or a larger grid.size")
    if sf.random is not None:
        r = sf.random
        if r.toss > r.objects:
            raise ScenarioError(path, "random.toss", f"{r.toss} toss objects but only {r.objects} objects; expected toss <= objects")
        if r.seed + r.episodes - 1 > L.MAX_SEED:
            raise ScenarioError(path, "random.seed", f"seed + episodes - 1 must be at most {L.MAX_SEED}; use a smaller seed")
        drawn = (0 if isinstance(sf.receptacles, dict) else len(names)) + (1 if sf.robot.start is None else 0)
        extra_starts = n_drawn_starts - (1 if sf.robot.start is None and n_drawn_starts else 0)
        need = r.objects + drawn + extra_starts
        if need > lay.n_free:
            parts = ([f"{len(names)} receptacle(s)"] if not isinstance(sf.receptacles, dict) else []) + (
                ["the robot start"] if sf.robot.start is None else []) + (
                [f"{extra_starts} more robot start(s)"] if extra_starts else [])
            what = f"{r.objects} object(s)" + (" plus " + " and ".join(parts) if parts else "")
            raise ScenarioError(path, "random.objects", f"{what} need {need} free cell(s), but the {lay.w}x{lay.h} grid "
                                                        f"has only {max(0, lay.n_free)} left after obstacles and fixed "
                                                        f"items; use a larger grid.size or fewer objects")


def _check_sweep_fleet(sf: ScenarioFile, path: str) -> None:
    """A sweep draws every floor, starts included, and ``sweep.robots`` sets the robot count."""
    fl = sf.fleet
    if fl is None:
        return
    if fl.starts is not None:
        raise ScenarioError(path, "fleet.starts", "a sweep changes the grid size and draws the robots' starts; "
                                                  "remove fleet.starts")
    if isinstance(fl.robots, list):
        for r, rb in enumerate(fl.robots):
            if rb.start is not None:
                raise ScenarioError(path, f"fleet.robots[{r}].start", "a sweep changes the grid size and draws the "
                                                                      "robots' starts; remove the start")
    if sf.sweep.robots is not None and fl.robots is not None:
        raise ScenarioError(path, "sweep.robots", "the robot count is also given by fleet.robots; give it once "
                                                  "(remove fleet.robots, or sweep.robots)")


def _check_fleet_modes(sf: ScenarioFile, path: str) -> None:
    """SPEC 9 is built for fully observed, noise-free, fixed-size floors so far: refuse the rest."""
    fld = "fleet" if sf.fleet is not None else "robot.capacity" if sf.robot.capacity != 1 else None
    if fld is None:
        return
    for other, given in (("observe", sf.observe), ("dynamics", sf.dynamics)):
        if given is not None:
            raise ScenarioError(path, fld, f"{fld} (SPEC 9) with {other}: is not supported yet; remove {fld} or "
                                           f"{other}:")


def fleet_starts(sf: ScenarioFile, path: str) -> list[tuple[Optional[Cell], str]]:
    """Each robot's given start and the field that gives it (``(None, field)`` where it is drawn):
    ``fleet.robots[r].start``, else ``fleet.starts[r]``, else, for robot 0, ``robot.start``. A start
    given twice, or a ``starts`` list of the wrong length, is refused. Without ``fleet:``: robot 0."""
    fl = sf.fleet
    if fl is None:
        return [(sf.robot.start, "robot.start")]
    k = fl.n_robots
    if fl.starts is not None and len(fl.starts) != k:
        raise ScenarioError(path, "fleet.starts", f"{len(fl.starts)} start(s) for {k} robot(s); give one start per "
                                                  f"robot, or leave starts out to draw them")
    out: list[tuple[Optional[Cell], str]] = []
    for r in range(k):
        own = fl.robots[r].start if isinstance(fl.robots, list) else None
        listed = fl.starts[r] if fl.starts is not None else None
        if own is not None and listed is not None:
            raise ScenarioError(path, f"fleet.robots[{r}].start", f"robot {r}'s start is also given by "
                                                                  f"fleet.starts[{r}]; give it once")
        if own is not None:
            out.append((own, f"fleet.robots[{r}].start"))
        elif listed is not None:
            out.append((listed, f"fleet.starts[{r}]"))
        else:
            out.append((None, f"fleet.robots[{r}].start" if isinstance(fl.robots, list) else f"fleet.starts[{r}]"))
    if sf.robot.start is not None:
        given, fld = out[0]
        if given is not None and tuple(given) != tuple(sf.robot.start):
            raise ScenarioError(path, fld, f"robot 0 starts at {list(given)} here but at {list(sf.robot.start)} by "
                                           f"robot.start; give robot 0's start once")
        out[0] = (sf.robot.start, "robot.start")
    return out


def _check_fleet_starts(sf: ScenarioFile, path: str, lay: Layout) -> int:
    """Claim every given start of a fleet on ``lay`` (inside the grid, on a free cell, distinct from
    every item and every other start); return how many starts are left to draw."""
    starts = fleet_starts(sf, path)
    for c, fld in starts[1:] if sf.fleet is not None else ():
        if c is not None:
            lay.claim(c, fld)
    if starts[0][0] is not None and starts[0][1] != "robot.start":
        lay.claim(starts[0][0], starts[0][1])  # robot.start was claimed with the fixed cells already
    return sum(c is None for c, _ in starts)


def resolve_fleet(sf: ScenarioFile, starts: list[Cell]) -> Optional[Fleet]:
    """The concrete ``Fleet`` of a file with every start fixed (None without ``fleet:``)."""
    fl = sf.fleet
    if fl is None:
        return None
    rb = sf.robot
    entries = fl.robots if isinstance(fl.robots, list) else [FleetRobotModel()] * fl.n_robots
    robots = tuple(RobotSpec(tuple(c), e.v_peak if e.v_peak is not None else rb.v_peak,
                             e.reach if e.reach is not None else rb.reach,
                             e.capacity if e.capacity is not None else rb.capacity)
                   for c, e in zip(starts, entries))
    return Fleet(robots, fl.collisions, fl.objective)


def explicit_instance(sf: ScenarioFile, start: Cell, episode: int = 0, seed: Optional[int] = None,
                      path: str = "<scenario>", fleet: Optional[Fleet] = None) -> Scenario:
    """The concrete instance of a file with an explicit objects list and receptacle cells."""
    if sf.objects is None or not isinstance(sf.receptacles, dict):
        raise ScenarioError(path, "objects", "expected an explicit objects: list with receptacles given as "
                                             "{name: [x, y]}; draw random or sweep files with scenario_instances")
    objs = tuple(
        ObjectSpec(o.at, o.primitive, o.receptacle, o.name or f"{o.primitive}{i}") for i, o in enumerate(sf.objects)
    )
    return make_instance(sf, start, tuple(sf.receptacles.items()), objs, episode, seed, fleet=fleet)


def make_instance(sf: ScenarioFile, start: Cell, recs, objs, episode: int, seed: Optional[int],
              obstacles: Optional[tuple] = None, fleet: Optional[Fleet] = None) -> Scenario:
    w, h = sf.size
    r = sf.robot
    d = sf.dynamics
    dyn = Dynamics(d.slip, d.grasp_fail, d.toss_miss) if d is not None else DETERMINISTIC
    return Scenario(
        width=w,
        height=h,
        start=start,
        receptacles=tuple(recs),
        objects=tuple(objs),
        obstacles=sf.obstacle_cells if obstacles is None else obstacles,
        cell_m=sf.grid.cell_m,
        v_peak=r.v_peak,
        t_toss=r.t_toss,
        t_pick=r.t_pick,
        reach=r.reach,
        name=sf.name or "scenario",
        episode=episode,
        seed=seed,
        dynamics=dyn,
        mc_episodes=d.episodes if d is not None and not dyn.deterministic else 1,
        mc_seed=d.seed if d is not None else 0,
        observe=None if sf.observe is None else Observe(sf.observe.radius, sf.observe.occlusion, sf.observe.count_known),
        map_frame=sf.map_frame,
        capacity=r.capacity,
        fleet=fleet,
    )
