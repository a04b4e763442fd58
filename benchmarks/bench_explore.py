"""pomcp variants against ``frontier`` on explore.yaml's random layouts, paired per layout.

Each variant runs one partial-observability episode per layout through the judge
(``tidyplan.study.po_episode.run_po_episode``) at a per-decision budget; ``frontier`` (which has
no budget) and the clairvoyant figure of each layout are computed once and cached in a JSON file,
so a sweep of variants pays for them once. Prints per variant: mean t_total, the paired
difference to frontier with its 95% CI, mean regret (frontier's beside it) and decisions / s
(layout 0 left out: it may hold compile time). An iterations budget makes the figures the same
on every machine (the machine's load only changes decisions / s).

    python benchmarks/bench_explore.py --episodes 20 --budget 300it
    python benchmarks/bench_explore.py --episodes 20 --budget 300it --set path_k=1,c_explore=0 --set c_uct=0.3
    python benchmarks/bench_explore.py --episodes 50 --budget 0.05s
    python benchmarks/bench_explore.py --episodes 50 --first 50 --budget 300it   # held-out layouts 50..99
    python benchmarks/bench_explore.py --speed      # simulations / s of the path-sight modes
    python benchmarks/bench_explore.py --small-homes               # the small-home table (issue 23)
    python benchmarks/bench_explore.py --small-homes --homes h1,h2 --max-layouts 0   # those, every layout

``--table``: the held-out table (issue 23): ``frontier``, ``tour``, ``pomcp`` and ``pomdppy`` (pomdp-py's
POMCP on the same macros, particles and judge) on layouts ``--first`` .. (default 50..149), each
row a planner at a per-decision budget (``--row NAME:BUDGET``, repeatable; the default rows put
pomcp and pomdppy at equal simulations and at equal seconds), paired against frontier, with
decisions per wall second and per CPU second (the machine's load changes the first):

    python benchmarks/bench_explore.py --table --episodes 20     # held-out layouts 50..69

``--speed``: simulations per second of one first decision (2000 iterations, best of 3, layouts
0..2) with end-point sight (``path_k`` 0), path sight from the step table (``path_k`` 1), and the
same path sight marking a full sight per path cell (the walk without the step table).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Optional
from pathlib import Path

import numpy as np
import yaml

import tidyplan
from tidyplan.cli.budget import parse_budget as cli_budget
from tidyplan.model.instances import load_instances
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, make_planner
from tidyplan.study.po_episode import clairvoyant, map_world, run_po_episode
from tidyplan.study.runner import scenario_hash

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "explore.yaml"


def parse_set(text: str) -> dict:
    """``"a=1,b=0.5,c=name"`` -> ``{"a": 1, "b": 0.5, "c": "name"}`` (each value read as YAML, as in
    a scenario file's ``planners:`` entry)."""
    out: dict = {}
    for item in filter(None, text.split(",")):
        k, v = item.split("=", 1)
        out[k] = yaml.safe_load(v)
    return out


def parse_budget(text: str) -> Budget:
    """``300it``, ``0.05s`` or ``0.05s,300it`` per decision (the syntax of ``tidyplan run --budget``)."""
    b = cli_budget(text)
    return Budget(iterations=b.iterations, seconds=b.seconds)


def episode(name: str, params: dict, budget, sc) -> tuple[float, float, int]:
    """(t_total, controller wall s, decisions) of one episode of planner ``name`` on layout ``sc``."""
    ctl = make_planner(name, **params).observing_controller(map_world(sc), sc.observe, budget)
    t0 = time.perf_counter()
    r = run_po_episode(World.from_scenario(sc), ctl, np.random.default_rng(sc.mc_seed), planner=name)
    return r.t_total, time.perf_counter() - t0, r.replans


def reference(scs: list, cache_path: Path) -> list[tuple[float, float]]:
    """(frontier t_total, clairvoyant t_total) per layout, from the cache where it has them (keyed
    by the layout's scenario hash and the tidyplan version: a changed scenario misses it; after
    changing frontier or the clairvoyant code, pass a fresh ``--cache``)."""
    cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}
    out = []
    for sc in scs:
        key = f"{scenario_hash(sc)}/{tidyplan.__version__}/{sc.episode}"
        if key not in cache:
            cache[key] = [episode("frontier", {}, None, sc)[0], clairvoyant(sc)[0]]
            cache_path.write_text(json.dumps(cache))
        out.append(tuple(cache[key]))
    return out


