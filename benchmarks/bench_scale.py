"""Planners at scale (issue 20): quality, bound, seconds, memory and budgets on large random floors.

One row per (floor, planner, seed). Each row runs in a fresh child process, so its peak RSS is that
run alone; the child first warms up (compiles or loads the numba kernels: never timed), then draws
the floor with the project's ``random:`` machinery (three wall segments, four receptacles drawn at
random, half the objects tossed), plans, and replays the plan with the simulator (the t_total
shown is the replayed one). Rows of several seeds are summarised per (floor, planner): means,
except ``over s``, the worst of the seeds.

Quality table: ``t_total`` (replayed, s), ``vs greedy`` (mean of t_total / greedy's - 1 on the
same floors, %: negative is better), ``gap`` (certified gap from the planner's
``stats["lower_bound"]`` against the replayed t_total, %; ``-`` where it has no bound), ``model``
(the static model it searched: ``ports`` or ``octile``; peers add the solver's model, ``ports`` or
``jobs``, after a slash). Each row's JSON (``--json``) also has ``plan``, the planner's
``stats["plan"]``: ``quick legs (first plan)`` where the first plan stayed the plan, ``quick legs``
or ``exact`` for the searched order, ``greedy``; and its ``cuts``.

Cost table: ``plan s`` / ``cpu s`` (the planner's wall and CPU seconds after warm-up; CPU is the
fairer figure on a shared machine), ``budget`` (requested seconds), ``over s`` (worst over the seeds
of plan seconds minus the budget; the contract allows ``max(0.05 s, 5%)``, ``!`` marks a breach),
``peak MB`` (the child's peak RSS: warm-up, floor and plan), ``load`` (1-minute load average when
the row started).

Setup table (greedy rows): ``draw s`` (``parse_scenario`` + ``scenario_instances``), ``world s``,
``feas s`` (the feasibility check, run again to show its share), ``replay s``, and ``old s``: the
full-field greedy (one distance field per decision, as before issue 20; ``tests/reference_greedy.py``)
where affordable, and whether its plan is the same, action for action.

    python benchmarks/bench_scale.py                        # every floor, every planner but ordering@60
    python benchmarks/bench_scale.py --long --seeds 3       # + ordering at 60 s; budgets: worst of 3 seeds
    python benchmarks/bench_scale.py --floors 500/500 400/1000 --planners greedy ordering@10
    python benchmarks/bench_scale.py --floors 1000/40/0.05  # SIZE/OBJECTS[/CELL_M]
    python benchmarks/bench_scale.py --old all              # the old greedy on every floor (slow)

Planners plug in through ``PLANNERS`` (a label: registry name and seconds budget).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Optional

ROOT = Path(__file__).resolve().parents[1]

#: (side, objects, cell_m): the four floors of issue 20, then 2x beyond.
FLOORS = ["300/300", "500/500", "400/1000", "1000/40/0.05", "1000/1000/0.05"]
#: Rows per floor, by label: (registry name, seconds budget or None for none).
PLANNERS: dict[str, tuple[str, Optional[float]]] = {
    "greedy": ("greedy", None),
    "ordering@2": ("ordering", 2.0),
    "ordering@10": ("ordering", 10.0),
    "ordering@60": ("ordering", 60.0),
    "lkh@10": ("lkh", 10.0),
    "ortools@10": ("ortools", 10.0),
}
#: Labels run only with ``--long``.
LONG = ("ordering@60",)
#: ``--old auto`` runs the old greedy where objects x cells is at most this (about a minute).
OLD_AFFORDABLE = 2.5e8


def floor_data(spec: str, seed: int = 1) -> dict:
    """The scenario mapping of floor ``SIZE/OBJECTS[/CELL_M]``: three wall segments, four receptacles."""
    parts = spec.split("/")
    size, objects = int(parts[0]), int(parts[1])
    cell_m = float(parts[2]) if len(parts) > 2 else 1.0
    q = size // 4
    walls = [[q, q, 3 * q, q], [q, 2 * q, q, 3 * q], [2 * q, 3 * q, 3 * q, 3 * q]]
    return {"name": f"scale-{size}-{objects}", "grid": {"size": size, "cell_m": cell_m},
            "receptacles": ["drawer", "closet", "recycling_bin", "storage_box"],
            "obstacles": [{"rect": w} for w in walls],
            "random": {"objects": objects, "toss": objects // 2, "seed": seed}}


def _rss_mb() -> float:
    """This process's current resident memory (Linux /proc), MB."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def model_used(stats: dict) -> str:
    """The model a plan was searched on, from its stats: ``ports``/``octile``, a peer's solver
    model after a slash (``ports/jobs``); ``-`` for planners without one (greedy)."""
    m = stats.get("model")
    if m is None:
        return "-"
    solver = stats.get("solver_model")
    return f"{m}/{solver}" if solver else str(m)


