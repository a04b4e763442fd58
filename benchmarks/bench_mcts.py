"""Benchmark of the ``mcts`` planner: gap to the proven optimum vs iterations, ablations, jobs vs primitive,
and (``--large``) large random floors against greedy and ``ordering``.

Run:  python benchmarks/bench_mcts.py            (about a minute on a free core; numba warm-up excluded)
      python benchmarks/bench_mcts.py --large    (large floors only: about 4-6 minutes)
      python benchmarks/bench_mcts.py --noise    (stochastic-small.yaml under noise: greedy, mcts, vi)

Every figure is the simulator's ``t_total`` of the returned plan against the golden set's
``exact_t_total`` (n_obj <= 7). Iterations are per decision (a plan makes one decision per job in
jobs mode, one per primitive action in primitive mode); "20k/instance" divides 20k over the jobs.
Planning seconds are wall-clock and inflate when other processes share the cores.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import tidyplan as tp
from tidyplan.planners.mcts.jobs import refine_order
from tidyplan.planners.base import Budget
from tidyplan.planners.mcts.planner import MCTSPlanner

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _instances import random_instances  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "data" / "golden"


def golden():
    figs = json.loads((GOLDEN / "figures.json").read_text())
    out = []
    for f in figs:
        (sc,) = tp.load_instances(GOLDEN / f["file"])
        world = tp.World.from_scenario(sc)
        out.append((f["file"].removesuffix(".yaml"), world, f["exact_t_total"], f["greedy_t_total"]))
    return out


def tiny():
    sc = tp.Scenario(width=6, height=6, start=(0, 0),
                     receptacles=(("drawer", (5, 5)), ("bin", (5, 0))), obstacles=((2, 2), (2, 3)),
                     objects=(tp.ObjectSpec((1, 4), "toss", "bin"), tp.ObjectSpec((4, 2), "place", "drawer"),
                              tp.ObjectSpec((3, 4), "place", "drawer")))
    world = tp.World.from_scenario(sc)
    opt = min(refine_order(world, o)[0] for o in itertools.permutations(range(world.n_objects)))
    return ("tiny-6x6", world, opt, None)


def run(world, planner, budget):
    mdp = tp.CleanupMDP(world)
    t0 = time.perf_counter()
    plan = planner.plan(mdp, budget)
    dt = time.perf_counter() - t0
    return tp.simulate(world, plan.actions).t_total, dt, plan.stats


def _gap(t, ex):
    """Percent above the optimum; |gap| < 1e-7 % (float noise in the 1e-9 s golden figures) prints as 0."""
    g = 100 * (t / ex - 1)
    return 0.0 if abs(g) < 1e-7 else g


def row(label, results, exact):
    gaps = [_gap(t, ex) for (t, _, _), ex in zip(results, exact)]
    secs = [dt for _, dt, _ in results]
    its = [st["iterations"] for _, _, st in results]
    return (f"| {label:<34} | {np.mean(gaps):10.3f} | {np.max(gaps):9.3f} | {sum(g < 1e-6 for g in gaps):4d}/{len(gaps):<5d} "
            f"| {np.mean(its):19.0f} | {np.mean(secs):10.3f} | {np.sum(secs):7.2f} |")


LARGE = [(50, 15, 2), (100, 40, 2), (200, 100, 2), (200, 150, 1)]  # size, objects, episodes (x no/with furniture)


def large(budgets: list[float], seed: int) -> None:
    """Large random floors: greedy, mcts at seconds budgets spanning 100x, mcts with greedy rollouts,
    ordering at its default 2 s. Every t_total is replayed by the simulator."""
    warm = tp.World.from_scenario(random_instances(30, 12, 6, seed=99)[0])  # numba warm-up, all static kernels
    for ro in ("ordering", "greedy"):
        MCTSPlanner(model="static", rollout=ro).plan(tp.CleanupMDP(warm), Budget(iterations=3))
    tp.make_planner("ordering").plan(tp.CleanupMDP(warm), Budget(iterations=200))
    configs = [(f"mcts {b:g} s", MCTSPlanner(), Budget(seconds=b)) for b in budgets]
    configs.append(("mcts 1 s, rollout=greedy", MCTSPlanner(rollout="greedy"), Budget(seconds=1.0)))
    configs.append(("ordering (default 2 s)", tp.make_planner("ordering"), None))
    print("\n## Large random floors (4 receptacles, half toss): t_total s, % below greedy, planning s\n")
    print(f"# budgets {budgets} s total per plan; instances: benchmarks/_instances.py random_instances(seed={seed})")
    print("| setting       | furn | ep | planner                    |   t_total | vs greedy % | plan s | iterations |")
    print("|---------------|------|----|----------------------------|-----------|-------------|--------|------------|")
    summary: dict = {}
    for size, n, eps in LARGE:
        for furn in (False, True):
            for ep, sc in enumerate(random_instances(size, n, n // 2, seed=seed, episodes=eps, furniture=furn)):
                world = tp.World.from_scenario(sc)
                label = f"{size}x{size}/{n}"
                t0 = time.perf_counter()
                greedy = tp.make_planner("greedy").plan(tp.CleanupMDP(world))
                dt = time.perf_counter() - t0
                g = tp.simulate(world, greedy.actions).t_total
                rows = [("greedy (SPEC 6)", g, dt, "")]
                for name, planner, budget in configs:
                    t, dt, st = run(world, planner, budget)
                    rows.append((name, t, dt, st.get("iterations", "")))
                for name, t, dt, its in rows:
                    imp = 100 * (1 - t / g)
                    summary.setdefault((label, furn, name), []).append((imp, dt))
                    print(f"| {label:<13} | {'yes' if furn else 'no':<4} | {ep:2d} | {name:<26} | {t:9.1f} "
                          f"| {imp:11.2f} | {dt:6.2f} | {its!s:>10} |", flush=True)
    print("\n## Summary: mean % below greedy (mean planning s) per setting\n")
    names = ["greedy (SPEC 6)"] + [c[0] for c in configs]
    print("| setting            | " + " | ".join(f"{nm:<24}" for nm in names[1:]) + " |")
    print("|--------------------|" + "|".join("-" * 26 for _ in names[1:]) + "|")
    for size, n, _ in LARGE:
        for furn in (False, True):
            key = f"{size}x{size}/{n}" + (" furn" if furn else "")
            cells = []
            for nm in names[1:]:
                v = summary[(f"{size}x{size}/{n}", furn, nm)]
                cells.append(f"{np.mean([a for a, _ in v]):6.2f} % ({np.mean([b for _, b in v]):5.2f} s)".ljust(24))
            print(f"| {key:<18} | " + " | ".join(cells) + " |")


def noise(episodes: int) -> None:
    """Closed-loop Monte Carlo on tests/data/stochastic-small.yaml (its dynamics, ``episodes``
    episodes, seeds as the scenario says) through ``runner.execute``: mean ``t_total``, its 95% CI,
    and the common-random-numbers difference to greedy with its 95% CI."""
    import dataclasses

    import tidyplan.planners.vi.planner  # noqa: F401  (registers vi)
    from tidyplan.study.runner import RunTask, execute

    (sc,) = tp.load_instances(Path(__file__).resolve().parents[1] / "tests/data/stochastic-small.yaml")
    sc = dataclasses.replace(sc, mc_episodes=episodes)
    print(f"stochastic-small, dynamics {dataclasses.asdict(sc.dynamics)}, {episodes} episodes, seed {sc.mc_seed}")
    print("| planner (controller)            | mean t_total | 95% CI | diff to greedy (CRN) | plan s/episode |")
    print("|---------------------------------|--------------|--------|----------------------|----------------|")
    base = None
    labels = {"greedy": "greedy (ReplanController)", "mcts": "mcts (open-loop sampling)",
              "vi": "vi (exact expected time)", "mcts-replan": "mcts (deterministic, re-planned)"}
    for label in ("greedy", "mcts", "mcts-replan", "vi"):
        name, params = ("mcts", {"stochastic_max_objects": 0}) if label == "mcts-replan" else (label, {})
        rec = execute(RunTask(sc, name, label, params, None, "default"))
        t = np.array(rec.stats["mc"]["t_totals"])
        base = t if base is None else base
        d = t - base
        dci = 1.96 * d.std(ddof=1) / math.sqrt(len(d)) if d.any() else 0.0
        print(f"| {labels[label]:<31} | {t.mean():12.2f} | {rec.stats['mc']['ci95']:6.2f} | "
              f"{d.mean():+8.2f} +- {dci:5.2f}      | {rec.plan_s:14.4f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iters", type=int, nargs="*", default=[100, 1_000, 10_000, 20_000])
    ap.add_argument("--large", action="store_true", help="only the large-floor section")
    ap.add_argument("--budgets", type=float, nargs="*", default=[0.1, 1.0, 10.0], help="mcts seconds (--large)")
    ap.add_argument("--seed", type=int, default=0, help="instance seed (--large)")
    ap.add_argument("--noise", action="store_true", help="only the closed-loop section under noise")
    ap.add_argument("--episodes", type=int, default=200, help="Monte Carlo episodes (--noise)")
    args = ap.parse_args()
    if args.noise:
        noise(args.episodes)
        return
    if args.large:
        large(args.budgets, args.seed)
        return
    g = golden()
    exact = [ex for _, _, ex, _ in g]
    # numba warm-up (compile or load the cache) outside the timings
    run(g[0][1], MCTSPlanner(), Budget(iterations=50))
    run(g[0][1], MCTSPlanner(mode="primitive"), Budget(iterations=50))
    run(g[0][1], MCTSPlanner(rollout="random"), Budget(iterations=50))

    head = ("| setting                            | mean gap % | max gap % | at optimum | iterations/instance | s/instance | s total |\n"
            "|------------------------------------|------------|-----------|------------|---------------------|------------|---------|")
    print("\n## Golden set (12 instances, n_obj <= 7): gap to exact_t_total vs iterations per decision\n")
    print(head)
    greedy = [(gt, 0.0, {"iterations": 0}) for _, _, _, gt in g]
    print(row("greedy baseline (SPEC 6)", greedy, exact))
    for it in args.iters:
        print(row(f"mcts, {it} iters/decision", [run(w, MCTSPlanner(), Budget(iterations=it)) for _, w, _, _ in g], exact))
    res = [run(w, MCTSPlanner(), Budget(iterations=math.ceil(20_000 / w.n_objects))) for _, w, _, _ in g]
    print(row("mcts, 20k/instance (20k/n per dec.)", res, exact))

    print("\n## Ablations at 20k iterations per decision (golden set)\n")
    print(head)
    for label, kw in [("default (greedy rollout, refine, rerank)", {}), ("rerank=0 (commit by model cost)", {"rerank": 0.0}),
                      ("refine=False (job model path only)", {"refine": False}),
                      ("rollout='random'", {"rollout": "random"}), ("reuse_tree=False", {"reuse_tree": False}),
                      ("c=0.1 (little exploration)", {"c": 0.1})]:
        print(row(label, [run(w, MCTSPlanner(**kw), Budget(iterations=20_000)) for _, w, _, _ in g], exact))

    print("\n## Jobs vs primitive actions on small grids (gap to the optimum, %; plan seconds; total iterations)\n")
    print("| instance   | mode      | rollout | iters/dec | gap %   | decisions | iterations | seconds | fallback |")
    print("|------------|-----------|---------|-----------|---------|-----------|------------|---------|----------|")
    small = [tiny()] + [x for x in g if x[0] in ("golden-00", "golden-01", "golden-02", "golden-03")]
    for name, w, ex, _ in small:
        for mode, rollout, it in [("jobs", "greedy", 100), ("primitive", "greedy", 100), ("jobs", "greedy", 1000),
                                  ("primitive", "greedy", 1000), ("primitive", "random", 1000), ("primitive", 0.0, 100)]:
            t, dt, st = run(w, MCTSPlanner(mode=mode, rollout=rollout), Budget(iterations=it))
            print(f"| {name:<10} | {mode:<9} | {str(rollout):<7} | {it:9d} | {_gap(t, ex):7.2f} | {st['decisions']:9d} "
                  f"| {st['iterations']:10d} | {dt:7.3f} | {str(st.get('fallback_greedy', False)):<8} |")

    print("\n## Larger random instances (25x25, 10 objects, 5 toss; 3 episodes): % below greedy's t_total\n")
    print("| model, budget              | ep 0   | ep 1   | ep 2   | mean   | s/instance |")
    print("|----------------------------|--------|--------|--------|--------|------------|")
    sf = tp.parse_scenario({"name": "n10", "grid": {"size": 25}, "receptacles": ["drawer", "closet", "recycling_bin", "storage_box"],
                            "obstacles": [{"rect": [8, 8, 10, 16]}, {"rect": [14, 4, 20, 5]}],
                            "random": {"objects": 10, "toss": 5, "seed": 21, "episodes": 3}})
    worlds = [tp.World.from_scenario(sc) for sc in tp.scenario_instances(sf)]
    greedy_t = [tp.simulate(w, tp.make_planner("greedy").plan(tp.CleanupMDP(w)).actions).t_total for w in worlds]
    for label, model, budget in [("exact, 100 iters/decision", "exact", Budget(iterations=100)),
                                 ("exact, 1000 iters/decision", "exact", Budget(iterations=1000)),
                                 ("exact, 5000 iters/decision", "exact", Budget(iterations=5000)),
                                 ("exact, 1 s per plan", "exact", Budget(seconds=1.0)),
                                 ("static, 100 iters/decision", "static", Budget(iterations=100)),
                                 ("static, 1 s per plan", "static", Budget(seconds=1.0))]:
        res = [run(w, MCTSPlanner(model=model), budget) for w in worlds]
        better = [100 * (1 - t / gt) for (t, _, _), gt in zip(res, greedy_t)]
        print(f"| {label:<26} | " + " | ".join(f"{b:6.2f}" for b in better) + f" | {np.mean(better):6.2f} "
              f"| {np.mean([dt for _, dt, _ in res]):10.3f} |")


if __name__ == "__main__":
    main()
