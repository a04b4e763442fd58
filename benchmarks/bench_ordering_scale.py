"""``ordering`` against greedy on bench_scale's floors, at given budgets (issue 20, item 3).

    python benchmarks/bench_ordering_scale.py 400/1000 2 10            # this checkout
    python benchmarks/bench_ordering_scale.py 400/1000 2 10 --tree DIR  # another checkout (before)

One JSON line per budget: greedy's t_total and plan seconds, ordering's replayed t_total (and
whether it equals ``stats["t_total"]``), vs greedy %, wall and CPU seconds, LNS iterations, the
model searched, how the plan was made, the exact evaluation's seconds, greedy's floor
(``stats["greedy_floor"]``), the 1-minute load average and the budget's cuts. The kernels are
warmed up first (compiling is not planning). The floor is ``bench_scale.floor_data``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("floor", help="SIZE/OBJECTS[/CELL_M], as bench_scale.py --floors")
    ap.add_argument("budgets", nargs="+", type=float, help="seconds budgets of ordering")
    ap.add_argument("--tree", default=str(ROOT), help="the tidyplan checkout to import (default: this one)")
    args = ap.parse_args()
    sys.path.insert(0, args.tree)
    sys.path.insert(0, str(Path(args.tree) / "benchmarks"))
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import tidyplan as tp
    from bench_scale import floor_data
    from tidyplan.study.warmup import warm_up

    warm_up(["greedy", "ordering"])
    spec = args.floor
    (sc,) = tp.scenario_instances(tp.parse_scenario(floor_data(spec), f"<{spec}>"), path=f"<{spec}>")
    world = tp.World.from_scenario(sc)
    t = time.perf_counter()
    greedy = tp.make_planner("greedy").plan(tp.CleanupMDP(world))
    greedy_s = time.perf_counter() - t
    g = tp.simulate(world, greedy.actions).t_total
    for secs in args.budgets:
        load = os.getloadavg()[0]
        t, c = time.perf_counter(), time.process_time()
        plan = tp.make_planner("ordering").plan(tp.CleanupMDP(world), tp.Budget(seconds=secs))
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        r = tp.simulate(world, plan.actions).t_total
        st = plan.stats
        print(json.dumps({
            "tidyplan": tp.__file__, "floor": spec, "budget_s": secs, "greedy": round(g, 2), "greedy_s": round(greedy_s, 2),
            "t_total": round(r, 2), "equals_stats": abs(r - st["t_total"]) <= 1e-6, "vs_greedy_%": round(100 * (r - g) / g, 3),
            "wall_s": round(wall, 2), "cpu_s": round(cpu, 2), "iterations": st.get("iterations"), "model": st.get("model"),
            "plan": st.get("plan"), "exact_eval_s": st.get("exact_eval_s"), "greedy_floor": st.get("greedy_floor"),
            "load1": round(load, 1), "cut": st["budget"].get("cut")}), flush=True)


if __name__ == "__main__":
    main()
