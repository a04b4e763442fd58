"""Scalability sweeps: a grid of (floor size, object count) settings, K seeds each, and the growth
exponents of planning time and cleanup time fitted on a log-log scale."""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from tidyplan.errors import ScenarioError
from tidyplan.model import limits as L
from tidyplan.study.runner import Record
from tidyplan.model.scenario import ScenarioFile, check_semantics, load_scenarios
from tidyplan.planners.specs import check_planner_specs


def expand_sweep(sf: ScenarioFile, path: str = "<sweep>") -> list[ScenarioFile]:
    """One random ScenarioFile per setting of ``sf.sweep`` (``SweepModel.points``: the cross
    product, sizes outer and object counts inner, or the explicit ``settings`` list in order);
    each is validated like a file. Settings whose objects do not fit on the floor are an error
    naming them."""
    sw = sf.sweep
    if sw is None:
        raise ScenarioError(path, "sweep", "required field is missing; expected a sweep: section")
    if sw.seed + sw.seeds - 1 > L.MAX_SEED:  # checked here, in the sweep's words, not as the random.seed it becomes
        raise ScenarioError(path, "sweep.seed", f"seed + seeds - 1 must be at most {L.MAX_SEED}; use a smaller seed")
    n_obstacles = len(sf.obstacle_cells)
    fleet_points = sw.fleet_points()
    out = []
    for j, (size, n, cell_m) in enumerate(sw.points(sf.grid.cell_m)):
        where = setting_field(sw, j * len(fleet_points))
        for robots, capacity in fleet_points:
            free = size * size - n_obstacles - len(sf.receptacles) - (robots or 1)
            if n > free // 2:
                raise ScenarioError(path, f"{where}.objects" if where else "sweep.objects",
                                    f"{n} objects on a {size}x{size} floor" + (f" with {robots} robots" if robots else "")
                                    + f" leave too little room; use at most {max(0, free // 2)} there or drop that "
                                    + ('setting' if where else 'size'))
            data = sf.model_dump(exclude={"sweep", "name", "planners", "obstacles"}, exclude_none=True)
            data["obstacles"] = [{"rect": list(r)} for r in sf.obstacles]
            data["grid"] = {"size": [size, size], "cell_m": cell_m}
            data["random"] = {"objects": n, "toss": int(round(sw.toss_fraction * n)), "seed": sw.seed,
                              "episodes": sw.seeds}
            name = f"{sf.name}-{size}x{size}-{n}" + (f"-{cell_m:g}m" if cell_m != sf.grid.cell_m else "")
            if robots is not None or capacity is not None:  # every point a fleet: one model, one judge (SPEC 9)
                data["fleet"] = {**data.get("fleet", {}), "robots": robots or data.get("fleet", {}).get("robots", 1)}
                data["robot"] = {**data.get("robot", {}), **({"capacity": capacity} if capacity else {})}
                name += (f"-k{robots}" if robots else "") + (f"-c{capacity}" if capacity else "")
            sub = ScenarioFile.model_validate(data)
            sub = sub.model_copy(update={"name": name, "planners": sf.planners})
            try:
                check_semantics(sub, path)
            except ScenarioError as exc:
                raise as_sweep_error(exc, sub, where) from None
            out.append(sub)
    names = [s.name for s in out] if sw.settings is not None else []
    for k, name in enumerate(names):
        if name in names[:k]:
            raise ScenarioError(path, setting_field(sw, k) or "sweep", f"the same setting as settings"
                                f"[{names.index(name) // len(fleet_points)}] ({name}); remove one of them")
    return out


def setting_field(sw, k: int) -> Optional[str]:
    """The field of the setting that expanded scenario ``k`` of sweep ``sw`` comes from, as the
    file writes it (``sweep.settings[j]``; each setting expands to one scenario per fleet point),
    or None for a cross product (whose settings are not written one by one)."""
    return f"sweep.settings[{k // len(sw.fleet_points())}]" if sw.settings is not None else None


def fleet_point(sf: ScenarioFile) -> tuple[int, int]:
    """(robots, capacity) of an expanded sweep setting (1 and ``robot.capacity`` without ``fleet:``)."""
    return (sf.fleet.n_robots if sf.fleet is not None else 1), sf.robot.capacity


#: the fields of a sweep setting (a random: file) as the sweep file names them
_SWEEP_FIELDS = {"random": "sweep", "random.seed": "sweep.seed", "random.episodes": "sweep.seeds",
                 "random.objects": "sweep.objects", "random.toss": "sweep.toss_fraction", "grid.size": "sweep.size",
                 "grid.cell_m": "grid.cell_m"}


def as_sweep_error(exc: ScenarioError, setting: ScenarioFile, where: Optional[str] = None) -> ScenarioError:
    """An error of one sweep setting in the sweep file's words: the field the user wrote
    (``sweep.seed``, not the ``random.seed`` the setting is drawn with; ``where``, e.g.
    ``sweep.settings[2]``, for a listed setting's own fields) and which setting it is."""
    field = _SWEEP_FIELDS.get(exc.field)
    if field is None:
        return exc
    if where is not None and exc.field in ("grid.size", "random.objects", "grid.cell_m", "random"):
        field = where if exc.field == "random" else f"{where}.{exc.field.split('.')[1]}"
    if setting.random is not None:
        cell = f" at {setting.grid.cell_m:g} m" if where is not None else ""
        what = f"size {setting.size[0]}, {setting.random.objects} objects{cell}"
    else:
        what = setting.name
    return type(exc)(exc.file, field, f"{what}: {exc.detail}")


