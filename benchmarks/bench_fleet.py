"""Benchmark of the fleet planners on scenarios/fleet.yaml-class floors (issue 21's target tables).

The floor of scenarios/fleet.yaml (a furnished 100x100 home, 60 objects, 20 of them tossed), its
``random.seed`` replaced by each seed, with k robots (1, 2, 4, 8) and baskets of c (1, 3):
makespan of ``greedy`` (the fleet baseline), ``ordering``, ``ortools`` and ``pyvrp`` at the budget
(10 s), each judged by the fleet judge; the fleet bound and each plan's certified gap; under
``collisions: avoid`` and ``ignore`` (k = 1 runs once: nothing to collide with); the seconds each
planner used against the budget. Tables: per class the makespans and certified gaps (ignore),
avoid vs ignore, makespan(k) beside the bound's curve, and the budget used.

    python benchmarks/bench_fleet.py                      # 1 seed, both modes (tens of minutes: avoid is slow)
    python benchmarks/bench_fleet.py --modes ignore --json /tmp/fleet.json
    python benchmarks/bench_fleet.py --seeds 3 --ks 2,4,8 --capacities 1,3

The fleet greedy and a tiny run of every planner go first (numba's kernels loaded, OR-Tools and
PyVRP imported), so no timed run pays for them. The machine is shared: the script prints the load.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import tidyplan as tp
from tidyplan.budget import grace_seconds
from tidyplan.fleet.baseline import fleet_baseline
from tidyplan.fleet.bound import fleet_lower_bound
from tidyplan.fleet.judge import judge

ROOT = Path(__file__).resolve().parents[1]
FLEET = ROOT / "scenarios" / "fleet.yaml"
PLANNERS = ("greedy", "ordering", "ortools", "pyvrp")


def fleet_world(k: int, c: int, collisions: str, seed: int) -> tp.FleetWorld:
    """fleet.yaml's floor with k robots, baskets of c, the collision mode and the instance seed."""
    text = FLEET.read_text()
    for old, new in (("robots: 3", f"robots: {k}"), ("capacity: 3", f"capacity: {c}"),
                     ("collisions: avoid", f"collisions: {collisions}"), ("seed: 1,", f"seed: {seed},")):
        assert old in text, old
        text = text.replace(old, new)
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f"bench_fleet_{os.getpid()}.yaml"
    tmp.write_text(text)
    try:
        (sc,) = tp.load_instances(tmp)
    finally:
        tmp.unlink()
    return tp.FleetWorld.from_scenario(sc)


def run_one(name: str, fw: tp.FleetWorld, seconds: float) -> dict:
    """One planner on one floor: the judged makespan and t_sum, wall and CPU seconds, or the failure."""
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        if name == "greedy":
            plan = fleet_baseline(fw)
        else:
            plan, _ = tp.make_planner(name).plan_fleet(fw, tp.Budget(seconds=seconds))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        res = judge(fw, plan)
        return {"makespan": res.makespan, "t_sum": res.t_sum, "used_s": wall, "cpu_s": cpu}
    except Exception as exc:  # noqa: BLE001 - one failed run is a row, never the end of the study
        return {"failure": f"{type(exc).__name__}: {exc}"[:200], "used_s": time.perf_counter() - t0}


def warm_up(planners) -> None:
    fw = tp.FleetWorld.from_scenario(tp.load_instances(ROOT / "scenarios" / "fleet-small.yaml")[0])
    for name in planners:
        run_one(name, fw, 0.3)


