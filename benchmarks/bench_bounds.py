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

``--scale`` prints instead the certified gaps at scale (issue 20, item 4): ``ordering`` on the issue's
floors (``bench_scale.floor_data``: 300x300/300, 500x500/500, 400x400/1000, 1000x1000/40 and
1000x1000/1000 at 0.05 m) at 2, 10 and 60 s (``--seconds``): t_total, the bound, the certified gap,
how the bound was reached, plan and CPU seconds, whether the budget held, and the 1-minute load.
``--static`` shows instead, per floor, the bound on a static port model built without a budget (its build
seconds shown), against the best static tour of ``--lns`` LNS iterations on it: the assignment bound,
then the port Lagrangian after each of ``--seconds`` (what the bound gives once the model fits).
``--octile`` shows instead the octile bound (no static model) per floor: setup and assignment CPU
seconds, and its value with no assignment row and with all rows, against greedy's plan.

Every t_total is the simulator's replay; the JIT (and highspy / SciPy) are warmed up first.

    python benchmarks/bench_bounds.py                    # full: about 30-40 minutes
    python benchmarks/bench_bounds.py --quick            # 1 seed, LP 5 s, prove 20 s
    python benchmarks/bench_bounds.py --defaults         # the default-budget table: about 1 minute
    python benchmarks/bench_bounds.py --scale --floors 500/500,400/1000 --seconds 2 10
    python benchmarks/bench_bounds.py --scale --static --floors 500/500  # + the bound on a full model
    python benchmarks/bench_bounds.py --scale --octile                   # the bound without a model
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


def scale_table(floors: list[str], seconds: list[float]) -> None:
    """``ordering`` at each budget on the issue-20 floors: certified gap, bound method, budget held."""
    from bench_scale import floor_data
    from tidyplan.budget import grace_seconds

    print(f"{'floor':>15} {'budget':>6} {'t_total':>10} {'lower b.':>10} {'cert. %':>8} {'plan_s':>6} {'cpu_s':>6} "
          f"{'held':>4} {'load':>5}  bound / cut")
    for spec in floors:
        (sc,) = tp.scenario_instances(tp.parse_scenario(floor_data(spec), f"<{spec}>"), path=f"<{spec}>")
        world = tp.World.from_scenario(sc)
        for s in seconds:
            load = os.getloadavg()[0]
            c0 = time.process_time()
            t, plan, wall = _plan(world, s)
            cpu = time.process_time() - c0
            st = plan.stats
            lb = st.get("lower_bound")
            cert = "-" if lb is None else f"{100 * (t - lb) / t:8.3f}"
            print(f"{spec:>15} {s:6g} {t:10.1f} {'-' if lb is None else f'{lb:10.1f}':>10} {cert:>8} {wall:6.2f} "
                  f"{cpu:6.2f} {'y' if st['budget']['used_s'] <= s + grace_seconds(s) else 'n':>4} {load:5.1f}  "
                  f"{st.get('lower_bound_method', '-')} / {'; '.join(st['budget']['cut']) or '-'}", flush=True)


