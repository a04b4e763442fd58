"""Fleet ``ordering`` against the exact reference on tiny fleets (issue 21's target: the optimum
on at least 95% of 40 random floors).

Run:  python benchmarks/bench_fleet_exact.py [--floors 40] [--seed 0] [--iterations 10000] [--seconds S]

Each floor: 3-8 x 3-8 cells, a few obstacles, a bin and a box, 2-6 objects (30% toss), two
robots with baskets of 1 or 2; the floors alternate ``collisions: ignore`` / ``avoid`` and
``objective: makespan`` / ``sum``. For each it prints the fleet greedy's, ``ordering``'s and the
exact reference's (``tidyplan.fleet.exact``) objective, and at the end the share of floors where
``ordering`` reaches the optimum (to 1e-6 s) and the worst gap. ``ordering`` runs under an
iterations budget (deterministic) unless ``--seconds`` is given.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import tidyplan as tp
from tidyplan.fleet.baseline import fleet_baseline
from tidyplan.fleet.exact import fleet_exact
from tidyplan.fleet.judge import judge
from tidyplan.fleet.tiny import tiny_fleets
from tidyplan.planners.ordering import OrderingPlanner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--floors", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--iterations", type=int, default=10000, help="ordering's iterations budget")
    ap.add_argument("--seconds", type=float, default=None, help="ordering's seconds budget instead")
    a = ap.parse_args()
    budget = tp.Budget(seconds=a.seconds) if a.seconds else tp.Budget(iterations=a.iterations)
    hits, gaps, t_ord, t_ex = 0, [], 0.0, 0.0
    print(f"{'#':>3} {'collisions':>10} {'objective':>9} {'n':>2} {'caps':>5} {'greedy':>9} {'ordering':>9} "
          f"{'exact':>9} {'gap %':>6} {'ord s':>6} {'exact s':>7}")
    for k, fw in enumerate(tiny_fleets(a.seed, a.floors, n_min=2, n_max=6, size=(3, 9))):
        try:
            greedy = f"{judge(fw, fleet_baseline(fw)).t_total:9.3f}"
        except tp.PlannerRefusedError:
            greedy = f"{'refused':>9}"
        t = time.perf_counter()
        plan, _ = OrderingPlanner(seed=0).plan_fleet(fw, budget)
        mine = judge(fw, plan).t_total
        t1 = time.perf_counter()
        _, best, _ = fleet_exact(fw)
        t2 = time.perf_counter()
        t_ord, t_ex = t_ord + t1 - t, t_ex + t2 - t1
        gap = (mine - best.t_total) / best.t_total * 100
        hits += mine <= best.t_total + 1e-6
        gaps.append(gap)
        caps = "/".join(str(int(c)) for c in fw.capacity)
        print(f"{k:3d} {fw.collisions:>10} {fw.objective:>9} {fw.n_objects:2d} {caps:>5} {greedy} {mine:9.3f} "
              f"{best.t_total:9.3f} {gap:6.2f} {t1 - t:6.2f} {t2 - t1:7.2f}")
    n = len(gaps)
    print(f"\nordering reaches the exact optimum on {hits}/{n} floors ({100 * hits / n:.1f}%); worst gap "
          f"{max(gaps):.2f}%, mean gap {float(np.mean(gaps)):.2f}%")
    print(f"budget {budget.seconds and f'{budget.seconds} s' or f'{budget.iterations} iterations'}; wall "
          f"seconds: ordering {t_ord:.1f}, exact {t_ex:.1f}; load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
