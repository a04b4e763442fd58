"""ordering, lkh and ortools side by side on the same floors and seconds, all on the port model.

Floors (seed 0 unless ``--seeds``): 100x100/40, 100x100/60, 150x150/80 furnished, 200x200/100
furnished, 200x200/150 (``_instances.random_instances``, half toss objects). Budgets 0.5, 2 and
10 s. Per cell: t_total replayed by the simulator, % above the best known (the best replayed plan
of every run in the row plus a ``--best-s`` (10 s) ``ordering`` run with another seed and an
``lkh`` run of as many seconds, so a long run of either side counts), wall seconds, and the
certified lower bound the record carries (``stats["lower_bound"]``; "-" when the planner reports
none). ``lkh``/``ortools`` solve the port-level GTSP (``tidyplan.search.gtsp``) by default; the
``solver`` column letter says which model the peer ended on (p ports, j jobs). The JIT is warmed
up before anything is timed.

    python benchmarks/bench_peers.py            # about 5 minutes
    python benchmarks/bench_peers.py --budgets 2 --floors 2
    python benchmarks/bench_peers.py --budgets 2 --seeds 3 --planners ordering --best-json best.json

``--best-json FILE`` keeps each floor's best known there (computed and written where missing, read
where present; a row's own plans still join it), so runs before and after a change share one.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

import tidyplan as tp  # noqa: E402
from _instances import random_instances  # noqa: E402
from tidyplan.study.warmup import warm_up  # noqa: E402

FLOORS = [(100, 40, False), (100, 60, False), (150, 80, True), (200, 100, True), (200, 150, False)]
PLANNERS = ("ordering", "lkh", "ortools")


def _run(world, name: str, seconds: float, **params) -> dict:
    mdp = tp.CleanupMDP(world)
    t0 = time.perf_counter()
    plan = tp.make_planner(name, **params).plan(mdp, tp.Budget(seconds=seconds))
    wall = time.perf_counter() - t0
    res = tp.simulate(world, plan.actions)
    assert res.valid, f"{name}: invalid plan"
    st = plan.stats
    return {"t": res.t_total, "wall": wall, "lb": st.get("lower_bound"),
            "solver": str(st.get("solver_model", st.get("model", "-")))[0]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--budgets", type=str, default="0.5,2,10", help="seconds, comma-separated")
    ap.add_argument("--floors", type=int, default=len(FLOORS), help="first K floors only")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--skip", type=int, default=0, help="skip the first K floors")
    ap.add_argument("--best-s", type=float, default=10.0,
                    help="seconds of the ordering (seed 1) and lkh runs that join the best known")
    ap.add_argument("--planners", nargs="+", choices=PLANNERS, default=list(PLANNERS), help="columns (default: all)")
    ap.add_argument("--best-json", type=Path, default=None,
                    help="each floor's best known: read from here where present, else computed and written")
    a = ap.parse_args(argv)
    planners = tuple(a.planners)
    known = json.loads(a.best_json.read_text()) if a.best_json is not None and a.best_json.exists() else {}
    budgets = [float(b) for b in a.budgets.split(",")]
    w_s = warm_up(list(set(planners) | {"ordering", "lkh"}))
    la = os.getloadavg()
    print(f"# bench_peers: budgets {budgets} s, {a.seeds} seed(s); JIT warm-up {w_s:.1f} s; "
          f"load {la[0]:.2f} on {os.cpu_count()} CPUs (shared machine)")
    print(f"{'floor':<14}{'seed':>4}{'s':>5}{'best':>10} | " + " | ".join(
        f"{p:>8} {'gap%':>6} {'wall':>5}{'':>2}" for p in planners) + f" | {'LB(ord)':>9}")
    gaps = {p: [] for p in planners}
    for size, n, furn in FLOORS[a.skip: a.floors]:
        for seed in range(a.seeds):
            (sc,) = random_instances(size, n, n // 2, seed=seed, furniture=furn)
            world = tp.World.from_scenario(sc)
            rows = {s: {p: _run(world, p, s) for p in planners} for s in budgets}
            floor = f"{size}x{size}/{n}{'/f' if furn else ''}"
            key = f"{floor} seed {seed} best_s {a.best_s:g}"
            if key not in known:
                known[key] = min(_run(world, "ordering", a.best_s, seed=1)["t"], _run(world, "lkh", a.best_s)["t"])
                if a.best_json is not None:
                    a.best_json.write_text(json.dumps(known, indent=1))
            best = min([r["t"] for row in rows.values() for r in row.values()] + [known[key]])
            for s in budgets:
                cells = []
                for p in planners:
                    r = rows[s][p]
                    g = 100 * (r["t"] / best - 1)
                    gaps[p].append(g)
                    cells.append(f"{r['t']:>8.1f} {g:>6.3f} {r['wall']:>5.2f} {r['solver'] if p != 'ordering' else ' ':>1}")
                lb = rows[s]["ordering"]["lb"]
                print(f"{floor:<14}{seed:>4}{s:>5g}{best:>10.1f} | " + " | ".join(cells)
                      + f" | {'-' if lb is None else f'{lb:.1f}':>9}", flush=True)
    print("# mean gap to best known, %: " + ", ".join(f"{p} {np.mean(g):.3f} (worst {np.max(g):.3f})"
                                                  for p, g in gaps.items()))
    la = os.getloadavg()
    print(f"# after: load {la[0]:.2f}")


if __name__ == "__main__":
    main()