def measure(spec: str, label: str, old: bool = False, seed: int = 1, warm: bool = True) -> dict:
    """One row, in this process (a fresh child when run by ``main``)."""
    import tidyplan as tp
    from tidyplan.study.runner import certificate
    from tidyplan.study.warmup import warm_up

    name, seconds = PLANNERS[label]
    if warm:
        warm_up([name])
    t0 = time.perf_counter()
    (sc,) = tp.scenario_instances(tp.parse_scenario(floor_data(spec, seed), f"<{spec}>"), path=f"<{spec}>")
    draw_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    world = tp.World.from_scenario(sc)
    world_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    tp.feasibility_report(world)
    feas_s = time.perf_counter() - t0
    mdp = tp.CleanupMDP(world)
    rss0 = _rss_mb()
    budget = None if seconds is None else tp.Budget(seconds=seconds)
    planner = tp.make_planner(name)
    t0, c0 = time.perf_counter(), time.process_time()
    plan = planner.plan(mdp, budget) if budget is not None else planner.plan(mdp)
    plan_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    t0 = time.perf_counter()
    res = tp.simulate(world, plan.actions)
    replay_s = time.perf_counter() - t0
    stats = plan.stats if isinstance(plan.stats, dict) else {}
    cert = certificate(plan, res.t_total)
    row = dict(floor=spec, planner=label, seed=seed, cells=world.n_cells, objects=world.n_objects, draw_s=draw_s,
               world_s=world_s, feas_s=feas_s, plan_s=plan_s, cpu_s=cpu_s, replay_s=replay_s, budget_s=seconds,
               n_actions=len(plan.actions), t_total=res.t_total, gap=cert.get("certified_gap"),
               model=model_used(stats), plan=stats.get("plan"), cuts=list(stats.get("budget", {}).get("cut", []))[:6],
               rss_mb=rss0, peak_mb=_peak_mb())
    if old:
        sys.path.insert(0, str(ROOT / "tests"))
        from reference_greedy import reference_baseline

        t0 = time.perf_counter()
        actions, _ = reference_baseline(tp.CleanupMDP(world))
        row.update(old_s=time.perf_counter() - t0, same=actions == plan.actions.tolist(), old_peak_mb=_peak_mb())
    return row


def _child(spec: str, label: str, old: bool, seed: int, timeout: float) -> dict:
    argv = [sys.executable, __file__, "--child", json.dumps([spec, label, old, seed])]
    try:
        res = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
        return json.loads(res.stdout.strip().splitlines()[-1])
    except subprocess.TimeoutExpired:
        return dict(floor=spec, planner=label, seed=seed, note=f"killed after {timeout:g} s")
    except (IndexError, json.JSONDecodeError):
        return dict(floor=spec, planner=label, seed=seed, note=(res.stderr or "").strip()[-200:])


def _mean(xs: list) -> Optional[float]:
    xs = [x for x in xs if x is not None]
    return sum(xs) / len(xs) if xs else None


def summarize(rows: list[dict]) -> list[dict]:
    """Per (floor, planner) in first-seen order: means over the seeds' rows, ``vs_greedy`` (mean
    of t_total / greedy's on the same floor and seed - 1), ``over_s`` (worst plan seconds minus
    budget) and ``breach`` (whether any seed broke the contract ``max(0.05 s, 5%)``)."""
    greedy = {(r["floor"], r["seed"]): r["t_total"] for r in rows if r["planner"] == "greedy" and "t_total" in r}
    out: dict[tuple, dict] = {}
    for r in rows:
        key = (r["floor"], r["planner"])
        s = out.setdefault(key, dict(floor=r["floor"], planner=r["planner"], seeds=0, rows=[], notes=[]))
        s["seeds"] += 1
        (s["rows"] if "t_total" in r else s["notes"]).append(r if "t_total" in r else r.get("note", "failed"))
    for s in out.values():
        ok = s.pop("rows")
        for k in ("t_total", "gap", "plan_s", "cpu_s", "peak_mb", "draw_s", "world_s", "feas_s", "replay_s", "old_s"):
            s[k] = _mean([r.get(k) for r in ok])
        s["vs_greedy"] = _mean([r["t_total"] / greedy[r["floor"], r["seed"]] - 1 for r in ok
                                if greedy.get((r["floor"], r["seed"])) and r["planner"] != "greedy"])
        s["same"] = all(r["same"] for r in ok) if ok and all("same" in r for r in ok) else None
        s["models"] = sorted({r["model"] for r in ok})
        s["budget_s"] = ok[0]["budget_s"] if ok else None
        s["load"] = _mean([r.get("load") for r in ok])
        over = [r["plan_s"] - r["budget_s"] for r in ok if r["budget_s"] is not None]
        s["over_s"] = max(over) if over else None
        s["breach"] = any(r["plan_s"] > r["budget_s"] + max(0.05, 0.05 * r["budget_s"])
                          for r in ok if r["budget_s"] is not None)
    return list(out.values())