def load_sweep(path, *, allow_import: bool = False) -> list[ScenarioFile]:
    """The scenarios of a sweep file (every document must have a ``sweep:`` section)."""
    out = []
    for k, sf in enumerate(load_scenarios(path, allow_import=allow_import)):
        # planners checked here rather than through study.files, which imports model.instances (which imports us)
        check_planner_specs(sf, str(path), allow_import=allow_import)
        if sf.sweep is None:
            raise ScenarioError(str(path), "sweep", "required field is missing; tidyplan sweep needs a sweep: section "
                                                    "(e.g. sweep: {size: [25, 50], objects: [5, 10]}); use tidyplan run for plain files")
        out += expand_sweep(sf, str(path))
    return out


def sweep_rows(records: Sequence[Record], cell_m: Optional[dict] = None, fleet: Optional[dict] = None) -> list[dict]:
    """Per (planner, setting): means over the seeds' valid runs; refusals and failures counted
    (``n_refused``, ``n_failed``), not dropped. ``cell_m`` maps a setting's scenario name to its
    cell size (the sweep's ``settings`` may give one per setting; default 1.0), ``fleet`` to its
    (robots, capacity) (``fleet_point``; default (1, 1)).

    Per row: ``plan_s`` and ``cpu_s`` (the planner's wall and CPU seconds), ``peak_mb`` (its peak
    resident memory, where measured), ``t_total``, ``vs_greedy`` (mean of t_total / greedy's on
    the same instance - 1), ``gap`` (mean certified gap, over the runs that have a bound),
    ``over_s`` (worst seconds past the requested budget), ``models`` (the static models searched),
    ``robots`` and ``capacity``, ``makespan`` (the mean judged makespan of fleet runs, else None)."""
    cell_m, fleet = cell_m or {}, fleet or {}
    greedy = {r.scenario_hash: r.t_total for r in records if r.planner == "greedy" and r.usable}
    groups: dict[tuple, list[Record]] = {}
    for r in records:
        groups.setdefault((r.planner, r.budget_label, r.grid[0], r.n_objects, cell_m.get(r.scenario, 1.0))
                          + tuple(fleet.get(r.scenario, (1, 1))), []).append(r)
    rows = []
    for (planner, blabel, size, n, cm, k, cap), rs in sorted(groups.items(), key=lambda kv: kv[0]):
        ok = [r for r in rs if r.usable]
        refused = [r for r in rs if r.refused is not None]
        budgets = [(r.stats.get("budget") or {}) for r in ok]
        over = [b["used_s"] - b["requested_s"] for b in budgets if b.get("requested_s") is not None and "used_s" in b]
        rows.append(dict(planner=planner if blabel == "default" else f"{planner} [{blabel}]", size=size, objects=n,
                         cell_m=cm, cells=size * size, robots=k, capacity=cap,
                         makespan=_mean([r.makespan for r in ok]),
                         runs=len(rs), refused=refused[0].refused if refused and not ok else None,
                         n_refused=len(refused), n_failed=len(rs) - len(ok) - len(refused),
                         plan_s=_mean([r.plan_s for r in ok]), t_total=_mean([r.t_total for r in ok]),
                         cpu_s=_mean([r.stats.get("cpu_s") for r in ok]),
                         peak_mb=_mean([r.stats.get("peak_rss_mb") for r in ok]),
                         vs_greedy=_mean([r.t_total / greedy[r.scenario_hash] - 1 for r in ok
                                          if r.planner != "greedy" and greedy.get(r.scenario_hash)]),
                         gap=_mean([r.certified_gap for r in ok]), over_s=max(over) if over else None,
                         models=sorted({str(r.stats["model"]) for r in ok if r.stats.get("model")})))
    return rows


def _mean(xs) -> Optional[float]:
    """The mean of the numbers in ``xs`` (None entries left out); None when there are none."""
    xs = [float(x) for x in xs if x is not None]
    return float(np.mean(xs)) if xs else None


def fit_growth(rows: Sequence[dict], y: str = "plan_s", factors: Sequence[str] = ("size", "objects")
               ) -> dict[str, dict[str, float]]:
    """Least-squares fit of log y = a + b log size + c log objects per planner (only the factors
    that vary; ``factors=("cells", "objects")`` fits on the floor's cells instead of its side);
    returns {planner: {"size": b, "objects": c}}. Refused settings are left out, and so is a
    planner whose settings move the factors together (no separate exponents exist)."""
    out: dict[str, dict[str, float]] = {}
    for planner in dict.fromkeys(r["planner"] for r in rows):
        pts = [r for r in rows if r["planner"] == planner and r[y] is not None and r[y] > 0]
        varying = [f for f in factors if len({r[f] for r in pts}) > 1]
        if not varying or len(pts) < len(varying) + 1:
            continue
        X = np.column_stack([np.ones(len(pts))] + [np.log([r[f] for r in pts]) for f in varying])
        if np.linalg.matrix_rank(X) < X.shape[1]:
            continue  # the factors moved together (a settings list along a line): no separate exponents
        coef, *_ = np.linalg.lstsq(X, np.log([r[y] for r in pts]), rcond=None)
        out[planner] = {f: float(c) for f, c in zip(varying, coef[1:])}
    return out


def format_fit(fit: dict[str, float]) -> str:
    return " * ".join(f"{f}^{e:.2f}" for f, e in fit.items()) if fit else "-"


def _is_finite(x: Optional[float]) -> bool:
    return x is not None and math.isfinite(x)
