"""Run planners on scenario instances: tasks, the records of SPEC section 7, and their summary.

A ``RunTask`` is one (instance, planner, budget); ``execute`` turns it into a ``Record`` in any
process (tasks and records are plain picklable data, so local pools and Dask run the same code).
Each task gets a fresh MDP, so no planner profits from another's cached distance fields, and every
plan is replayed by the simulator: the record's times are the replay's.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Iterable, Optional, Sequence

import numpy as np

from tidyplan._version import __version__
from tidyplan.errors import PlannerRefusedError
from tidyplan.model.mdp import CleanupMDP
from tidyplan.model.scenario import PlannerSpec, Scenario, budget_label
from tidyplan.planners.specs import check_planner_labels
from tidyplan.model.simulate import simulate
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, grace_seconds, make_planner
from tidyplan.planners.greedy import GreedyPlanner
from tidyplan.study.closed_loop import controller_for, run_episode
from tidyplan.study.export import map_record
from tidyplan.study.failures import failed_record
from tidyplan.study.po_episode import execute_observe
from tidyplan.study.resources import RunResources
from tidyplan.study.records import Record, ci95, config_key, jsonable, scenario_hash

REFERENCE = "greedy"
#: The reference under partial observability (observe:): TidyBot's greedy with the frontier rule.
PO_REFERENCE = "frontier"
_jsonable, _ci95 = jsonable, ci95  # the names older code imported from here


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
        """Identity of the run: re-running a study skips tasks whose key is already recorded.
        The same as the key of the record it makes (``Record.key``)."""
        return (scenario_hash(self.scenario), self.label, self.budget_label,
                config_key(self.planner, self.label, self.params))


def planner_specs(names: Sequence[str] = (), from_file: Optional[Sequence[PlannerSpec]] = None,
                  reference: str = REFERENCE) -> list[PlannerSpec]:
    """The planners to run: ``names`` if given (each once), else the file's list, else the
    reference; the reference (greedy; frontier under observe:) is always included (first) for
    improvements."""
    specs = [PlannerSpec(n) for n in dict.fromkeys(names)] if names else list(from_file or [PlannerSpec(reference)])
    if not any(s.label == reference for s in specs):
        specs.insert(0, PlannerSpec(reference))
    return specs


def check_planners(specs: Sequence[PlannerSpec], path: str = "<planners>") -> None:
    """Instantiate every planner once, so a bad name or parameter fails before any work; and
    refuse labels that would mix up results (``check_planner_labels``, on the list as run: the
    file's, after ``--planner`` / ``--budget`` and with the reference added)."""
    for s in specs:
        make_planner(s.name, **s.params)
    check_planner_labels(specs, path, lambda i: f"planner {i + 1} of {len(specs)} as run ({specs[i].name})")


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

    Never raises for one run's sake: a ``PlannerRefusedError`` becomes a refused record, any other
    ``Exception`` (a planner error or crash, an invalid plan, a step limit, noise stranding the
    episode) a failed record (``valid: false``, ``failure``, ``failure_kind``; see
    ``tidyplan.study.failures``). ``KeyboardInterrupt`` and the like propagate."""
    sc = task.scenario
    base = dict(scenario=sc.name, episode=sc.episode, planner=task.label, seed=sc.seed, n_objects=sc.n_objects,
                n_toss=sc.n_toss, grid=(sc.width, sc.height), budget=task.budget, budget_label=task.budget_label,
                scenario_hash=scenario_hash(sc), file=task.file, tidyplan_version=__version__,
                planner_name=task.planner, params=jsonable(dict(task.params)), map=map_record(sc))
    t0 = time.perf_counter()
    try:
        return _execute(task, base)
    except PlannerRefusedError as exc:
        return Record(**base, t_total=None, t_travel=None, t_handling=None, plan_s=time.perf_counter() - t0,
                      optimal=False, valid=False, refused=str(exc))
    except Exception as exc:  # noqa: BLE001 - one failed run is a record, never the end of a study
        return failed_record(base, exc, time.perf_counter() - t0)


def _execute(task: RunTask, base: dict) -> Record:
    sc = task.scenario
    planner = make_planner(task.planner, **task.params)
    budget = budget_from_spec(task.budget)
    if sc.is_fleet:
        return _execute_fleet(task, base, planner, budget)
    world = World.from_scenario(sc)
    if sc.observe is not None:
        return execute_observe(task, planner, budget, world, base)
    mdp = CleanupMDP(world)
    if not sc.dynamics.deterministic:
        return _execute_monte_carlo(task, planner, budget, mdp, base)
    with RunResources() as used:
        t0 = time.perf_counter()
        plan = planner.plan(mdp, budget)
        plan_s = time.perf_counter() - t0
    res = simulate(world, plan.actions, planner=task.label)  # raises on an invalid plan: a planner bug
    stats = dict(plan.stats)
    stats.update(used.stats())  # CPU seconds and peak memory of the plan (a sweep reports them)
    stats["budget"] = budget_report(planner, budget, plan_s, stats.get("budget"))
    rec = Record(**base, t_total=res.t_total, t_travel=res.t_travel, t_handling=res.t_handling, plan_s=plan_s,
                 optimal=bool(plan.optimal), valid=res.valid, path_length_m=res.path_length_m,
                 n_actions=res.n_actions, stats=jsonable(stats), **certificate(plan, res.t_total))
    rec.plan_actions = [int(a) for a in plan.actions]  # not a record field: run --out writes it as a plan file
    return rec


def fleet_refusal(label: str) -> str:
    """Why a single-robot planner does not run a SPEC 9 instance (fleet: or robot.capacity)."""
    return (f"planner {label!r} plans for one robot carrying one object; this instance has fleet: or "
            f"robot.capacity > 1 (SPEC 9), which only greedy (the fleet baseline), ordering, mcts and the peers ortools and pyvrp support so far "
            f"(docs/fleets.md)")


def plan_fleet_instance(planner, fw, budget: Optional[Budget], label: str) -> tuple:
    """(fleet plan, stats) of ``planner`` on the fleet world ``fw``: greedy runs the fleet baseline
    (SPEC 9's rule), a planner with the ``plan_fleet(fleet_world, budget)`` hook runs it, any other
    planner refuses (``PlannerRefusedError``). The runner and ``tidyplan animate`` share it."""
    from tidyplan.fleet.baseline import fleet_baseline

    if type(planner) is GreedyPlanner:
        return fleet_baseline(fw, who=label), {}
    if callable(getattr(planner, "plan_fleet", None)):
        return planner.plan_fleet(fw, budget)
    raise PlannerRefusedError(fleet_refusal(label))


def _execute_fleet(task: RunTask, base: dict, planner, budget: Optional[Budget] = None) -> Record:
    """A SPEC 9 instance with the fleet baseline (or ``planner.plan_fleet(fleet_world, budget)``,
    which returns a plan and its stats), judged by the fleet judge: ``t_total`` is the
    objective (makespan or t_sum); ``t_travel``, ``t_handling``, ``path_length_m`` and
    ``n_actions`` are summed over the robots; ``makespan``, ``t_sum`` and ``robots`` as judged;
    ``lower_bound`` and ``certified_gap`` from ``tidyplan.fleet.bound`` on the objective."""
    from tidyplan.fleet.bound import fleet_lower_bound
    from tidyplan.fleet.judge import judge
    from tidyplan.fleet.world import FleetWorld

    fw = FleetWorld.from_scenario(task.scenario)
    t0 = time.perf_counter()
    plan, stats = plan_fleet_instance(planner, fw, budget, task.label)
    plan_s = time.perf_counter() - t0
    if type(planner) is not GreedyPlanner:
        stats["budget"] = budget_report(planner, budget, plan_s, stats.get("budget"))
    res = judge(fw, plan, planner=task.label)  # raises on an invalid plan: a planner bug
    bound = fleet_lower_bound(fw)
    cert = bound_fields(bound.for_objective(res.objective), res.t_total, bound.method)
    robots = [dict(finish=r.finish, t_travel=r.t_travel, t_handling=r.t_handling, t_wait=r.t_wait,
                   path_length_m=r.path_length_m, objects=r.objects, n_actions=r.n_actions) for r in res.robots]
    rec = Record(**base, t_total=res.t_total, t_travel=sum(r.t_travel for r in res.robots),
                 t_handling=sum(r.t_handling for r in res.robots), plan_s=plan_s, optimal=False, valid=True,
                 path_length_m=sum(r.path_length_m for r in res.robots), n_actions=sum(r.n_actions for r in res.robots),
                 stats=jsonable({**stats, "objective": res.objective, "collisions": fw.collisions}),
                 makespan=res.makespan, t_sum=res.t_sum, robots=robots, **cert)
    rec.plan_actions = plan.to_json()  # not a record field: run --out writes it as a fleet plan file
    return rec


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
    return bound_fields(float(lb), t_total, str(how or "lower bound"))


def bound_fields(lb: float, t_total: float, how: str) -> dict:
    """A record's ``lower_bound``, ``certified_gap`` (on the replayed ``t_total``) and ``bound_method``."""
    gap = max(0.0, (t_total - lb) / t_total) if t_total > 0 else 0.0
    return {"lower_bound": float(lb), "certified_gap": gap, "bound_method": how}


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
    planners face the same outcome stream (common random numbers). The first episode that fails
    makes the record a failed one naming it (a mean over the others would be biased)."""
    sc = task.scenario
    t0 = time.perf_counter()
    totals, travel, handling, plan_s, deviations = [], [], [], [], []
    for m in range(sc.mc_episodes):
        try:
            ctl = controller_for(planner, mdp, budget)
            ep = run_episode(mdp.world, ctl, np.random.default_rng(sc.mc_seed + m), planner=task.label)
        except PlannerRefusedError:
            raise
        except Exception as exc:  # noqa: BLE001 - recorded by the runner, never the end of a study
            return failed_record(base, exc, time.perf_counter() - t0, episode=m, episodes=sc.mc_episodes)
        totals.append(ep.t_total)
        travel.append(ep.t_travel)
        handling.append(ep.t_handling)
        plan_s.append(ep.plan_s)
        deviations.append(ep.deviations)
    t = np.array(totals)
    stats = {"mc": {"episodes": len(t), "seed": sc.mc_seed, "t_totals": totals, "ci95": ci95(t),
                    "mean_deviations": float(np.mean(deviations)),
                    "dynamics": dataclasses.asdict(sc.dynamics)}}
    expected = getattr(ctl, "expected_t_total", None)
    if expected is not None:
        stats["mc"]["expected_t_total"] = float(expected)
    return Record(**base, t_total=float(t.mean()), t_travel=float(np.mean(travel)), t_handling=float(np.mean(handling)),
                  plan_s=float(np.mean(plan_s)), optimal=bool(getattr(ctl, "optimal", False)), valid=True,
                  n_actions=0, stats=jsonable(stats))


# ----------------------------------------------------------------------------- summaries
def is_reference(r: Record) -> bool:
    """Whether ``r`` is a run of the study's reference: greedy, or frontier under observe:."""
    ref = PO_REFERENCE if r.clairvoyant is not None or (isinstance(r.stats, dict) and "po" in r.stats) else REFERENCE
    return r.planner == ref and (r.planner_name or r.planner) == ref


def relative_pct(t: Optional[float], ref: Optional[float]) -> Optional[float]:
    """``100 (t - ref) / ref``; 0 when both are 0 (a 0 s instance), None when ``ref`` is 0 and ``t`` is not."""
    if t is None or ref is None:
        return None
    if ref == 0:
        return 0.0 if t == 0 else None
    return 100.0 * (t - ref) / ref


def _regret(t: Optional[float], c: Optional[float]) -> Optional[float]:
    """``t / c - 1`` (0 when both are 0, None when only ``c`` is)."""
    if t is None or c is None:
        return None
    if c == 0:
        return 0.0 if t == 0 else None
    return t / c - 1.0


def enrich(records: Sequence[Record]) -> list[dict]:
    """Records as dicts with ``improvement_pct`` (over greedy on the same instance, default budget)
    and ``gap_pct`` (to the proven optimum if any run proved one, else to the best run known),
    plus ``reference`` = "optimum" or "best known". Only valid runs (``Record.usable``) get
    figures and serve as references; refused and failed ones are passed through with None."""
    greedy, best, proven, clair = {}, {}, {}, {}
    usable = [r for r in records if r.usable]
    for r in usable:
        h = r.scenario_hash
        if r.clairvoyant is not None:
            clair[h] = min(clair.get(h, math.inf), r.clairvoyant)
        if is_reference(r):
            greedy.setdefault(h, r.t_total)
        best[h] = min(best.get(h, math.inf), r.t_total)
        if r.optimal:
            proven[h] = min(proven.get(h, math.inf), r.t_total)
    greedy_mc = {r.scenario_hash: _episode_totals(r) for r in usable
                 if is_reference(r) and _episode_totals(r) is not None}
    out = []
    for r in records:
        d = r.as_dict()
        h = r.scenario_hash
        t = r.t_total if r.usable else None
        ref = proven.get(h, best.get(h))
        d["crn_diffs"] = None
        eps = _episode_totals(r) if t is not None else None
        if eps is not None and h in greedy_mc and len(eps) == len(greedy_mc[h]):
            d["crn_diffs"] = list(np.array(eps) - np.array(greedy_mc[h]))
        imp = relative_pct(t, greedy.get(h))
        d["improvement_pct"] = None if imp is None else -imp
        d["gap_pct"] = relative_pct(t, ref)
        d["reference"] = "optimum" if h in proven else "best known"
        lb = r.lower_bound if r.lower_bound is not None else (
            r.stats.get("lower_bound") if isinstance(r.stats, dict) else None)
        d["lb_gap_pct"] = relative_pct(t, lb)
        c = clair.get(h)
        d["regret"] = _regret(t, c)
        d["regrets"] = [_regret(e, c) for e in eps] if eps is not None and c is not None else None  # per episode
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


def summarise(records: Sequence[Record]) -> list[dict]:
    """Per (scenario, planner, budget): runs, refusals, failures, mean t_total with its 95% CI,
    min/max, mean improvement over greedy (%), mean gap to the optimum / best known (%), mean
    planning seconds, and how many plans were proven optimal; the paired (CRN) difference to
    greedy (under observe: frontier) per episode with its CI, and under observe: the mean regret
    with its CI over episodes. Every figure is over the valid runs only (``valid`` of ``runs``)."""
    rows = []
    enriched = enrich(records)
    groups: dict[tuple, list[dict]] = {}
    for d in enriched:
        groups.setdefault((d["scenario"], d["planner"], d["budget_label"]), []).append(d)
    for (scen, name, blabel), ds in groups.items():
        ok = [d for d in ds if d["valid"] and d["t_total"] is not None]
        t = np.array([d["t_total"] for d in ok])
        imp = np.array([d["improvement_pct"] for d in ok if d["improvement_pct"] is not None])
        gap = np.array([d["gap_pct"] for d in ok if d["gap_pct"] is not None])
        lbg = np.array([d["lb_gap_pct"] for d in ok if d["lb_gap_pct"] is not None])
        diffs = np.array([x for d in ok if d.get("crn_diffs") for x in d["crn_diffs"]])
        reg = np.array([d["regret"] for d in ok if d["regret"] is not None])
        reg_eps = np.array([x for d in ok if d.get("regrets") for x in d["regrets"] if x is not None])
        mc_t = np.array([x for d in ok if "mc" in d["stats"] for x in d["stats"]["mc"]["t_totals"]])
        n_refused = sum(d["refused"] is not None for d in ds)
        rows.append(dict(
            scenario=scen, planner=name, budget_label=blabel, runs=len(ds), valid=len(ok), refused=n_refused,
            failed=len(ds) - len(ok) - n_refused,
            mean=float(t.mean()) if len(t) else None,
            ci95=(ci95(mc_t) if len(mc_t) else ci95(t)) if len(t) else None,
            crn_diff=float(diffs.mean()) if len(diffs) else None, crn_ci95=ci95(diffs) if len(diffs) else None,
            mc_episodes=len(mc_t),
            min=float(t.min()) if len(t) else None, max=float(t.max()) if len(t) else None,
            improvement_pct=float(imp.mean()) if len(imp) else None,
            gap_pct=float(gap.mean()) if len(gap) else None,
            lb_gap_pct=float(lbg.max()) if len(lbg) else None,
            bound_method=", ".join(sorted({short_method(d.get("bound_method")) for d in ok
                                           if d.get("bound_method")})) or None,
            reference="optimum" if ds and all(d["reference"] == "optimum" for d in ds) else "best known",
            plan_s=float(np.mean([d["plan_s"] for d in (ok or ds)])),
            optimal=sum(bool(d["optimal"]) for d in ok),
            regret=float(reg.mean()) if len(reg) else None,
            regret_ci95=ci95(reg_eps) if len(reg_eps) else None,
        ))
    _add_po_bound(rows, records)
    return rows


def po_bound(records: Sequence[Record]) -> tuple[Optional[float], Optional[str]]:
    """(bound, method) on the expected t_total of any policy over a study's layouts (one
    scenario's records under observe:): the larger of the mean sweep bound
    (tidyplan.model.po_bound) and the mean certified clairvoyant bound (the proven clairvoyant
    optimum, or ordering's certified bound), each over the instances; None without records."""
    sweep: dict[str, float] = {}
    clair: dict[str, Optional[float]] = {}
    for r in records:
        if r.sweep_bound is None:
            continue
        h = r.scenario_hash
        sweep[h] = r.sweep_bound
        po = r.stats.get("po", {}) if isinstance(r.stats, dict) else {}
        lb = r.clairvoyant if r.clairvoyant_optimal else po.get("clairvoyant_lb")
        if lb is not None:
            clair[h] = max(clair.get(h) or 0.0, float(lb))
        else:
            clair.setdefault(h, None)
    if not sweep:
        return None, None
    s_mean = float(np.mean(list(sweep.values())))
    if all(clair.get(h) is not None for h in sweep):
        c_mean = float(np.mean([clair[h] for h in sweep]))
        if c_mean > s_mean:
            return c_mean, "clairvoyant"
    return s_mean, "sweep"


def _add_po_bound(rows: list[dict], records: Sequence[Record]) -> None:
    """Per observe: row: ``po_bound`` (its scenario's), ``po_bound_method``, ``bound_gap`` (mean
    t_total / po_bound - 1) and ``gap_closed``: the share of frontier's gap to the bound that the
    planner closes, ``(frontier - t_total) / (frontier - po_bound)`` (1: at the bound; 0: frontier)."""
    by_scen: dict[str, list] = {}
    for r in records:
        if r.usable:
            by_scen.setdefault(r.scenario, []).append(r)
    for row in rows:
        row.update(po_bound=None, po_bound_method=None, bound_gap=None, gap_closed=None)
        rs = by_scen.get(row["scenario"], [])
        bound, how = po_bound(rs)
        if bound is None or row["mean"] is None:
            continue
        row.update(po_bound=bound, po_bound_method=how, bound_gap=row["mean"] / bound - 1.0 if bound > 0 else None)
        ref = [x for x in rows if x["scenario"] == row["scenario"] and x["planner"] == PO_REFERENCE
               and x["budget_label"] == "default" and x["mean"] is not None]
        if ref and ref[0]["valid"] == row["valid"] and ref[0]["mean"] - bound > 1e-9:
            row["gap_closed"] = (ref[0]["mean"] - row["mean"]) / (ref[0]["mean"] - bound)
