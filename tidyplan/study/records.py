"""The record of one run (SPEC section 7) and its identity: what a study writes, stores and resumes.

A record is identified by its *key*: the instance's content hash, the planner's label, the budget
label and the planner's configuration (its name and parameters, ``config_key``), so two entries
that differ only in their parameters never share a key. ``record_from_json`` is the one way back
from a stored line: every field is checked (types, finite numbers) like any other input.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from tidyplan.model.scenario import Scenario


def scenario_hash(sc: Scenario) -> str:
    """Content hash of one concrete instance (every cell, time and parameter; 16 hex digits)."""
    d = dataclasses.asdict(sc)
    d.pop("map_frame", None)  # a map's cells are in obstacles; its frame only places them in metres
    if d.get("observe") is None:
        d.pop("observe", None)  # fully observed instances keep the hashes they had before observe:
    if d.get("fleet") is None and d.get("capacity") == 1:
        d.pop("fleet", None)  # one robot with one gripper (SPEC 1-8) keeps the hashes it had before fleets
        d.pop("capacity", None)
    blob = json.dumps(d, sort_keys=True, default=list).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def config_key(name: str, label: str, params: Optional[dict]) -> str:
    """The planner-configuration part of a record key: ``""`` for a plain entry (label = name, no
    parameters; so records written before keys held the configuration still resume), else 12 hex
    digits of the name and the parameters (sorted JSON)."""
    if name == label and not params:
        return ""
    blob = json.dumps({"name": name, "params": jsonable(params or {})}, sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:12]


@dataclass
class Record:
    """One planner on one instance (the ``--json`` record; one JSON line in ``records.jsonl``).

    ``valid`` is false for a refused run (``refused`` says why) and for a failed one (``failure``
    is the message, ``failure_kind`` one of ``tidyplan.study.failures.FAILURE_KINDS``); their
    times are None, and summaries leave them out."""

    scenario: str
    episode: int
    planner: str
    t_total: Optional[float]
    t_travel: Optional[float]
    t_handling: Optional[float]
    plan_s: float
    optimal: bool
    valid: bool
    seed: Optional[int] = None
    n_objects: int = 0
    n_toss: int = 0
    grid: tuple = ()
    budget: Optional[dict] = None
    budget_label: str = "default"
    path_length_m: Optional[float] = None
    n_actions: int = 0
    refused: Optional[str] = None
    scenario_hash: str = ""
    file: str = ""
    tidyplan_version: str = ""
    stats: dict = field(default_factory=dict)
    clairvoyant: Optional[float] = None  # observe: the best t_total known with every object known
    clairvoyant_optimal: Optional[bool] = None  # ... and whether it is a proven optimum
    regret: Optional[float] = None  # observe: t_total / clairvoyant - 1
    sweep_bound: Optional[float] = None  # observe: the sweep bound of the instance's map (tidyplan.model.po_bound)
    lower_bound: Optional[float] = None     # certified lower bound on t_total (s), if the planner has one
    certified_gap: Optional[float] = None   # (t_total - lower_bound) / t_total on the replayed t_total
    bound_method: Optional[str] = None      # how the bound was obtained ("proven optimal", "port LP ...")
    failure: Optional[str] = None           # why the run failed (one line), else None
    failure_kind: Optional[str] = None      # "planner error", "stranded by noise", "step limit", ...
    planner_name: str = ""                  # the planner run (registry name or module:Class); "" = ``planner``
    params: dict = field(default_factory=dict)  # its parameters from the scenario file
    map: Optional[dict] = None  # on a robot's map: its frame (origin, cell_m) and the start in metres
    makespan: Optional[float] = None  # fleets (SPEC 9): when the last object is done (s)
    t_sum: Optional[float] = None     # fleets: the sum over robots of each one's finish time (s)
    robots: Optional[list] = None     # fleets: per robot {finish, t_travel, t_handling, t_wait, path_length_m, objects}

    @property
    def key(self) -> tuple:
        """(scenario hash, label, budget label, configuration): the same as its task's key."""
        return (self.scenario_hash, self.planner, self.budget_label,
                config_key(self.planner_name or self.planner, self.planner, self.params))

    @property
    def usable(self) -> bool:
        """A valid run with a replayed t_total: what means, CIs and comparisons are made of."""
        return bool(self.valid) and self.t_total is not None

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d.pop("plan_actions", None)  # the plan itself is not part of the record (run --out writes it apart)
        d["grid"] = list(self.grid)
        d["stats"] = jsonable(self.stats)
        d["params"] = jsonable(self.params)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Record":
        names = {f.name for f in dataclasses.fields(cls)}
        kw = {k: v for k, v in d.items() if k in names}
        kw["grid"] = tuple(kw.get("grid", ()))
        return cls(**kw)