def fmt(v, spec=".1f") -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def table(title: str, head: list[str], rows: list[list[str]]) -> str:
    out = [f"\n{title}", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def mean(xs):
    xs = [x for x in xs if x is not None]
    return sum(xs) / len(xs) if xs else None


def report(rows: list[dict], planners, ks, caps, budget: float) -> str:
    def cell(k, c, mode, p, field):
        return mean([r[field] for r in rows if (r["k"], r["c"], r["mode"], r["planner"]) == (k, c, mode, p)
                     and field in r])

    def bound(k, c, mode):
        return mean([r["bound"] for r in rows if (r["k"], r["c"], r["mode"]) == (k, c, mode)])

    out = []
    body = []
    for c in caps:
        for k in ks:
            mode = "ignore"
            b = bound(k, c, mode)
            vals = [cell(k, c, mode, p, "makespan") for p in planners]
            gaps = [None if v is None or b is None else (v - b) / v for v in vals]
            body.append([f"k={k}, c={c}"] + [fmt(v) for v in vals] + [fmt(b)]
                        + [fmt(None if g is None else 100 * g) for g in gaps])
    out.append(table(f"makespan (s) under collisions: ignore, mean over seeds, {budget:g} s budget; the fleet bound; "
                     "certified gap (%) = (makespan - bound) / makespan",
                     ["class", *planners, "bound", *[f"gap {p}" for p in planners]], body))
    body = []
    for c in caps:
        for k in ks:
            if k == 1:
                continue
            row = [f"k={k}, c={c}"]
            for p in planners:
                a, i = cell(k, c, "avoid", p, "makespan"), cell(k, c, "ignore", p, "makespan")
                row.append(f"{fmt(a)} / {fmt(i)} ({fmt(None if a is None or i is None else 100 * (a - i) / i, '+.1f')}%)")
            body.append(row)
    out.append(table("avoid / ignore makespan (s) and the excess of avoid", ["class", *planners], body))
    body = []
    for c in caps:
        base = {p: cell(ks[0], c, "ignore", p, "makespan") for p in planners}
        for k in ks:
            b = bound(k, c, "ignore")
            row = [f"k={k}, c={c}", fmt(b)]
            for p in planners:
                v = cell(k, c, "ignore", p, "makespan")
                sp = None if v is None or base[p] is None else base[p] / v
                row.append(f"{fmt(v)} (x{fmt(sp, '.2f')})")
            body.append(row)
    out.append(table(f"makespan(k) (s) under ignore and the speed-up over k={ks[0]}, beside the bound's curve",
                     ["class", "bound", *planners], body))
    body = []
    for p in planners:
        if p == "greedy":
            continue
        used = [r["used_s"] for r in rows if r["planner"] == p and "used_s" in r]
        over = [u for u in used if u > budget + grace_seconds(budget)]
        body.append([p, fmt(budget, "g"), fmt(mean(used), ".2f"), fmt(max(used) if used else None, ".2f"),
                     f"{len(over)}/{len(used)}"])
    out.append(table("budget: requested vs used (wall s, the path layer included)",
                     ["planner", "requested", "mean used", "max used", "over s + grace"], body))
    fails = [r for r in rows if "failure" in r]
    if fails:
        out.append("\nfailed runs:\n" + "\n".join(f"  k={r['k']} c={r['c']} {r['mode']} seed {r['seed']} {r['planner']}: "
                                                 f"{r['failure']}" for r in fails))
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=1, help="instances per class (seeds 1..N; default 1)")
    ap.add_argument("--ks", default="1,2,4,8", help="robot counts (default 1,2,4,8)")
    ap.add_argument("--capacities", default="1,3", help="basket sizes (default 1,3)")
    ap.add_argument("--modes", default="ignore,avoid", help="collision modes (default ignore,avoid)")
    ap.add_argument("--planners", default=",".join(PLANNERS), help=f"default {','.join(PLANNERS)}")
    ap.add_argument("--budget", type=float, default=10.0, help="seconds per planner (default 10)")
    ap.add_argument("--json", type=Path, help="write every row here (rewritten after each run)")
    args = ap.parse_args(argv)
    ks = [int(v) for v in args.ks.split(",")]
    caps = [int(v) for v in args.capacities.split(",")]
    modes = args.modes.split(",")
    planners = args.planners.split(",")
    print(f"load before: {os.getloadavg()}", flush=True)
    warm_up(planners)
    rows: list[dict] = []
    for seed in range(1, args.seeds + 1):
        for c in caps:
            for k in ks:
                for mode in modes:
                    if k == 1 and mode == "avoid" and "ignore" in modes:
                        continue  # one robot: the same plan
                    fw = fleet_world(k, c, mode, seed)
                    b = fleet_lower_bound(fw).makespan
                    for p in planners:
                        r = {"k": k, "c": c, "mode": mode, "seed": seed, "planner": p, "bound": b,
                             "budget_s": args.budget, **run_one(p, fw, args.budget)}
                        rows.append(r)
                        print(json.dumps(r), flush=True)
                        if args.json:
                            args.json.write_text(json.dumps(rows, indent=1))
    if 1 in ks and "ignore" in modes:  # k = 1: avoid is ignore
        rows += [dict(r, mode="avoid") for r in rows if r["k"] == 1 and r["mode"] == "ignore"]
    print(report(rows, planners, ks, caps, args.budget))
    print(f"\nload after: {os.getloadavg()}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