def _f(x: Optional[float], fmt: str, width: int) -> str:
    return f"{'-':>{width}}" if x is None else f"{x:{width}{fmt}}"


def tables(summary: list[dict]) -> str:
    """The quality, cost and setup tables (each at most 80 columns)."""
    lines = [f"{'floor':<15}{'planner':<12}{'seeds':>5}{'t_total s':>11}{'vs greedy':>10}{'gap':>8}  {'model':<12}"]
    for s in summary:
        if s["t_total"] is None:
            lines.append(f"{s['floor']:<15}{s['planner']:<12}{s['seeds']:>5}  {'; '.join(s['notes'])[:46]}")
            continue
        vs = "-" if s["vs_greedy"] is None else f"{100 * s['vs_greedy']:+.2f}%"
        gap = "-" if s["gap"] is None else f"{100 * s['gap']:.2f}%"
        lines.append(f"{s['floor']:<15}{s['planner']:<12}{s['seeds']:>5}{s['t_total']:11.1f}{vs:>10}{gap:>8}  "
                     f"{','.join(s['models'])[:12]:<12}")
    lines += ["", f"{'floor':<15}{'planner':<12}{'plan s':>8}{'cpu s':>8}{'budget':>8}{'over s':>9}{'peak MB':>9}"
                  f"{'load':>6}"]
    for s in summary:
        if s["t_total"] is None:
            continue
        over = "-" if s["over_s"] is None else f"{s['over_s']:+.2f}" + ("!" if s["breach"] else " ")
        lines.append(f"{s['floor']:<15}{s['planner']:<12}{s['plan_s']:8.2f}{s['cpu_s']:8.2f}"
                     f"{_f(s['budget_s'], 'g', 8)}{over:>9}{s['peak_mb']:9.0f}{_f(s['load'], '.1f', 6)}")
    greedy = [s for s in summary if s["planner"] == "greedy" and s["t_total"] is not None]
    if greedy:
        lines += ["", f"{'floor':<15}{'draw s':>8}{'world s':>8}{'feas s':>8}{'replay s':>9}{'old s':>8}{'same':>6}"]
        for s in greedy:
            same = "-" if s["same"] is None else str(s["same"])
            lines.append(f"{s['floor']:<15}{s['draw_s']:8.2f}{s['world_s']:8.3f}{s['feas_s']:8.2f}"
                         f"{s['replay_s']:9.3f}{_f(s['old_s'], '.1f', 8)}{same:>6}")
    return "\n".join(lines)


def _cells_objects(spec: str) -> float:
    parts = spec.split("/")
    return int(parts[0]) ** 2 * int(parts[1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--floors", nargs="*", default=FLOORS, help="SIZE/OBJECTS[/CELL_M] (default: %(default)s)")
    ap.add_argument("--planners", nargs="*", default=None, choices=list(PLANNERS),
                    help="rows per floor (default: all but ordering@60, which --long adds)")
    ap.add_argument("--long", action="store_true", help="add ordering at 60 s (minutes per floor)")
    ap.add_argument("--seeds", type=int, default=1, help="floors per size, seeds 1..N (default 1; budgets: use 3)")
    ap.add_argument("--old", choices=("auto", "all", "none"), default="auto",
                    help=f"run the full-field greedy too: where objects x cells <= {OLD_AFFORDABLE:g} (auto), everywhere, nowhere")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per row (default %(default)s)")
    ap.add_argument("--json", metavar="FILE", default=None, help="also write every row as JSON lines here")
    args = ap.parse_args(argv)
    labels = args.planners or [p for p in PLANNERS if p not in LONG or args.long]
    if args.seeds < 1:
        ap.error("--seeds must be at least 1")
    rows = []
    for spec in args.floors:
        for label in labels:
            for seed in range(1, args.seeds + 1):
                old = label == "greedy" and (args.old == "all" or (args.old == "auto" and _cells_objects(spec) <= OLD_AFFORDABLE))
                load = os.getloadavg()[0]
                r = _child(spec, label, old, seed, args.timeout)
                r["load"] = load
                rows.append(r)
                print(f"  {spec} {label} seed {seed}: {r}", file=sys.stderr, flush=True)
                if args.json:
                    with open(args.json, "a") as f:
                        f.write(json.dumps(r) + "\n")
    print("\n" + tables(summarize(rows)))
    print(f"\n(floor = side/objects[/cell_m]; {args.seeds} seed(s); {os.cpu_count()} cores; "
          f"python {sys.version.split()[0]})")
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--child":
        spec, label, old, seed = json.loads(sys.argv[2])
        print(json.dumps(measure(spec, label, old, seed)))
    else:
        sys.exit(main())
