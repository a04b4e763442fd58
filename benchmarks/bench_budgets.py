"""Do the anytime planners keep their seconds budget? Requested vs used wall seconds on six floor classes.

For each anytime planner that resolves (``ordering``, ``mcts``, ``rtdp``, ``ortools``, ``lkh``; a
missing one is skipped), each budget and each floor class, the worst wall time of ``plan()`` over
the seeds, timed exactly as the runner times it (a fresh ``CleanupMDP``, ``time.perf_counter``
around ``plan(mdp, budget)``), and whether it is within ``s + grace_seconds(s)``. A refusal
(``PlannerRefusedError``) is shown as such. Kernels are compiled first (``tidyplan.study.warmup``), so
no row pays for compiling.

    python benchmarks/bench_budgets.py                 # 4 budgets x 6 floors x 3 seeds (about 25 min)
    python benchmarks/bench_budgets.py --quick         # 1 seed, budgets 0.05 and 0.5, two floors
    python benchmarks/bench_budgets.py --loaded        # with a CPU-bound process beside it
    python benchmarks/bench_budgets.py --large         # also 1000x1000/20 and 2000x2000/20
    python benchmarks/bench_budgets.py --planners mcts --floors 200x200/150 --budgets 0.05 2
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _instances import random_instances  # noqa: E402

import tidyplan as tp  # noqa: E402
from tidyplan.errors import PlannerRefusedError, TidyplanError, UnknownPlannerError  # noqa: E402
from tidyplan.planners.base import Budget, grace_seconds, resolve_planner  # noqa: E402

PLANNERS = ("ordering", "mcts", "rtdp", "ortools", "lkh")
BUDGETS = (0.05, 0.5, 2.0, 10.0)
#: (label, size, objects, furnished)
FLOORS = (("50x50/15", 50, 15, False), ("100x100/40", 100, 40, False), ("100x100/60", 100, 60, False),
          ("150x150/80 furnished", 150, 80, True), ("200x200/100 furnished", 200, 100, True),
          ("200x200/150", 200, 150, False))
QUICK_FLOORS = ("50x50/15", "200x200/150")
#: --large adds the floors of the budget reports (beyond the contract's 200x200: best plan by the deadline)
LARGE_FLOORS = (("1000x1000/20", 1000, 20, False), ("2000x2000/20", 2000, 20, False))


def available(names) -> list[str]:
    """The planners that resolve and can be built here (an optional library may be missing)."""
    out = []
    for name in names:
        try:
            cls = resolve_planner(name)
            cls()
        except (UnknownPlannerError, ImportError) as exc:
            print(f"skip {name}: {exc}")
            continue
        out.append(name)
    return out


def time_plan(name: str, world, seconds: float) -> tuple[float, str]:
    """(wall seconds of ``plan()``, note) as the runner measures it, with a fresh MDP."""
    planner = tp.make_planner(name)
    mdp = tp.CleanupMDP(world)
    t0 = time.perf_counter()
    try:
        plan = planner.plan(mdp, Budget(seconds=seconds))
    except PlannerRefusedError as exc:
        return time.perf_counter() - t0, f"refused: {str(exc)[:60]}"
    except TidyplanError as exc:  # another planner's failure is a row, not the end of the benchmark
        return time.perf_counter() - t0, f"error: {str(exc)[:60]}"
    used = time.perf_counter() - t0
    res = tp.simulate(world, plan.actions)
    cut = (plan.stats.get("budget") or {}).get("cut") or []
    note = f"t_total {res.t_total:.0f}" + (f"; cut: {cut[0][:50]}" if cut else "")
    return used, note


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 seed, budgets 0.05 and 0.5, two floors")
    ap.add_argument("--loaded", action="store_true", help="run a CPU-bound process beside the benchmark")
    ap.add_argument("--large", action="store_true", help="add 1000x1000/20 and 2000x2000/20")
    ap.add_argument("--seeds", type=int, default=None, help="seeds per floor class (default 3, --quick 1)")
    ap.add_argument("--planners", nargs="*", default=None, help=f"default: {' '.join(PLANNERS)}")
    ap.add_argument("--budgets", nargs="*", type=float, default=None, help="seconds budgets")
    ap.add_argument("--floors", nargs="*", default=None, help="floor class labels, e.g. 200x200/150")
    args = ap.parse_args(argv)
    seeds = args.seeds or (1 if args.quick else 3)
    budgets = args.budgets or ((0.05, 0.5) if args.quick else BUDGETS)
    floors = [f for f in FLOORS + (LARGE_FLOORS if args.large else ()) if (args.floors and any(f[0].startswith(x) for x in args.floors))
              or (not args.floors and (not args.quick or f[0] in QUICK_FLOORS))]
    names = available(args.planners or PLANNERS)
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if args.loaded else None
    try:
        from tidyplan.study.warmup import warm_up

        print(f"warm-up (compiling or loading kernels): {warm_up(names):.1f} s")
        print(f"load average before: {os.getloadavg()}{'  (with a CPU-bound process beside it)' if hog else ''}")
        print(f"{'planner':9s} {'floor':22s} {'budget s':>8s} {'worst s':>8s} {'limit s':>8s}  ok   note (worst seed)")
        bad = errors = 0
        for label, size, objects, furnished in floors:
            worlds = [tp.World.from_scenario(random_instances(size, objects, objects // 2, seed=s,
                                                              furniture=furnished)[0]) for s in range(seeds)]
            for name in names:
                for sec in budgets:
                    runs = [time_plan(name, w, sec) for w in worlds]
                    used, note = max(runs, key=lambda r: r[0])
                    limit = sec + grace_seconds(sec)
                    ok = used <= limit or note.startswith("refused")
                    bad += not ok
                    errors += note.startswith("error")
                    print(f"{name:9s} {label:22s} {sec:8.2f} {used:8.3f} {limit:8.3f}  {'yes' if ok else 'NO '}  {note}",
                          flush=True)
        print(f"load average after: {os.getloadavg()}")
        print(f"{bad} row(s) over the limit, {errors} row(s) with an error")
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
