"""Benchmark of the ordering planner against greedy, long searches and OR-Tools.

Per setting (50x50/15, 100x100/40, 200x200/100, 200x200/150 objects; without and with furniture;
a few seeds): greedy t_total, ordering at its defaults (2 s budget) and its wall time, OR-Tools,
the best known t_total (min over long LNS runs with other seeds, OR-Tools, LKH-3 run long and the
above), the improvement over greedy, the gap to the best known, and the certified lower-bound
gap. The JIT is warmed up first. ``bench_quality.py`` is the focused comparison at 2 s.

    python benchmarks/bench_ordering.py --quick      # about 6 minutes on one core
    python benchmarks/bench_ordering.py              # full: 3 seeds, 3 x 60 s LNS + 30 s OR-Tools each
"""

from __future__ import annotations

import numpy as np

import tidyplan as tp
from tidyplan.model.scenario import parse_scenario
from tidyplan.model.instances import scenario_instances


def furniture(size: int, seed: int, density: float = 0.12) -> list[dict]:
    """Random non-touching rectangles ("furniture") covering about ``density`` of the floor."""
    rng = np.random.default_rng(10_000 + seed)
    taken = np.zeros((size, size), dtype=bool)
    rects: list[dict] = []
    area = 0
    tries = 0
    while area < density * size * size and tries < 20 * size:
        tries += 1
        rw, rh = (int(v) for v in rng.integers(2, max(3, size // 12), size=2))
        x0, y0 = int(rng.integers(1, size - rw - 1)), int(rng.integers(1, size - rh - 1))
        x1, y1 = x0 + rw - 1, y0 + rh - 1
        if taken[max(0, x0 - 2): x1 + 3, max(0, y0 - 2): y1 + 3].any():
            continue  # keep a corridor of at least two cells between pieces
        taken[x0: x1 + 1, y0: y1 + 1] = True
        rects.append({"rect": [x0, y0, x1, y1]})
        area += rw * rh
    return rects


def instance(size: int, n_obj: int, obstacles: bool, seed: int) -> tp.Scenario:
    """One random instance: ``n_obj`` objects (half toss), four receptacles, optional furniture."""
    data = {
        "name": f"{size}x{size}/{n_obj}{'/furniture' if obstacles else ''}",
        "grid": {"size": size},
        "receptacles": ["drawer", "closet", "recycling_bin", "storage_box"],
        "obstacles": furniture(size, seed) if obstacles else [],
        "random": {"objects": n_obj, "toss": n_obj // 2, "seed": seed, "episodes": 1},
    }
    return scenario_instances(parse_scenario(data), path=data["name"])[0]


# ----------------------------------------------------------------------------- the benchmark
SETTINGS = [(50, 15), (100, 40), (200, 100), (200, 150)]


def _t(world, plan) -> float:
    res = tp.simulate(world, plan.actions)  # every figure is a replay, never a planner's estimate
    assert res.valid
    return res.t_total


def run_instance(size: int, n_obj: int, obstacles: bool, seed: int, *, long_s: float, long_seeds: int,
                 ortools_s: float) -> dict:
    """Greedy, ordering at its default budget, long runs and ortools on one instance."""
    import time

    import tidyplan.planners.ordering  # noqa: F401

    sc = instance(size, n_obj, obstacles, seed)
    world = tp.World.from_scenario(sc)
    row = {"setting": f"{size}x{size}/{n_obj}", "furniture": obstacles, "seed": seed}
    row["greedy"] = _t(world, tp.make_planner("greedy").plan(tp.CleanupMDP(world)))
    mdp = tp.CleanupMDP(world)
    t0 = time.perf_counter()
    plan = tp.make_planner("ordering").plan(mdp)  # defaults: default_budget (2 s)
    row["plan_s"] = time.perf_counter() - t0
    row["ordering"] = _t(world, plan)
    row["lower_bound"] = plan.stats.get("lower_bound", float("nan"))
    row["iterations"] = plan.stats.get("iterations", 0)
    longs = []
    for s in range(1, long_seeds + 1):
        p = tp.make_planner("ordering", seed=s).plan(tp.CleanupMDP(world), tp.Budget(seconds=long_s))
        longs.append(_t(world, p))
    row["long_best"] = min(longs) if longs else float("nan")
    row["ortools"] = float("nan")
    if ortools_s > 0:
        try:
            import tidyplan.planners.peers.ortools_planner  # noqa: F401

            p = tp.make_planner("ortools").plan(tp.CleanupMDP(world), tp.Budget(seconds=ortools_s))
            row["ortools"] = _t(world, p)
        except tp.TidyplanError:  # OR-Tools not installed
            pass
    row["lkh"] = float("nan")
    try:
        p = tp.make_planner("lkh", max_runs=1000).plan(tp.CleanupMDP(world), tp.Budget(seconds=long_s))
        row["lkh"] = _t(world, p)
    except tp.TidyplanError:  # elkai not installed
        pass
    # best known: the best of independent methods run long (LKH-3, OR-Tools, searches with other
    # seeds) and the runs above, never ordering's own short run alone
    row["best_known"] = float(np.nanmin([row["ordering"], row["long_best"], row["ortools"], row["lkh"],
                                         row["greedy"]]))
    return row


def main(argv=None) -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="1 seed per setting, 10 s long runs x 2 seeds, ortools 10 s")
    ap.add_argument("--seeds", type=int, default=None, help="instances per setting (default 3, quick 1)")
    ap.add_argument("--long-s", type=float, default=None, help="seconds per long LNS run (default 60, quick 10)")
    ap.add_argument("--long-seeds", type=int, default=None, help="long LNS runs per instance (default 3, quick 2)")
    ap.add_argument("--ortools-s", type=float, default=None, help="OR-Tools seconds (default 30, quick 10; 0 = skip)")
    ap.add_argument("--settings", type=str, default=None, help="e.g. 50x15,100x40 (default: all four)")
    a = ap.parse_args(argv)
    q = a.quick
    seeds = a.seeds if a.seeds is not None else (1 if q else 3)
    long_s = a.long_s if a.long_s is not None else (10.0 if q else 60.0)
    long_seeds = a.long_seeds if a.long_seeds is not None else (2 if q else 3)
    ortools_s = a.ortools_s if a.ortools_s is not None else (10.0 if q else 30.0)
    settings = SETTINGS if a.settings is None else [tuple(int(v) for v in s.split("x")) for s in a.settings.split(",")]
    from tidyplan.study.warmup import warm_up

    warm_up(["ordering"])  # compiling is not planning: nothing below is timed cold
    print(f"# bench_ordering: seeds={seeds} long={long_s:g}s x {long_seeds} ortools={ortools_s:g}s "
          f"({'quick' if q else 'full'} mode); times in seconds of t_total")
    hdr = (f"{'setting':<13}{'furn':>5}{'seed':>5}{'greedy':>11}{'ordering':>11}{'plan_s':>7}{'iters':>7}"
           f"{'ortools':>11}{'best':>11}{'vs greedy':>10}{'gap best':>9}{'gap LB':>8}")
    print(hdr)
    rows = []
    for size, n_obj in settings:
        for obstacles in (False, True):
            for seed in range(seeds):
                r = run_instance(size, n_obj, obstacles, seed, long_s=long_s, long_seeds=long_seeds, ortools_s=ortools_s)
                rows.append(r)
                impr = 100 * (1 - r["ordering"] / r["greedy"])
                gap = 100 * (r["ordering"] / r["best_known"] - 1)
                lbg = 100 * (r["ordering"] - r["lower_bound"]) / r["ordering"]
                print(f"{r['setting']:<13}{'yes' if obstacles else 'no':>5}{seed:>5}{r['greedy']:>11.1f}"
                      f"{r['ordering']:>11.1f}{r['plan_s']:>7.2f}{r['iterations']:>7}{r['ortools']:>11.1f}"
                      f"{r['best_known']:>11.1f}{impr:>9.2f}%{gap:>8.3f}%{lbg:>7.2f}%", flush=True)
    gaps = [100 * (r["ordering"] / r["best_known"] - 1) for r in rows]
    print(f"# ordering@default vs best known: mean gap {np.mean(gaps):.3f}%, worst {max(gaps):.3f}%; "
          f"plan_s max {max(r['plan_s'] for r in rows):.2f}")


if __name__ == "__main__":
    main()
