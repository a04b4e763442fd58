"""How well the port bound certifies ordering's plans (issue 10), on random floors.

Floors (``benchmarks/_instances.py``, half toss, 4 receptacles): 50x50/15, 100x100/40, 100x100/60,
150x150/80 furnished, 200x200/100 furnished, 200x200/150; 3 seeds each. Per instance:

* ``rec 2s``: the certified gap of ``ordering``'s record at its default 2 s budget
  ((t_total - lower_bound) / t_total, both on the replayed plan);
* ``LP 10s``: the port LP with subtour cuts given 10 s (``search.port_bound.certify``), its gap
  against the best known plan, whether the loop converged, and its seconds;
* ``prove``: ``ordering`` with ``prove: true`` at 60 s on floors with at most ``--prove-max``
  objects (default 100: 60 and 100 objects say how far it gets): proven optimal?, its gap;
* best known = the best replayed plan of these runs.

``--defaults`` prints instead the default-budget table of issue 24 (docs/ordering.md): ``ordering``
at its default 2 s on 60x60/20, 100x100/40 and 200x200/150 (3 seeds): the certified gap, the plan
against ``greedy``, ``plan_s``, whether the budget held (``used_s`` <= 2 s + grace) and the cuts.

Every t_total is the simulator's replay; the JIT (and highspy / SciPy) are warmed up first.

    python benchmarks/bench_bounds.py                    # full: about 30-40 minutes
    python benchmarks/bench_bounds.py --quick            # 1 seed, LP 5 s, prove 20 s
    python benchmarks/bench_bounds.py --defaults         # the default-budget table: about 1 minute
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import tidyplan as tp  # noqa: E402
from _instances import random_instances  # noqa: E402
from tidyplan.search.evaluate import evaluator_for  # noqa: E402
from tidyplan.search.port_bound import certify  # noqa: E402
from tidyplan.search.port_model import build_static  # noqa: E402
from tidyplan.study.warmup import warm_up  # noqa: E402

FLOORS = [(50, 15, False), (100, 40, False), (100, 60, False), (150, 80, True), (200, 100, True), (200, 150, False)]
#: The floors of the default-budget table (``--defaults``).
DEFAULT_FLOORS = [(60, 20, False), (100, 40, False), (200, 150, False)]


def _plan(world, seconds: float, **params):
    mdp = tp.CleanupMDP(world)
    t = time.perf_counter()
    plan = tp.make_planner("ordering", **params).plan(mdp, tp.Budget(seconds=seconds))
    wall = time.perf_counter() - t
    res = tp.simulate(world, plan.actions)
    assert res.valid
    return res.t_total, plan, wall


def defaults_table(seeds: int) -> None:
    """``ordering`` at its default budget, run as ``tidyplan run`` runs it (``runner.execute``): certified
    gap, vs greedy, plan_s, whether the budget held, and the cuts."""
    from tidyplan.study.runner import RunTask, execute

    print(f"{'floor':12} {'seed':>4} {'t_total':>10} {'lower b.':>10} {'cert. %':>8} {'vs greedy %':>11} "
          f"{'plan_s':>6} {'held':>4}  cut")
    for size, n, furn in DEFAULT_FLOORS:
        for seed in range(seeds):
            sc = random_instances(size, n, n // 2, seed=seed, furniture=furn)[0]
            greedy = execute(RunTask(sc, "greedy", "greedy", {}, None, "default"))
            rec = execute(RunTask(sc, "ordering", "ordering", {}, None, "default"))
            assert rec.valid
            lb = rec.lower_bound
            cert = "-" if rec.certified_gap is None else f"{100 * rec.certified_gap:8.3f}"
            floor = f"{size}x{size}/{n}" + ("/f" if furn else "")
            rep = rec.stats["budget"]
            print(f"{floor:12} {seed:>4} {rec.t_total:10.1f} {'-' if lb is None else f'{lb:10.1f}':>10} "
                  f"{cert:>8} {100 * (rec.t_total / greedy.t_total - 1):11.2f} {rec.plan_s:6.2f} "
                  f"{'y' if rep['within'] else 'n':>4}  {'; '.join(rep['cut']) or '-'}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="1 seed, LP 5 s, prove 20 s")
    ap.add_argument("--lp-s", type=float, default=10.0)
    ap.add_argument("--prove-s", type=float, default=60.0)
    ap.add_argument("--prove-max", type=int, default=100)
    ap.add_argument("--floors", type=str, default="", help="e.g. 0,1 (indices into the floor list)")
    ap.add_argument("--defaults", action="store_true",
                    help="the default-budget table (60x60/20, 100x100/40, 200x200/150 at 2 s) instead")
    a = ap.parse_args()
    if a.defaults:
        w_s = warm_up(["ordering", "greedy"])
        print(f"# bench_bounds --defaults: ordering at its default budget, {a.seeds} seed(s); warm-up {w_s:.1f} s; "
              f"load {os.getloadavg()[0]:.2f}")
        defaults_table(a.seeds)
        print(f"# load after: {os.getloadavg()[0]:.2f}")
        return
    if a.quick:
        a.seeds, a.lp_s, a.prove_s = 1, 5.0, 20.0
    floors = [FLOORS[int(i)] for i in a.floors.split(",")] if a.floors else FLOORS
    w_s = warm_up(["ordering"])
    print(f"# bench_bounds: ordering 2 s, LP {a.lp_s:g} s, prove {a.prove_s:g} s (<= {a.prove_max} objects), "
          f"{a.seeds} seed(s); warm-up {w_s:.1f} s; load {os.getloadavg()[0]:.2f}")
    print(f"{'floor':14} {'seed':>4} {'best':>10} | {'rec 2s %':>8} {'bound':>10} | {'LP 10s %':>8} {'conv':>4} "
          f"{'LP s':>5} | {'prove':>5} {'gap %':>8} {'wall':>5}  (gaps to best known / certified)")
    for size, n, furn in floors:
        for seed in range(a.seeds):
            sc = random_instances(size, n, n // 2, seed=seed, furniture=furn)[0]
            world = tp.World.from_scenario(sc)
            t2, p2, _ = _plan(world, 2.0)
            lb2 = p2.stats.get("lower_bound")
            best = t2
            pv, pgap, pwall = "-", None, None
            if n <= a.prove_max:
                tp_, pp, pwall = _plan(world, a.prove_s, prove=True)
                best = min(best, tp_)
                pv = "yes" if pp.optimal else "no"
                pgap = (tp_ - pp.stats["lower_bound"]) / tp_ if "lower_bound" in pp.stats else None
            ev = evaluator_for(tp.CleanupMDP(world))
            sm = build_static(world, ev.comp)
            res = certify(sm, p2.stats["order"], seconds=a.lp_s)
            lb10 = res.lower_bound * world.s_per_cell + world.t_handling
            floor = f"{size}x{size}/{n}" + ("/f" if furn else "")
            rec = "-" if lb2 is None else f"{100 * (t2 - lb2) / t2:8.3f}"
            print(f"{floor:14} {seed:>4} {best:10.1f} | {rec:>8} {p2.stats.get('lower_bound_method', '-')[:10]:>10} | "
                  f"{100 * (best - lb10) / best:8.3f} {'y' if res.converged else 'n':>4} {res.seconds:5.1f} | "
                  f"{pv:>5} {'-' if pgap is None else f'{100 * pgap:8.4f}':>8} "
                  f"{'-' if pwall is None else f'{pwall:5.1f}':>5}", flush=True)
    print(f"# load after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