def speed(iterations: int = 2000, layouts: int = 3) -> None:
    """Print simulations / s of the first decision in each sight mode (see the module docstring)."""
    from tidyplan.study.po_episode import Judge

    scs = load_instances(SCENARIO, episodes=layouts)
    for label, path_k, table in (("path_k 0 (end points)", 0, True), ("path_k 1, step table", 1, True),
                                 ("path_k 1, full sight per cell", 1, False)):
        spent = 0.0
        for sc in scs:
            world = World.from_scenario(sc)
            ctl = make_planner("pomcp", path_k=path_k).observing_controller(map_world(sc), sc.observe,
                                                                            Budget(iterations=iterations))
            if not table:
                ctl.doff, ctl.ddata = np.zeros(1, np.int64), np.zeros(1, np.int32)
            times = []
            for _ in range(3):
                ctl.tree, ctl.fresh_obs = None, True
                ctl.queue.clear()
                t0 = time.perf_counter()
                ctl.act(Judge(world, sc.observe).view(0))
                times.append(time.perf_counter() - t0)
            spent += min(times)
        print(f"{label}: {iterations * len(scs) / spent:.0f} simulations/s", flush=True)


SMALL_HOMES = SCENARIO.parent / "small-homes"


def small_homes(names: str = "", max_layouts: int = 400, pomcp_layouts: int = 150) -> None:
    """Print the small-home table: per home the Bayes optimum (po_vi's exact DP, and po_vi judged on
    every layout), each planner's expected t_total over the prior's layouts and its true regret
    (expected t_total / optimum - 1), the sweep bound and the mean clairvoyant figure. Exact where
    a home has at most ``max_layouts`` layouts (``pomcp_layouts`` for pomcp; 0: no limit), else a
    fixed uniform sample of that many (seed 0) with a 95% CI. pomcp runs at its default budget and
    seed 0 on every layout: its figure is that seed's expectation. A planner that strands on some
    layouts (lifts a place object it then cannot put down) is averaged over the others, its regret
    taken against po_vi on those same layouts, and the count is shown. po_vi is judged on every
    layout (it must match the DP's optimum)."""
    from tidyplan.model.po_bound import sweep_bound
    from tidyplan.planners.po_vi.planner import belief_dp
    from tidyplan.study.po_exact import expected_t_total, prior_layouts

    wanted = [n for n in names.split(",") if n]
    paths = [p for p in sorted(SMALL_HOMES.glob("*.yaml")) if not wanted or any(p.stem.startswith(n) for n in wanted)]
    print("| home | layouts | optimum s | po_vi judged s | frontier s (regret) | tour s (regret) | pomcp s (regret) "
          "| sweep bound s | mean clairvoyant s | DP states | DP s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for path in paths:
        sc = load_instances(path)[0]
        lays = prior_layouts(sc)
        n_toss = sum(o.primitive == "toss" for o in sc.objects)
        t0 = time.perf_counter()
        dp = belief_dp(map_world(sc), sc.observe, len(sc.objects), n_toss)
        opt = dp.root_value()
        dp_s = time.perf_counter() - t0

        def pick(limit: int) -> tuple[list, bool]:
            if not limit or len(lays) <= limit:
                return lays, True
            idx = np.random.default_rng(0).choice(len(lays), size=limit, replace=False)
            return [lays[i] for i in sorted(idx)], False

        def cell(name: str, params: dict, limit: int) -> str:
            sub, exact = pick(limit)
            e = expected_t_total(make_planner(name, **params), sub)
            t = np.array(e.t_totals)
            if e.stranded:  # the true regret on the layouts it finishes: against po_vi on those same layouts
                ref = np.array([opt_of[id(lay)] for lay, x in zip(sub, e.per_layout) if x is not None])
                regret, strand = t.sum() / ref.sum() - 1, f"; {e.stranded} stranded"
            else:
                regret, strand = e.mean / opt - 1, ""
            if exact:
                return f"{e.mean:.2f} ({regret:+.1%}{strand})"
            ci = 1.96 * t.std(ddof=1) / np.sqrt(len(t))
            return f"{e.mean:.2f} ±{ci:.2f} ({regret:+.1%} ±{ci / opt:.1%}; n={len(sub)}{strand})"

        judged = expected_t_total(make_planner("po_vi", toss=n_toss), lays)
        opt_of = {id(lay): x for lay, x in zip(lays, judged.per_layout)}
        sub, exact = pick(max_layouts)
        clair = float(np.mean([clairvoyant(lay)[0] for lay in sub]))
        row = [path.stem, str(len(lays)), f"{opt:.2f}", f"{judged.mean:.2f}",
               cell("frontier", {}, max_layouts), cell("tour", {}, max_layouts), cell("pomcp", {}, pomcp_layouts),
               f"{sweep_bound(sc).t_total:.2f}", f"{clair:.2f}" + ("" if exact else f" (n={len(sub)})"),
               f"{len(dp.memo):,}", f"{dp_s:.1f}"]
        print("| " + " | ".join(row) + " |", flush=True)
#: The held-out table's rows: (planner, per-decision budget; "" = the planner's own default).
TABLE_ROWS = ("frontier:", "tour:", "pomcp:300it", "pomcp:0.05s", "pomdppy:0.05s", "pomcp:30it", "pomdppy:30it")


def po_bound_of(sc) -> tuple[float, Optional[float]]:
    """(sweep bound, certified clairvoyant bound or None) of layout ``sc``: the two parts of
    ``po_bound`` (issue 23 item 2; ``tidyplan.study.runner.po_bound`` takes the larger mean)."""
    from tidyplan.model.po_bound import sweep_bound
    from tidyplan.study.po_episode import clairvoyant_lower_bound

    return sweep_bound(sc).t_total, clairvoyant_lower_bound(sc)


def study_bound(bounds: list) -> float:
    """``po_bound`` over layouts: the larger of the mean sweep bound and the mean certified
    clairvoyant bound (the latter only where every layout has one)."""
    sweep = float(np.mean([b[0] for b in bounds]))
    if all(b[1] is not None for b in bounds):
        return max(sweep, float(np.mean([b[1] for b in bounds])))
    return sweep


def timed_episode(name: str, budget, sc) -> tuple[float, int, float, float]:
    """(t_total, decisions, controller wall s, controller CPU s) of one episode of ``name``."""
    ctl = make_planner(name).observing_controller(map_world(sc), sc.observe, budget)
    t0, c0 = time.perf_counter(), time.process_time()
    r = run_po_episode(World.from_scenario(sc), ctl, np.random.default_rng(sc.mc_seed), planner=name)
    return r.t_total, r.replans, time.perf_counter() - t0, time.process_time() - c0


def table(scs: list, ref: np.ndarray, rows: list[str]) -> None:
    """Print the held-out table (see the module docstring): per row mean t_total, the paired
    difference to frontier with its 95% CI, the mean regret, the share of frontier's gap to
    ``study_bound`` closed and decisions / s (wall, CPU); then, per
    budget that two planners ran at, their paired difference."""
    from tidyplan.study.warmup import warm_up

    warm_up(sorted({r.split(":")[0] for r in rows}))  # kernels compiled or loaded before anything is timed
    bound = study_bound([po_bound_of(sc) for sc in scs])
    print(f"layouts {scs[0].episode}..{scs[-1].episode} ({len(scs)}); frontier {ref[:, 0].mean():.1f} s, "
          f"clairvoyant {ref[:, 1].mean():.1f} s, po_bound {bound:.1f} s")
    print("| planner | budget / decision | mean t_total s | paired Δ vs frontier | mean regret | share of gap closed | decisions / s (wall) | decisions / CPU s |")
    print("|---|---|---|---|---|---|---|---|")
    totals: dict = {}
    for row in rows:
        name, _, text = row.partition(":")
        budget = parse_budget(text) if text else None
        res = np.array([timed_episode(name, budget, sc) for sc in scs])
        totals.setdefault(text, []).append((name, res[:, 0]))
        d = res[:, 0] - ref[:, 0]
        ci = 1.96 * d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else float("nan")
        gap = ref[:, 0].mean() - bound
        share = f"{(ref[:, 0].mean() - res[:, 0].mean()) / gap:.1%}" if gap > 0 else ""
        print(f"| {name} | {text or 'default'} | {res[:, 0].mean():.1f} | {d.mean():+.1f} ±{ci:.1f} ({d.mean() / ref[:, 0].mean():+.1%}) | "
              f"{np.mean(res[:, 0] / ref[:, 1] - 1):.1%} | {share} | {res[:, 1].sum() / res[:, 2].sum():.1f} | "
              f"{res[:, 1].sum() / max(res[:, 3].sum(), 1e-9):.1f} |", flush=True)
    for text, runs in totals.items():
        for (a, ta), (b, tb) in zip(runs, runs[1:]):
            d = ta - tb
            ci = 1.96 * d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else float("nan")
            print(f"{a} - {b} at {text or 'default'}: paired {d.mean():+.1f} ±{ci:.1f} s", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--first", type=int, default=0, help="the first layout (episode index): a held-out set")
    ap.add_argument("--budget", default="300it", help="per decision: 300it or 0.05s")
    ap.add_argument("--set", action="append", default=None, help="pomcp parameters, k=v,k=v (repeatable: one variant each)")
    ap.add_argument("--cache", default=os.path.join(os.environ.get("TMPDIR", "/tmp"), "tidyplan-bench-explore.json"))
    ap.add_argument("--speed", action="store_true", help="simulations / s of the path-sight modes, then exit")
    ap.add_argument("--small-homes", action="store_true",
                    help="the small-home table (optimum, each planner, true regret), then exit")
    ap.add_argument("--homes", default="",
                    help="--small-homes: only the homes whose names start with these (comma separated)")
    ap.add_argument("--max-layouts", type=int, default=400,
                    help="--small-homes: layouts per home, else a sample (0: all)")
    ap.add_argument("--pomcp-layouts", type=int, default=150, help="--small-homes: the same for pomcp (0: all)")
    ap.add_argument("--table", action="store_true", help="the held-out table: frontier, tour, pomcp, pomdppy (--first defaults to 50)")
    ap.add_argument("--row", action="append", default=None, help="with --table: a row NAME:BUDGET (repeatable; default: "
                                                                  + ", ".join(TABLE_ROWS) + ")")
    args = ap.parse_args()
    if args.speed:
        speed()
        return
    if args.small_homes:
        small_homes(args.homes, args.max_layouts, args.pomcp_layouts)
        return
    if args.table:
        first = args.first or 50
        scs = load_instances(SCENARIO, episodes=first + args.episodes)[first:]
        table(scs, np.array(reference(scs, Path(args.cache))), args.row or list(TABLE_ROWS))
        return
    scs = load_instances(SCENARIO, episodes=args.first + args.episodes)[args.first:]
    ref = np.array(reference(scs, Path(args.cache)))
    budget = parse_budget(args.budget)
    for text in args.set or [""]:
        rows = np.array([episode("pomcp", parse_set(text), budget, sc) for sc in scs])
        d = rows[:, 0] - ref[:, 0]
        ci = 1.96 * d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else float("nan")
        rate = rows[1:, 2].sum() / rows[1:, 1].sum() if len(rows) > 1 else rows[:, 2].sum() / rows[:, 1].sum()
        print(f"{text or 'default'} @ {args.budget}: mean {rows[:, 0].mean():.1f} s, frontier {ref[:, 0].mean():.1f} s, "
              f"paired {d.mean():+.1f} ±{ci:.1f} s ({d.mean() / ref[:, 0].mean():+.1%}), "
              f"regret {np.mean(rows[:, 0] / ref[:, 1] - 1):.1%} (frontier {np.mean(ref[:, 0] / ref[:, 1] - 1):.1%}), "
              f"{rate:.1f} decisions/s", flush=True)


if __name__ == "__main__":
    main()
