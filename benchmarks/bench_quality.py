"""The best plan a budget buys on the largest floors: ordering (2 s) against LKH-3 and OR-Tools.

Floors (3 seeds each): random 100x100/60, 150x150/80 with furniture, 200x200/100 with furniture,
200x200/150. Per instance: ``ordering`` at its default 2 s, ``lkh`` (LKH-3 via elkai) at 2 s and
long, ``ortools`` at 30 s, a long ``ordering`` run with another seed, and the best known = the
best of all of them (never ordering's short run alone: the long LKH-3, OR-Tools and long-search
runs are independent methods). Every figure is the simulator's replay of the returned plan, i.e.
an exact evaluation of its order. The JIT is warmed up before anything is timed.

    python benchmarks/bench_quality.py            # full: about 10 minutes
    python benchmarks/bench_quality.py --loaded   # with a CPU-bound process beside it (2 cores)
    python benchmarks/bench_quality.py --quick    # 1 seed, short long-runs: about 2 minutes

The machine's load (``os.getloadavg()``) is printed before and after: other processes change the
2 s figures (the budget is wall time), not the long ones much. ``model`` is the model ordering
searched: ``p12`` the static port model with k_near 12 (smaller when the budget forced it), ``o``
octile distances.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

import tidyplan as tp  # noqa: E402
from bench_ordering import instance  # noqa: E402
from tidyplan.study.warmup import warm_up  # noqa: E402

FLOORS = [(100, 60, False), (150, 80, True), (200, 100, True), (200, 150, False)]


def _run(world, name: str, seconds: float, **params) -> tuple[float, float, dict]:
    """(replayed t_total, wall seconds, stats) of one planner run."""
    mdp = tp.CleanupMDP(world)
    t0 = time.perf_counter()
    plan = tp.make_planner(name, **params).plan(mdp, tp.Budget(seconds=seconds))
    wall = time.perf_counter() - t0
    res = tp.simulate(world, plan.actions)
    assert res.valid, f"{name}: invalid plan"
    return res.t_total, wall, plan.stats


def _load() -> str:
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f} on {os.cpu_count()} CPUs"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="1 seed, long runs 3 s, OR-Tools 5 s")
    ap.add_argument("--loaded", action="store_true", help="run a CPU-bound process beside the benchmark")
    ap.add_argument("--seeds", type=int, default=None, help="instances per floor (default 3, quick 1)")
    ap.add_argument("--budget", type=float, default=2.0, help="seconds of the short runs (default 2)")
    ap.add_argument("--long-s", type=float, default=None, help="seconds of the long LKH-3 and ordering runs (8; quick 3)")
    ap.add_argument("--ortools-s", type=float, default=None, help="OR-Tools seconds (30; quick 5; 0 = skip)")
    a = ap.parse_args(argv)
    seeds = a.seeds if a.seeds is not None else (1 if a.quick else 3)
    long_s = a.long_s if a.long_s is not None else (3.0 if a.quick else 8.0)
    ort_s = a.ortools_s if a.ortools_s is not None else (5.0 if a.quick else 30.0)
    try:
        import elkai  # noqa: F401
        have_lkh = True
    except ImportError:
        have_lkh = False
    try:
        import ortools  # noqa: F401
    except ImportError:
        ort_s = 0.0
    w_s = warm_up(["ordering"])
    print(f"# bench_quality: budget {a.budget:g} s, long runs {long_s:g} s, OR-Tools {ort_s:g} s, {seeds} seed(s); "
          f"JIT warm-up {w_s:.1f} s; lkh {'yes' if have_lkh else 'NOT INSTALLED'}")
    print(f"# before: {_load()}")
    hog = None
    if a.loaded:
        hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        time.sleep(1.0)
        print(f"# --loaded: a CPU-bound process (pid {hog.pid}) runs beside the benchmark")
    nan = float("nan")
    hdr = (f"{'floor':<16}{'seed':>4}{'best':>10} | {'ord 2s':>7}{'wall':>6}{'iters':>6}{'model':>6} | {'lkh 2s':>7}{'wall':>6}"
           f" | {'lkh long':>8} | {'ortools':>7} | {'ord long':>8}   (gaps to best, %)")
    print(hdr)
    rows = []
    try:
        for size, n, furn in FLOORS:
            for seed in range(seeds):
                world = tp.World.from_scenario(instance(size, n, furn, seed))
                r = {"floor": f"{size}x{size}/{n}{'/f' if furn else ''}", "seed": seed}
                r["ord"], r["ord_wall"], st = _run(world, "ordering", a.budget)
                r["iters"] = st.get("iterations", 0)
                r["model"] = st.get("model", "-")[0] + ("" if st.get("model") != "ports" else str(st.get("k_near", "")))
                r["lkh"] = r["lkh_wall"] = r["lkh_long"] = nan
                if have_lkh:
                    r["lkh"], r["lkh_wall"], _ = _run(world, "lkh", a.budget)
                    r["lkh_long"], _, _ = _run(world, "lkh", long_s, max_runs=1000)
                r["ort"] = _run(world, "ortools", ort_s)[0] if ort_s > 0 else nan
                r["ord_long"], _, _ = _run(world, "ordering", long_s, seed=1)
                r["best"] = float(np.nanmin([r["ord"], r["lkh"], r["lkh_long"], r["ort"], r["ord_long"]]))
                rows.append(r)

                def g(k):
                    return 100 * (r[k] / r["best"] - 1)

                print(f"{r['floor']:<16}{seed:>4}{r['best']:>10.1f} | {g('ord'):>7.3f}{r['ord_wall']:>6.2f}{r['iters']:>6}{r['model']:>6}"
                      f" | {g('lkh'):>7.3f}{r['lkh_wall']:>6.2f} | {g('lkh_long'):>8.3f} | {g('ort'):>7.3f}"
                      f" | {g('ord_long'):>8.3f}", flush=True)
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
    gaps = np.array([100 * (r["ord"] / r["best"] - 1) for r in rows])
    vs_lkh = [r["ord"] <= r["lkh"] + 1e-6 for r in rows if r["lkh"] == r["lkh"]]
    print(f"# ordering@{a.budget:g}s vs best known: mean {gaps.mean():.3f}%, worst {gaps.max():.3f}%, "
          f"within 0.5% on {int((gaps <= 0.5).sum())}/{len(gaps)}; no worse than lkh@{a.budget:g}s on "
          f"{sum(vs_lkh)}/{len(vs_lkh)}; wall max ordering {max(r['ord_wall'] for r in rows):.2f} s, "
          f"lkh {np.nanmax([r['lkh_wall'] for r in rows]):.2f} s")
    print(f"# after: {_load()}")


if __name__ == "__main__":
    main()
