"""Which side the certified gap at scale is on (issue 20 item 4): the bound's or the plan's.

Per floor (``bench_scale.floor_data``, seed ``--seed``) the static port model is built without a
budget, then, all in cells of static travel:

* ``assignment``: the job-level assignment bound (zero potentials);
* ``plain@S`` / ``cuts@S``: the port Lagrangian without and with dualized subtour cuts after S CPU
  seconds (``--cpu``; CPU seconds, so the figures hold up on a shared machine);
* ``LP+cuts``: with ``--lp``, the port LP with every subtour cut it separates (``port_bound.CutLoop``,
  column generation over the full arc set) run to convergence: the strongest bound this model
  gives short of branch-and-bound (minutes at 500 jobs; unaffordable at 1000 on 2 cores);
* ``plan``: with ``--plan S``, ``ordering``'s plan at S seconds: the static cost of its best order
  (the LNS's ``surrogate_best``) and the replayed travel ((t_total - handling) / s_per_cell).

    python benchmarks/bench_bound_gap.py --floors 500/500 --lp --plan 60
    python benchmarks/bench_bound_gap.py --floors 400/1000 --cpu 2 4 8 16
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def row(spec: str, seed: int, cpu: list[float], lp: bool, plan_s: float) -> dict:
    import tidyplan as tp
    from bench_scale import floor_data
    from tidyplan.search.bounds import lower_bound_cells
    from tidyplan.search.bounds.lagrangian import PortLagrangian
    from tidyplan.search.construct import farthest_first, insertion
    from tidyplan.search.evaluate import OrderEvaluator
    from tidyplan.search.port_bound import CutLoop
    from tidyplan.search.port_model import build_static
    from tidyplan.search.surrogate import tour_cost

    (sc,) = tp.scenario_instances(tp.parse_scenario(floor_data(spec, seed), f"<{spec}>"), path=f"<{spec}>")
    world = tp.World.from_scenario(sc)
    sm = build_static(world, OrderEvaluator(world).comp)
    out: dict = {"floor": spec, "seed": seed, "assignment": lower_bound_cells(sm)[0]}
    order = insertion(farthest_first(sm), *sm.arrays)
    ub = float(tour_cost(order, *sm.arrays))
    if plan_s > 0:
        plan = tp.make_planner("ordering").plan(tp.CleanupMDP(world), tp.Budget(seconds=plan_s))
        t = tp.simulate(world, plan.actions).t_total
        out["plan static"] = float(plan.stats["surrogate_best"])
        out["plan replayed"] = (t - world.t_handling) / world.s_per_cell
        ub = min(ub, out["plan static"])
    for cuts in (False, True):
        PortLagrangian(sm, ub, cuts=cuts).run(max_iterations=2)  # compiles (or loads) the kernels
        lag = PortLagrangian(sm, ub, cuts=cuts, clock=time.process_time)
        for s in cpu:
            res = lag.run(seconds=s - lag.res.seconds)
            out[f"{'cuts' if cuts else 'plain'}@{s:g}"] = res.lower_bound
    if lp:
        c0 = time.process_time()
        res = CutLoop(sm, [int(j) for j in order]).run(None)
        out["LP+cuts"] = res.lower_bound
        out["LP cpu s"] = time.process_time() - c0
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--floors", nargs="*", default=["500/500", "400/1000"], help="SIZE/OBJECTS[/CELL_M]")
    ap.add_argument("--seed", type=int, default=1, help="the floor's seed (default 1)")
    ap.add_argument("--cpu", nargs="*", type=float, default=[2.0, 4.0, 8.0, 16.0],
                    help="CPU seconds at which the Lagrangians are read (default 2 4 8 16)")
    ap.add_argument("--lp", action="store_true", help="also the converged port LP with subtour cuts (minutes)")
    ap.add_argument("--plan", type=float, default=0.0, metavar="S", help="also ordering's plan at S seconds")
    args = ap.parse_args(argv)
    for spec in args.floors:
        r = row(spec, args.seed, args.cpu, args.lp, args.plan)
        print("  ".join(f"{k} {v:.1f}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items()), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