def jsonable(x):
    """``x`` as plain JSON data: numpy scalars and arrays unwrapped, non-finite floats as None."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return jsonable(float(x))
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, (str, int, float, bool)) or x is None:
        return x
    return repr(x)


def ci95(x: np.ndarray) -> Optional[float]:
    """Half-width of the normal 95% confidence interval of the mean (None for fewer than 2 values)."""
    return float(1.96 * x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else None


# ----------------------------------------------------------------------------- reading records back
_REQUIRED = ("scenario", "episode", "planner", "t_total", "t_travel", "t_handling", "plan_s", "optimal", "valid",
             "scenario_hash", "budget_label")
_NUMBER_OR_NULL = ("t_total", "t_travel", "t_handling", "path_length_m", "clairvoyant", "regret", "lower_bound",
                   "certified_gap", "makespan", "t_sum", "sweep_bound")
_STR = ("scenario", "planner", "budget_label", "scenario_hash", "file", "tidyplan_version", "planner_name")
_STR_OR_NULL = ("refused", "bound_method", "failure", "failure_kind")
_INT = ("episode", "n_objects", "n_toss", "n_actions")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _non_finite(x: Any, where: str) -> Optional[str]:
    """The dotted path of the first NaN or infinite number in ``x`` (None when there is none)."""
    if isinstance(x, float) and not math.isfinite(x):
        return where
    if isinstance(x, dict):
        for k, v in x.items():
            hit = _non_finite(v, f"{where}.{k}" if where else str(k))
            if hit:
                return hit
    if isinstance(x, list):
        for i, v in enumerate(x):
            hit = _non_finite(v, f"{where}[{i}]")
            if hit:
                return hit
    return None


def _shown(v: Any) -> str:
    text = json.dumps(v) if not isinstance(v, float) or math.isfinite(v) else str(v)
    return text if len(text) <= 40 else text[:37] + "..."


def record_from_json(d: Any) -> Record:
    """The record of one parsed JSON line, every field checked; ``ValueError`` naming the first
    bad field (missing, wrong type, NaN or infinite) otherwise. Unknown fields are ignored."""
    if not isinstance(d, dict):
        raise ValueError(f"a JSON {type(d).__name__}, not an object")
    for k in _REQUIRED:
        if k not in d:
            raise ValueError(f"field {k!r} is missing")
    bad = _non_finite(d, "")
    if bad:
        raise ValueError(f"field {bad!r} is not a finite number")

    def expect(k: str, ok: bool, what: str) -> None:
        if not ok:
            raise ValueError(f"field {k!r} is {_shown(d[k])}, expected {what}")

    for k in _NUMBER_OR_NULL:
        if k in d:
            expect(k, d[k] is None or _is_number(d[k]), "a number or null")
    expect("plan_s", _is_number(d["plan_s"]) and d["plan_s"] >= 0, "a number >= 0")
    for k in _STR:
        if k in d:
            expect(k, isinstance(d[k], str), "a string")
    if "map" in d:
        expect("map", d["map"] is None or isinstance(d["map"], dict), "an object or null")
    for k in _STR_OR_NULL:
        if k in d:
            expect(k, d[k] is None or isinstance(d[k], str), "a string or null")
    for k in _INT:
        if k in d:
            expect(k, _is_int(d[k]), "an integer")
    for k in ("optimal", "valid"):
        expect(k, isinstance(d[k], bool), "true or false")
    if "seed" in d:
        expect("seed", d["seed"] is None or _is_int(d["seed"]), "an integer or null")
    if "clairvoyant_optimal" in d:
        expect("clairvoyant_optimal", d["clairvoyant_optimal"] is None or isinstance(d["clairvoyant_optimal"], bool),
               "true, false or null")
    for k in ("stats", "params"):
        if k in d:
            expect(k, isinstance(d[k], dict), "an object")
    if "budget" in d:
        expect("budget", d["budget"] is None or isinstance(d["budget"], dict), "an object or null")
    if "robots" in d:
        expect("robots", d["robots"] is None or (isinstance(d["robots"], list)
                                                 and all(isinstance(v, dict) for v in d["robots"])),
               "a list of objects or null")
    if "grid" in d:
        expect("grid", isinstance(d["grid"], list) and all(_is_int(v) for v in d["grid"]), "a list of integers")
    if d["valid"] and d["t_total"] is None:
        raise ValueError("field 't_total' is null on a valid record")
    return Record.from_dict(d)
