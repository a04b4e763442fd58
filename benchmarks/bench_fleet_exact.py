"""Fleet ``ordering`` and ``mcts`` against the exact reference on tiny fleets (issue 21's target:
the optimum on at least 95% of 40 random floors).

Run:  python benchmarks/bench_fleet_exact.py [--floors 40] [--seed 0] [--iterations 10000]
      [--mcts-iterations 2000] [--seconds S]

Each floor: 3-8 x 3-8 cells, a few obstacles, a bin and a box, 2-6 objects (30% toss), two
robots with baskets of 1 or 2; the floors alternate ``collisions: ignore`` / ``avoid`` and
``objective: makespan`` / ``sum``. For each it prints the fleet greedy's, ``ordering``'s, ``mcts``'s and
the exact reference's (``tidyplan.fleet.exact``) objective, and at the end, per planner, the share
of floors where it reaches the optimum (to 1e-6 s) and the worst gap. Both run under an iterations
budget (deterministic) unless ``--seconds`` is given (then both get it).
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
from tidyplan.planners.mcts.planner import MCTSPlanner
from tidyplan.planners.ordering import OrderingPlanner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--floors", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--iterations", type=int, default=10000, help="ordering's iterations budget")
    ap.add_argument("--mcts-iterations", type=int, default=2000, help="mcts's iterations budget")
    ap.add_argument("--seconds", type=float, default=None, help="both planners' seconds budget instead")
    a = ap.parse_args()
    budget = tp.Budget(seconds=a.seconds) if a.seconds else tp.Budget(iterations=a.iterations)
    m_budget = tp.Budget(seconds=a.seconds) if a.seconds else tp.Budget(iterations=a.mcts_iterations)
    hits, gaps, t_ord, t_ex = 0, [], 0.0, 0.0
    m_hits, m_gaps, t_mcts = 0, [], 0.0
    print(f"{'#':>3} {'collisions':>10} {'objective':>9} {'n':>2} {'caps':>5} {'greedy':>9} {'ordering':>9} "
          f"{'mcts':>9} {'exact':>9} {'gap %':>6} {'mcts %':>6} {'ord s':>6} {'mcts s':>6} {'exact s':>7}")
    for k, fw in enumerate(tiny_fleets(a.seed, a.floors, n_min=2, n_max=6, size=(3, 9))):
        try:
            greedy = f"{judge(fw, fleet_baseline(fw)).t_total:9.3f}"
        except tp.PlannerRefusedError:
            greedy = f"{'refused':>9}"
        t = time.perf_counter()
        plan, _ = OrderingPlanner(seed=0).plan_fleet(fw, budget)
        mine = judge(fw, plan).t_total
        t1 = time.perf_counter()
        m_plan, _ = MCTSPlanner().plan_fleet(fw, m_budget)
        theirs = judge(fw, m_plan).t_total
        tm = time.perf_counter()
        _, best, _ = fleet_exact(fw)
        t2 = time.perf_counter()
        t_ord, t_mcts, t_ex = t_ord + t1 - t, t_mcts + tm - t1, t_ex + t2 - tm
        gap = (mine - best.t_total) / best.t_total * 100
        m_gap = (theirs - best.t_total) / best.t_total * 100
        hits += mine <= best.t_total + 1e-6
        m_hits += theirs <= best.t_total + 1e-6
        gaps.append(gap)
        m_gaps.append(m_gap)
        caps = "/".join(str(int(c)) for c in fw.capacity)
        print(f"{k:3d} {fw.collisions:>10} {fw.objective:>9} {fw.n_objects:2d} {caps:>5} {greedy} {mine:9.3f} "
              f"{theirs:9.3f} {best.t_total:9.3f} {gap:6.2f} {m_gap:6.2f} {t1 - t:6.2f} {tm - t1:6.2f} {t2 - tm:7.2f}",
              flush=True)
    n = len(gaps)
    for who, h, g in (("ordering", hits, gaps), ("mcts", m_hits, m_gaps)):
        print(f"{'' if who == 'mcts' else chr(10)}{who} reaches the exact optimum on {h}/{n} floors "
              f"({100 * h / n:.1f}%); worst gap {max(g):.2f}%, mean gap {float(np.mean(g)):.2f}%")
    print(f"budget: ordering {budget.seconds and f'{budget.seconds} s' or f'{budget.iterations} iterations'}, mcts "
          f"{m_budget.seconds and f'{m_budget.seconds} s' or f'{m_budget.iterations} iterations'}; wall seconds: "
          f"ordering {t_ord:.1f}, mcts {t_mcts:.1f}, exact {t_ex:.1f}; load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
