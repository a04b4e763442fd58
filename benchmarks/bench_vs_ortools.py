"""ordering and lkh at 2 s against OR-Tools given 30 s, on four large random floors.

Run:  python benchmarks/bench_vs_ortools.py     (about 2.5 min; needs pip install ".[ortools,lkh]")
The JIT is warmed up first (compiling is not planning); every figure is a replay.
"""
import sys, time
sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
import tidyplan as tp
from _instances import random_instances
from tidyplan.planners.base import Budget
from tidyplan.study.warmup import warm_up

warm_up(["ordering"])
rows = []
for size, n, furn in [(50, 15, True), (100, 40, True), (200, 100, False), (200, 150, True)]:
    sc = random_instances(size, n, n // 2, seed=0, episodes=1, furniture=furn)[0]
    w = tp.World.from_scenario(sc)
    out = {}
    for name, b in [("greedy", None), ("ordering", Budget(seconds=2)), ("lkh", Budget(seconds=2)),
                    ("ortools", Budget(seconds=30))]:
        t0 = time.perf_counter()
        try:
            plan = tp.make_planner(name).plan(tp.CleanupMDP(w), b)
        except tp.TidyplanError as exc:  # an optional solver not installed
            print(f"# {name}: {exc}")
            out[name] = (float("nan"), 0.0)
            continue
        out[name] = (tp.simulate(w, plan.actions).t_total, time.perf_counter() - t0)
    g = out["greedy"][0]
    print(f"{size}x{size}/{n} furniture={furn}: greedy {g:.1f}; "
          + "; ".join(f"{k}({'30' if k == 'ortools' else '2'} s) {out[k][0]:.1f} ({100*(g-out[k][0])/g:.2f}% better, "
                      f"{out[k][1]:.1f} s)" for k in ("ordering", "lkh", "ortools")), flush=True)
