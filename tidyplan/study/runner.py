"""Run planners on scenario instances: tasks, the records of SPEC section 7, and their summary.

A ``RunTask`` is one (instance, planner, budget); ``execute`` turns it into a ``Record`` in any
process (tasks and records are plain picklable data, so local pools and Dask run the same code).
Each task gets a fresh MDP, so no planner profits from another's cached distance fields, and every
plan is replayed by the simulator: the record's times are the replay's.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from typing import Iterable, Optional, Sequence

import numpy as np

from tidyplan.errors import PlannerRefusedError
from tidyplan.model.mdp import CleanupMDP
from tidyplan.planners.base import Budget, grace_seconds, make_planner
from tidyplan.model.scenario import PlannerSpec, Scenario, budget_label
from tidyplan.model.simulate import simulate
from tidyplan.model.world import World

REFERENCE = "greedy"
#: The reference under partial observability (observe:): TidyBot's greedy with the frontier rule.
PO_REFERENCE = "frontier"


def scenario_hash(sc: Scenario) -> str:
    """Content hash of one concrete instance (every cell, time and parameter; 16 hex digits)."""
    d = dataclasses.asdict(sc)
    if d.get("observe") is None:
        d.pop("observe", None)  # fully observed instances keep the hashes they had before observe:
    blob = json.dumps(d, sort_keys=True, default=list).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


@dataclass(frozen=True)
class RunTask:
    """One planner with one budget on one instance."""

    scenario: Scenario
    planner: str
    label: str
    params: dict
    budget: Optional[dict]
    budget_label: str
    file: str = ""

    @property
    def key(self) -> tuple:
        """Identity of the run: re-running a study skips tasks whose key is already recorded."""
        return (scenario_hash(self.scenario), self.label, self.budget_label)


@dataclass
class Record:
    """One planner on one instance (the ``--json`` record; one JSON line in ``records.jsonl``)."""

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
    lower_bound: Optional[float] = None     # certified lower bound on t_total (s), if the planner has one
    certified_gap: Optional[float] = None   # (t_total - lower_bound) / t_total on the replayed t_total
    bound_method: Optional[str] = None      # how the bound was obtained ("proven optimal", "port LP ...")

    @property
    def key(self) -> tuple:
        return (self.scenario_hash, self.planner, self.budget_label)

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["grid"] = list(self.grid)
        d["stats"] = _jsonable(self.stats)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Record":
        names = {f.name for f in dataclasses.fields(cls)}
        kw = {k: v for k, v in d.items() if k in names}
        kw["grid"] = tuple(kw.get("grid", ()))
        return cls(**kw)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, (str, int, float, bool)) or x is None:
        return x
    return repr(x)


def planner_specs(names: Sequence[str] = (), from_file: Optional[Sequence[PlannerSpec]] = None,
                  reference: str = REFERENCE) -> list[PlannerSpec]:
    """The planners to run: ``names`` if given, else the file's list, else the reference; the
    reference (greedy; frontier under observe:) is always included (first) for improvements."""
    specs = [PlannerSpec(n) for n in names] if names else list(from_file or [PlannerSpec(reference)])
    if not any(s.name == reference for s in specs):
        specs.insert(0, PlannerSpec(reference))
    return specs


def check_planners(specs: Sequence[PlannerSpec]) -> None:
    """Instantiate every planner once, so a bad name or parameter fails before any work."""
    for s in specs:
        make_planner(s.name, **s.params)


def expand_tasks(instances: Iterable[Scenario], specs: Sequence[PlannerSpec], file: str = "") -> list[RunTask]:
    """Every (instance, planner, budget) of a study, in a stable order."""
    out = []
    for sc in instances:
        for s in specs:
            for b in s.budget_ladder():
                out.append(RunTask(sc, s.name, s.label, dict(s.params),
                                   None if b is None else b.model_dump(), budget_label(b), file))
    return out


def budget_from_spec(spec: Optional[dict]) -> Optional[Budget]:
    """A task's budget dict as a ``Budget``; None (no budget given) means the planner's default."""
    if spec is None:
        return None
    return Budget(iterations=spec.get("iterations"), seconds=spec.get("seconds"))


def execute(task: RunTask) -> Record:
    """Plan one instance with one planner and budget, replay the plan, and return the record.

    A ``PlannerRefusedError`` becomes a refused record; an invalid plan raises (a planner bug)."""
    from tidyplan import __version__

    sc = task.scenario
    planner = make_planner(task.planner, **task.params)
    budget = budget_from_spec(task.budget)
    world = World.from_scenario(sc)
    mdp = CleanupMDP(world)
    base = dict(scenario=sc.name, episode=sc.episode, planner=task.label, seed=sc.seed, n_objects=sc.n_objects,
                n_toss=sc.n_toss, grid=(sc.width, sc.height), budget=task.budget, budget_label=task.budget_label,
                scenario_hash=scenario_hash(sc), file=task.file, tidyplan_version=__version__)
    if sc.observe is not None:
        from tidyplan.study.po_episode import execute_observe

        return execute_observe(task, planner, budget, world, base)
    if not sc.dynamics.deterministic:
        return _execute_monte_carlo(task, planner, budget, mdp, base)
    t0 = time.perf_counter()
    try:
        plan = planner.plan(mdp, budget)
    except PlannerRefusedError as exc:
        return Record(**base, t_total=None, t_travel=None, t_handling=None, plan_s=time.perf_counter() - t0,
                      optimal=False, valid=False, refused=str(exc))
    plan_s = time.perf_counter() - t0
    res = simulate(world, plan.actions, planner=task.label)  # raises on an invalid plan: a planner bug
    stats = dict(plan.stats)
    stats["budget"] = budget_report(planner, budget, plan_s, stats.get("budget"))
    return Record(**base, t_total=res.t_total, t_travel=res.t_travel, t_handling=res.t_handling, plan_s=plan_s,
                  optimal=bool(plan.optimal), valid=res.valid, path_length_m=res.path_length_m,
                  n_actions=res.n_actions, stats=_jsonable(stats), **certificate(plan, res.t_total))


def certificate(plan, t_total: float) -> dict:
    """The record's ``lower_bound``, ``certified_gap`` and ``bound_method`` from a plan's stats: a
    proven plan's bound is its replayed t_total (gap 0, "proven optimal"); otherwise the planner's
    ``stats["lower_bound"]`` against the replayed t_total; none without a bound."""
    st = plan.stats if isinstance(plan.stats, dict) else {}
    lb = st.get("lower_bound")
    how = st.get("lower_bound_method")
    if plan.optimal:
        how = how if isinstance(how, str) and how.startswith("proven optimal") else "proven optimal"
        return {"lower_bound": float(t_total), "certified_gap": 0.0, "bound_method": how}
    if lb is None or not math.isfinite(float(lb)) or t_total is None:
        return {}
    gap = max(0.0, (t_total - float(lb)) / t_total) if t_total > 0 else 0.0
    return {"lower_bound": float(lb), "certified_gap": gap, "bound_method": str(how or "lower bound")}


def budget_report(planner, budget: Optional[Budget], plan_s: float, reported: Optional[dict] = None) -> dict:
    """The record's ``stats.budget``: the budget that applied (the planner's default when none was
    given), the wall seconds the runner measured around ``plan`` (``used_s``), whether that is
    within the contract (``seconds + grace_seconds(seconds)``), and what the planner says it cut."""
    applied = budget if budget is not None else getattr(type(planner), "default_budget", None)
    out = {"requested_s": getattr(applied, "seconds", None),
           "requested_iterations": getattr(applied, "iterations", None),
           "default": budget is None}
    if isinstance(reported, dict):
        out.update({k: v for k, v in reported.items() if k not in ("requested_s", "requested_iterations")})
        out.setdefault("planner_used_s", reported.get("used_s"))
    out["used_s"] = plan_s
    secs = out["requested_s"]
    out["within"] = None if secs is None else bool(plan_s <= secs + grace_seconds(secs))
    out.setdefault("cut", [])
    return out


def _execute_monte_carlo(task: RunTask, planner, budget, mdp, base: dict) -> Record:
    """M closed-loop episodes; episode m uses ``default_rng(mc_seed + m)`` for every planner, so
    planners face the same outcome stream (common random numbers)."""
    from tidyplan.study.closed_loop import controller_for, run_episode

    sc = task.scenario
    t0 = time.perf_counter()
    totals, travel, handling, plan_s, deviations = [], [], [], [], []
    try:
        for m in range(sc.mc_episodes):
            ctl = controller_for(planner, mdp, budget)
            ep = run_episode(mdp.world, ctl, np.random.default_rng(sc.mc_seed + m), planner=task.label)
            totals.append(ep.t_total)
            travel.append(ep.t_travel)
            handling.append(ep.t_handling)
            plan_s.append(ep.plan_s)
            deviations.append(ep.deviations)
    except PlannerRefusedError as exc:
        return Record(**base, t_total=None, t_travel=None, t_handling=None, plan_s=time.perf_counter() - t0,
                      optimal=False, valid=False, refused=str(exc))
    t = np.array(totals)
    stats = {"mc": {"episodes": len(t), "seed": sc.mc_seed, "t_totals": totals, "ci95": _ci95(t),
                    "mean_deviations": float(np.mean(deviations)),
                    "dynamics": dataclasses.asdict(sc.dynamics)}}
    expected = getattr(ctl, "expected_t_total", None)
    if expected is not None:
        stats["mc"]["expected_t_total"] = float(expected)
    return Record(**base, t_total=float(t.mean()), t_travel=float(np.mean(travel)), t_handling=float(np.mean(handling)),
                  plan_s=float(np.mean(plan_s)), optimal=bool(getattr(ctl, "optimal", False)), valid=True,
                  n_actions=0, stats=stats)


# ----------------------------------------------------------------------------- summaries
def enrich(records: Sequence[Record]) -> list[dict]:
    """Records as dicts with ``improvement_pct`` (over greedy on the same instance, default budget)
    and ``gap_pct`` (to the proven optimum if any run proved one, else to the best run known),
    plus ``reference`` = "optimum" or "best known"."""
    greedy, best, proven, clair = {}, {}, {}, {}
    for r in records:
        if r.clairvoyant is not None:
            clair[r.scenario_hash] = min(clair.get(r.scenario_hash, math.inf), r.clairvoyant)
        if r.t_total is None:
            continue
        h = r.scenario_hash
        if r.planner == (PO_REFERENCE if r.clairvoyant is not None else REFERENCE):
            greedy.setdefault(h, r.t_total)
        best[h] = min(best.get(h, math.inf), r.t_total)
        if r.optimal:
            proven[h] = min(proven.get(h, math.inf), r.t_total)
    greedy_mc = {r.scenario_hash: _episode_totals(r) for r in records
                 if r.planner == (PO_REFERENCE if r.clairvoyant is not None else REFERENCE) and r.t_total is not None
                 and _episode_totals(r) is not None}
    out = []
    for r in records:
        d = r.as_dict()
        h = r.scenario_hash
        ref = proven.get(h, best.get(h))
        d["crn_diffs"] = None
        eps = _episode_totals(r) if r.t_total is not None else None
        if eps is not None and h in greedy_mc and len(eps) == len(greedy_mc[h]):
            d["crn_diffs"] = list(np.array(eps) - np.array(greedy_mc[h]))
        d["improvement_pct"] = (100.0 * (greedy[h] - r.t_total) / greedy[h]) if r.t_total is not None and h in greedy else None
        d["gap_pct"] = (100.0 * (r.t_total - ref) / ref) if r.t_total is not None and ref else None
        d["reference"] = "optimum" if h in proven else "best known"
        lb = r.lower_bound if r.lower_bound is not None else (
            r.stats.get("lower_bound") if isinstance(r.stats, dict) else None)
        d["lb_gap_pct"] = (100.0 * (r.t_total - lb) / lb) if r.t_total is not None and lb else None
        c = clair.get(h)
        d["regret"] = (r.t_total / c - 1.0) if r.t_total is not None and c else None
        d["regrets"] = [t / c - 1.0 for t in eps] if eps is not None and c else None  # per episode
        out.append(d)
    return out


def _episode_totals(r: Record) -> Optional[list]:
    """The per-episode t_totals of a record (Monte Carlo under noise, the PO episodes under
    observe:), in episode order, so two planners' lists pair up (common random numbers); None
    for a single deterministic run."""
    st = r.stats if isinstance(r.stats, dict) else {}
    for key in ("mc", "po"):
        if key in st and st[key].get("t_totals") is not None:
            return list(st[key]["t_totals"])
    return None
def short_method(how: Optional[str]) -> str:
    """A bound method in a word or two, for tables (the record keeps the full text)."""
    if not how:
        return "-"
    if how.startswith("proven optimal"):
        return "proven"
    if "branch-and-bound" in how:
        return "port B&B"
    if how.startswith("port LP"):
        return "port LP" if "not converged" not in how else "port LP (partial)"
    return how.split(" (")[0]


def _ci95(x: np.ndarray) -> Optional[float]:
    return float(1.96 * x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else None


def summarise(records: Sequence[Record]) -> list[dict]:
    """Per (scenario, planner, budget): runs, refusals, mean t_total with its 95% CI, min/max, mean
    improvement over greedy (%), mean gap to the optimum / best known (%), mean planning seconds,
    and how many plans were proven optimal; the paired (CRN) difference to greedy (under observe:
    frontier) per episode with its CI, and under observe: the mean regret with its CI over episodes."""
    rows = []
    enriched = enrich(records)
    groups: dict[tuple, list[dict]] = {}
    for d in enriched:
        groups.setdefault((d["scenario"], d["planner"], d["budget_label"]), []).append(d)
    for (scen, name, blabel), ds in groups.items():
        ok = [d for d in ds if d["t_total"] is not None]
        t = np.array([d["t_total"] for d in ok])
        imp = np.array([d["improvement_pct"] for d in ok if d["improvement_pct"] is not None])
        gap = np.array([d["gap_pct"] for d in ok if d["gap_pct"] is not None])
        lbg = np.array([d["lb_gap_pct"] for d in ok if d["lb_gap_pct"] is not None])
        diffs = np.array([x for d in ok if d.get("crn_diffs") for x in d["crn_diffs"]])
        reg = np.array([d["regret"] for d in ok if d["regret"] is not None])
        reg_eps = np.array([x for d in ok if d.get("regrets") for x in d["regrets"]])
        mc_t = np.array([x for d in ok if "mc" in d["stats"] for x in d["stats"]["mc"]["t_totals"]])
        rows.append(dict(
            scenario=scen, planner=name, budget_label=blabel, runs=len(ds), refused=len(ds) - len(ok),
            mean=float(t.mean()) if len(t) else None,
            ci95=(_ci95(mc_t) if len(mc_t) else _ci95(t)) if len(t) else None,
            crn_diff=float(diffs.mean()) if len(diffs) else None, crn_ci95=_ci95(diffs) if len(diffs) else None,
            mc_episodes=len(mc_t),
            min=float(t.min()) if len(t) else None, max=float(t.max()) if len(t) else None,
            improvement_pct=float(imp.mean()) if len(imp) else None,
            gap_pct=float(gap.mean()) if len(gap) else None,
            lb_gap_pct=float(lbg.max()) if len(lbg) else None,
            bound_method=", ".join(sorted({short_method(d.get("bound_method")) for d in ok
                                           if d.get("bound_method")})) or None,
            reference="optimum" if ds and all(d["reference"] == "optimum" for d in ds) else "best known",
            plan_s=float(np.mean([d["plan_s"] for d in ds])),
            optimal=sum(bool(d["optimal"]) for d in ok),
            regret=float(reg.mean()) if len(reg) else None,
            regret_ci95=_ci95(reg_eps) if len(reg_eps) else None,
        ))
    return rows
