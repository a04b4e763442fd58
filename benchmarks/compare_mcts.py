"""Same plans, and how fast: mcts on the golden set in a few configurations, run from any checkout.

Run:  PYTHONPATH=$PWD python benchmarks/compare_mcts.py --out a.json [--reps 3] [--iters 10000]
      python benchmarks/compare_mcts.py --diff a.json b.json

Writes, per configuration and golden file, the plan's actions (a hash), the replayed t_total, the
committed job order and the best-of-``reps`` planning seconds; ``--diff`` says whether two runs made
the same orders and t_total (and how many action sequences differ: the layered shortest path may
realise one order by another path of the same time) and compares the total seconds per configuration. Timings are wall clock and inflate on shared cores.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time
from pathlib import Path

import tidyplan as tp
from tidyplan.planners.base import Budget
from tidyplan.planners.mcts.planner import MCTSPlanner

GOLDEN = Path(__file__).resolve().parents[1] / "tests" / "data" / "golden"

CONFIGS = {  # name: (planner parameters, iterations per decision; None = --iters)
    "default": ({}, None),
    "random": ({"rollout": "random", "seed": 3}, 2000),
    "noreuse": ({"reuse_tree": False}, 2000),
    "primitive": ({"mode": "primitive"}, 200),
    "static": ({"model": "static"}, 2000),
    "static-greedy": ({"model": "static", "rollout": "greedy"}, 2000),
    "ordering": ({"rollout": "ordering"}, 1000),
}


def worlds():
    figs = json.loads((GOLDEN / "figures.json").read_text())
    return [(f["file"], tp.World.from_scenario(tp.load_instances(GOLDEN / f["file"])[0])) for f in figs]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--iters", type=int, default=10_000)
    ap.add_argument("--configs", nargs="*", default=list(CONFIGS))
    ap.add_argument("--diff", nargs=2)
    args = ap.parse_args()
    if args.diff:
        a, b = (json.loads(Path(p).read_text()) for p in args.diff)
        same, acts = True, 0
        for cfg in a:
            if cfg not in b:
                continue
            for f in a[cfg]["plans"]:
                pa, pb = a[cfg]["plans"][f], b[cfg]["plans"][f]
                if pa[1:] != pb[1:]:
                    same = False
                    print("DIFFERENT", cfg, f, pa, pb)
                acts += pa[0] != pb[0]
            print(f"{cfg:<14} {a[cfg]['seconds']:8.3f} s  {b[cfg]['seconds']:8.3f} s  "
                  f"ratio {b[cfg]['seconds'] / a[cfg]['seconds']:.3f}")
        print("identical job orders and t_total" if same else "PLANS DIFFER",
              f"({acts} plans whose actions differ: equal-time paths of the same order)" if acts else "(identical actions)")
        return
    ws = worlds()
    out = {}
    for cfg in args.configs:
        params, it = CONFIGS[cfg]
        it = it or args.iters
        for _, w in ws[:1]:  # warm-up (compile / load the cache)
            MCTSPlanner(**params).plan(tp.CleanupMDP(w), Budget(iterations=20))
        plans, best = {}, []
        for rep in range(args.reps):
            tot = 0.0
            for f, w in ws:
                mdp = tp.CleanupMDP(w)
                t0 = time.perf_counter()
                plan = MCTSPlanner(**params).plan(mdp, Budget(iterations=it))
                tot += time.perf_counter() - t0
                h = hashlib.sha1(json.dumps([int(x) for x in plan.actions]).encode()).hexdigest()[:12]
                order = plan.stats.get("order")
                plans[f] = [h, round(float(tp.simulate(w, plan.actions).t_total), 9),
                            None if order is None else [int(j) for j in order]]
            best.append(tot)
        out[cfg] = {"iters": it, "seconds": min(best), "all": best, "plans": plans}
        print(f"{cfg:<14} iters {it:6d}  best {min(best):7.3f} s  all {[round(x, 3) for x in best]}", flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
