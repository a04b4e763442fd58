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


#: The held-out table's rows: (planner, per-decision budget; "" = the planner's own default).
TABLE_ROWS = ("frontier:", "tour:", "pomcp:300it", "pomcp:0.05s", "pomdppy:0.05s", "pomcp:30it", "pomdppy:30it")


def po_bound_of(sc):
    """The lower bound on the expected t_total of layout ``sc`` for the share-of-gap column, or
    None while no bound is wired in (issue 23 item 2, ``po_bound``: the lead connects it here)."""
    return None


def timed_episode(name: str, budget, sc) -> tuple[float, int, float, float]:
    """(t_total, decisions, controller wall s, controller CPU s) of one episode of ``name``."""
    ctl = make_planner(name).observing_controller(map_world(sc), sc.observe, budget)
    t0, c0 = time.perf_counter(), time.process_time()
    r = run_po_episode(World.from_scenario(sc), ctl, np.random.default_rng(sc.mc_seed), planner=name)
    return r.t_total, r.replans, time.perf_counter() - t0, time.process_time() - c0


def table(scs: list, ref: np.ndarray, rows: list[str]) -> None:
    """Print the held-out table (see the module docstring): per row mean t_total, the paired
    difference to frontier with its 95% CI, the mean regret, the share of frontier's gap to
    ``po_bound_of`` closed (blank until it is wired in) and decisions / s (wall, CPU); then, per
    budget that two planners ran at, their paired difference."""
    from tidyplan.study.warmup import warm_up

    warm_up(sorted({r.split(":")[0] for r in rows}))  # kernels compiled or loaded before anything is timed
    bounds = [po_bound_of(sc) for sc in scs]
    print(f"layouts {scs[0].episode}..{scs[-1].episode} ({len(scs)}); frontier {ref[:, 0].mean():.1f} s, "
          f"clairvoyant {ref[:, 1].mean():.1f} s")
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
        share = ""
        if all(b is not None for b in bounds):
            gap = ref[:, 0].mean() - np.mean(bounds)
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
    ap.add_argument("--table", action="store_true", help="the held-out table: frontier, tour, pomcp, pomdppy (--first defaults to 50)")
    ap.add_argument("--row", action="append", default=None, help="with --table: a row NAME:BUDGET (repeatable; default: "
                                                                  + ", ".join(TABLE_ROWS) + ")")
    args = ap.parse_args()
    if args.speed:
        speed()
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