def static_table(floors: list[str], seconds: list[float], lns: int) -> None:
    """The bound on an unbudgeted static port model, against the best static tour of ``lns`` iterations."""
    from bench_scale import floor_data
    from tidyplan.search.bounds import PortLagrangian, lower_bound_cells
    from tidyplan.search.construct import farthest_first, insertion
    from tidyplan.search.lns import SearchState, neighbours, run_lns
    from tidyplan.search.surrogate import tour_cost

    print(f"{'floor':>15} {'model s':>7} {'static tour':>11} {'assign. %':>9} "
          + " ".join(f"{f'lagr. {s:g}s %':>12}" for s in seconds) + f" {'iters':>6} {'load':>5}  (gaps to the static tour)")
    for spec in floors:
        (sc,) = tp.scenario_instances(tp.parse_scenario(floor_data(spec), f"<{spec}>"), path=f"<{spec}>")
        world = tp.World.from_scenario(sc)
        load = os.getloadavg()[0]
        t = time.perf_counter()
        sm = build_static(world, evaluator_for(tp.CleanupMDP(world)).comp)
        model_s = time.perf_counter() - t
        A = sm.arrays
        order = insertion(farthest_first(sm), *A)
        st = SearchState.start(order, tour_cost(order, *A), 1)
        near = neighbours(sm, 10)
        n = world.n_objects
        for _ in range(0, lns, 1000):
            run_lns(st.cur, st.best, st.scal, st.rng, 1000, 2000, 0.05, 0.001, max(1, min(15, n // 3)), near, *A)
        ub = float(st.best_cost)
        ap = lower_bound_cells(sm)[0]
        lag = PortLagrangian(sm, ub)
        gaps, used = [], 0.0
        for s in seconds:
            res = lag.run(s - used)
            used = s
            gaps.append(100 * (ub - res.lower_bound) / ub)
        print(f"{spec:>15} {model_s:7.1f} {ub:11.1f} {100 * (ub - ap) / ub:9.3f} "
              + " ".join(f"{g:12.3f}" for g in gaps) + f" {lag.res.iterations:6d} {load:5.1f}", flush=True)
        del sm, lag


def octile_table(floors: list[str]) -> None:
    """The octile bound (``search.bounds.octile_bound``, no static port model) per floor: its setup and
    assignment CPU seconds, its value with no assignment row and with all of them, as certified
    gaps against greedy's replayed plan (no budget: the bound's side, not the planner's)."""
    from bench_scale import floor_data
    from tidyplan.search.bounds.octile_bound import OctileBound

    print(f"{'floor':>15} {'greedy':>10} {'setup cpu':>9} {'0 rows':>10} {'gap %':>7} {'rows cpu':>8} "
          f"{'all rows':>10} {'gap %':>7} {'load':>5}")
    for spec in floors:
        (sc,) = tp.scenario_instances(tp.parse_scenario(floor_data(spec), f"<{spec}>"), path=f"<{spec}>")
        world = tp.World.from_scenario(sc)
        mdp = tp.CleanupMDP(world)
        greedy = tp.simulate(world, tp.make_planner("greedy").plan(mdp).actions).t_total
        comp = evaluator_for(mdp).comp
        load = os.getloadavg()[0]
        c0 = time.process_time()
        ob = OctileBound(world, comp, clock=time.process_time)
        setup = time.process_time() - c0
        lb0 = ob.lower_bound * world.s_per_cell + world.t_handling
        c0 = time.process_time()
        lb = ob.run(None) * world.s_per_cell + world.t_handling
        rows = time.process_time() - c0
        print(f"{spec:>15} {greedy:10.1f} {setup:9.3f} {lb0:10.1f} {100 * (greedy - lb0) / greedy:7.2f} {rows:8.3f} "
              f"{lb:10.1f} {100 * (greedy - lb) / greedy:7.2f} {load:5.1f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="1 seed, LP 5 s, prove 20 s")
    ap.add_argument("--lp-s", type=float, default=10.0)
    ap.add_argument("--prove-s", type=float, default=60.0)
    ap.add_argument("--prove-max", type=int, default=100)
    ap.add_argument("--floors", type=str, default="",
                    help="e.g. 0,1 (indices into the floor list); with --scale e.g. 500/500,1000/40/0.05")
    ap.add_argument("--defaults", action="store_true",
                    help="the default-budget table (60x60/20, 100x100/40, 200x200/150 at 2 s) instead")
    ap.add_argument("--scale", action="store_true", help="the issue-20 floors at --seconds (see above) instead")
    ap.add_argument("--static", action="store_true", help="with --scale: the bound on an unbudgeted static model instead")
    ap.add_argument("--seconds", type=float, nargs="*", default=[2.0, 10.0, 60.0])
    ap.add_argument("--lns", type=int, default=20000, help="with --static: LNS iterations for the static tour")
    ap.add_argument("--octile", action="store_true",
                    help="with --scale: the octile bound (no static model) against greedy's plan instead")
    a = ap.parse_args()
    if a.scale:
        from bench_scale import FLOORS as SCALE_FLOORS

        floors = a.floors.split(",") if a.floors else SCALE_FLOORS  # SIZE/OBJECTS[/CELL_M], comma-separated
        w_s = warm_up(["ordering"])
        if a.octile:
            print(f"# bench_bounds --scale --octile; warm-up {w_s:.1f} s; load {os.getloadavg()[0]:.2f}")
            octile_table(floors)
            print(f"# load after: {os.getloadavg()[0]:.2f}")
            return
        what = "the bound on unbudgeted static models after" if a.static else "ordering at"
        print(f"# bench_bounds --scale: {what} {a.seconds} s; warm-up {w_s:.1f} s; load {os.getloadavg()[0]:.2f}; "
              f"{os.cpu_count()} cores")
        if a.static:
            static_table(floors, a.seconds, a.lns)
        else:
            scale_table(floors, a.seconds)
        print(f"# load after: {os.getloadavg()[0]:.2f}")
        return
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
