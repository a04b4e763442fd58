"""Runs per second of a 200-run study through each executor, and what warm-up does to ``plan_s``.

Run:  python benchmarks/bench_executors.py [--runs 200]
The study is 200 greedy runs on random 100x100 floors with walls and 40 objects (the same tasks for every
executor); it prints runs/s, the speed-up over one local worker, the mean and largest ``plan_s``, and
checks that every executor produced the same records. Every executor warms up (compiles or loads
the numba kernels) in each of its processes before its first timed run, so ``plan_s`` is planning
alone; the wall seconds include starting the workers and their warm-up. The rows "no warm-up" run
the same pool with a warm-up hook that does nothing, as before issue 9: the first run in each
worker then pays the kernel loading inside its ``plan_s``.
"""

from __future__ import annotations

import argparse
import os
import time

from rich.console import Console
from rich.table import Table

from tidyplan.study.executors import DaskExecutor, LocalExecutor
from tidyplan.model.scenario import parse_scenario
from tidyplan.study.suite import prepare_study, run_study


def study(runs: int):
    sf = parse_scenario({"name": "bench-exec", "grid": {"size": 100}, "receptacles": ["drawer", "closet", "bin"],
                         "obstacles": [{"rect": [10, 10, 80, 11]}, {"rect": [40, 30, 41, 90]}],
                         "random": {"objects": 40, "toss": 20, "seed": 0, "episodes": runs}, "planners": ["greedy"]})
    return prepare_study("<bench>", scenarios=[sf])


def key(records):
    return sorted((r.scenario_hash, r.planner, round(r.t_total, 9)) for r in records)


def no_warm_up(names):
    """The old behaviour: nothing is compiled before the first timed run."""
    return 0.0


def timed(make, st):
    t0 = time.perf_counter()
    recs = run_study(st, make())
    return recs, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=200)
    args = ap.parse_args()
    st = study(args.runs)
    rows, ref = [], None
    cases = [("local, 1 worker", lambda: LocalExecutor(1)),
             ("local, 2 workers", lambda: LocalExecutor(2)),
             ("local, 2 workers, no warm-up", lambda: LocalExecutor(2, warm_up=no_warm_up)),
             ("dask LocalCluster, 2 workers", None)]
    for label, make in cases:
        if make is None:
            from distributed import Client, LocalCluster

            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
                    Client(cl) as client:
                recs, dt = timed(lambda: DaskExecutor(client), st)
        else:
            recs, dt = timed(make, st)
        ref = ref or key(recs)
        plan_s = [r.plan_s for r in recs]
        rows.append((label, dt, len(recs), key(recs) == ref, sum(plan_s) / len(plan_s), max(plan_s)))
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    title = f"{args.runs}-run study (greedy, 100x100, 40 objects) on this machine"
    if load:
        title += f"; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores"
    table = Table(title=title)
    for c in ("executor", "seconds", "runs/s", "speed-up", "mean plan_s", "max plan_s", "same records"):
        table.add_column(c, justify="right")
    base = rows[0][1]
    for label, dt, n, same, mean_p, max_p in rows:
        table.add_row(label, f"{dt:.2f}", f"{n / dt:.1f}", f"{base / dt:.2f}x", f"{1000 * mean_p:.1f} ms",
                      f"{1000 * max_p:.1f} ms", "yes" if same else "NO")
    Console(width=140).print(table)


if __name__ == "__main__":
    main()
