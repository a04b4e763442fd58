"""Labelled RTDP: states touched against value iteration's full count, trials, seconds, proved optimal?

Run:  python benchmarks/bench_rtdp.py               (everything, a few minutes on one core)
      python benchmarks/bench_rtdp.py --quick       (golden files and the two 50x50 settings)
      python benchmarks/bench_rtdp.py --stochastic  (table 6 only)
      python benchmarks/bench_rtdp.py --budgets     (table 7 only: budgets kept, memory on huge floors)

Tables:
1. every golden file at the planner's defaults (heuristic "relaxed", default budget);
2. the heuristics compared on three golden files (60 s budget each);
3. random settings, several episodes each (50x50/7/3 is the "<= 10 % of VI" target; 50x50/16 and up
   are instances value iteration refuses for memory); where VI fits in memory it is run too and
   its optimum compared;
4. the limit of the default relaxed table (50x50/20/10), with and without a bigger table;
5. the numba value table against the Python-dict backend (same algorithm, same counts), and the
   table's hash against numba's typed.Dict;
6. stochastic dynamics (slip 0.1, grasp_fail 0.1): states touched against VI's full count, trials,
   seconds, proved?, and V(s0) against the exact expected-time solver (``solve_expected_values``);
7. (``--budgets``) seconds budgets kept: requested vs used wall seconds of ``plan``, worst of 3 seeds,
   for 0.05, 0.5 and 2 s on random floors up to 200x200 with 150 objects, and the 1000x1000/20 and
   2000x2000/20 floors at 2 s (seconds and peak RSS, each in a fresh process).
Times are wall seconds of ``plan`` after JIT warm-up, including the heuristic's tables; a shared
machine inflates them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numba as nb
import numpy as np
from numba import types
from numba.typed import Dict
from rich.console import Console
from rich.table import Table

sys.path.insert(0, str(Path(__file__).parent))
import tidyplan as tp  # noqa: E402
from _instances import random_instances  # noqa: E402
from tidyplan.search.heuristics import build_heuristic  # noqa: E402
import tidyplan.planners.rtdp.kernels as K  # noqa: E402
from tidyplan.planners.base import grace_seconds  # noqa: E402
from tidyplan.planners.rtdp.planner import RTDPPlanner  # noqa: E402
from tidyplan.planners.vi.stochastic import solve_expected_values  # noqa: E402

GOLDEN = Path(__file__).parent.parent / "tests" / "data" / "golden"
FIGURES = {f["file"]: f for f in json.loads((GOLDEN / "figures.json").read_text())}
VI_MAX_STATES = 20_000_000  # run value iteration as a cross-check only below this


def run(sc: tp.Scenario, planner: RTDPPlanner, budget=None) -> dict:
    world = tp.World.from_scenario(sc)
    mdp = tp.CleanupMDP(world)
    t0 = time.perf_counter()
    plan = planner.plan(mdp, budget)
    wall = time.perf_counter() - t0
    res = tp.simulate(world, plan.actions)
    out = dict(plan.stats, optimal=plan.optimal, wall=wall, t_total=res.t_total, mdp=mdp)
    return out


def vi_check(mdp: tp.CleanupMDP, t_total: float) -> str:
    """'=' when exact value iteration's optimum equals the RTDP plan's time, else the difference."""
    try:
        plan = tp.make_planner("vi").plan(mdp)
    except (tp.PlannerRefusedError, tp.UnknownPlannerError) as exc:
        return f"({type(exc).__name__})"
    d = tp.simulate(mdp.world, plan.actions).t_total - t_total
    return "=" if abs(d) < 1e-6 else f"{d:+.6f}"


def golden_table() -> Table:
    t = Table(title="rtdp on the golden files (defaults: heuristic relaxed, epsilon 1e-6)")
    for col in ("file", "N/n/toss", "VI states", "touched", "touched %", "trials", "backups", "h0 gap s",
                "plan s", "optimal", "t_total - exact"):
        t.add_column(col, justify="right")
    for name, f in FIGURES.items():
        r = run(tp.load_instances(GOLDEN / name)[0], RTDPPlanner())
        gap = f["exact_t_total"] - r["h0"]
        t.add_row(name, f"{f['N']}/{f['n_obj']}/{f['n_toss']}", f"{r['vi_states']:,}", f"{r['states_touched']:,}",
                  f"{100 * r['touched_fraction']:.3f}", str(r["trials"]), f"{r['backups']:,}",
                  f"{gap if abs(gap) > 1e-6 else 0.0:.3f}", f"{r['wall']:.3f}", str(r["optimal"]),
                  f"{r['t_total'] - f['exact_t_total']:+.1e}")
    return t


def heuristic_table() -> Table:
    t = Table(title="heuristics compared (budget 60 s each)")
    for col in ("file", "heuristic", "h0 s", "touched", "touched %", "trials", "backups", "plan s", "optimal",
                "lower bound s", "t_total s"):
        t.add_column(col, justify="right")
    for name in ("golden-06.yaml", "golden-08.yaml", "golden-11.yaml"):
        sc = tp.load_instances(GOLDEN / name)[0]
        for h in ("zero", "max_leg", "relaxed"):
            r = run(sc, RTDPPlanner(heuristic=h), tp.Budget(seconds=60))
            t.add_row(name, h, f"{r['h0']:.2f}", f"{r['states_touched']:,}", f"{100 * r['touched_fraction']:.2f}",
                      str(r["trials"]), f"{r['backups']:,}", f"{r['wall']:.2f}", str(r["optimal"]),
                      f"{r['lower_bound']:.3f}", f"{r['t_total']:.3f}")
    return t


def random_table(settings) -> Table:
    t = Table(title="rtdp on random instances (seed 0; per setting: all episodes)")
    for col in ("setting", "episodes", "proved", "VI states", "touched median / max", "max touched %",
                "trials median / max", "plan s median / max", "heuristic s max", "vs greedy", "VI agrees"):
        t.add_column(col, justify="right")
    for size, n, nt, furniture, episodes in settings:
        rows = []
        for sc in random_instances(size, n, nt, seed=0, episodes=episodes, furniture=furniture):
            r = run(sc, RTDPPlanner())
            g = tp.simulate(r["mdp"].world, tp.make_planner("greedy").plan(r["mdp"]).actions).t_total
            r["gain"] = 1 - r["t_total"] / g
            r["vi"] = vi_check(r["mdp"], r["t_total"]) if r["vi_states"] <= VI_MAX_STATES else "-"
            rows.append(r)
        touched = [r["states_touched"] for r in rows]
        trials = [r["trials"] for r in rows]
        walls = [r["wall"] for r in rows]
        vi = {r["vi"] for r in rows}
        t.add_row(f"{size}x{size}/{n}/{nt}" + (" furniture" if furniture else ""), str(len(rows)),
                  str(sum(r["optimal"] for r in rows)), f"{rows[0]['vi_states']:,}",
                  f"{int(statistics.median(touched)):,} / {max(touched):,}",
                  f"{100 * max(r['touched_fraction'] for r in rows):.2g}",
                  f"{int(statistics.median(trials))} / {max(trials)}",
                  f"{statistics.median(walls):.2f} / {max(walls):.2f}",
                  f"{max(r['heuristic_s'] for r in rows):.2f}",
                  f"-{100 * statistics.mean(r['gain'] for r in rows):.1f} %",
                  ", ".join(sorted(vi)))
    return t


def limit_table() -> Table:
    """Past the default relaxed-table size (2^25 entries) the heuristic falls back to max_leg."""
    t = Table(title="the limit: 50x50/20/10 (relaxed table 2^20 x |post cells| entries)")
    for col in ("relaxed tables", "heuristic built", "table MB", "heuristic s", "touched", "trials", "plan s",
                "optimal", "lower bound s", "t_total s", "plan from"):
        t.add_column(col, justify="right")
    sc = random_instances(50, 20, 10, seed=0, episodes=1)[0]
    mdp = tp.CleanupMDP(tp.World.from_scenario(sc))
    t0 = time.perf_counter()
    big = build_heuristic(mdp, "relaxed", max_entries=1 << 28)
    big_s = time.perf_counter() - t0
    for label, planner, budget, h_s in (("default (2^25), 30 s budget", RTDPPlanner(), tp.Budget(seconds=30), None),
                                        ("max_entries=2^28", RTDPPlanner(heuristic=big), None, big_s)):
        r = run(sc, planner, budget)
        t.add_row(label, r["heuristic"], f"{big.H.nbytes / 2**20:.0f}" if h_s else "-",
                  f"{h_s if h_s else r['heuristic_s']:.2f}", f"{r['states_touched']:,}", str(r["trials"]),
                  f"{r['wall'] + (h_s or 0):.2f}", str(r["optimal"]), f"{r['lower_bound']:.2f}", f"{r['t_total']:.2f}",
                  r["plan_source"])
    return t


def backend_table() -> Table:
    t = Table(title="value table: numba open-addressing arrays vs Python dict (same LRTDP, heuristic max_leg)")
    for col in ("file", "touched", "backups", "numba s", "python s", "speed-up"):
        t.add_column(col, justify="right")
    for name in ("golden-03.yaml", "golden-07.yaml", "golden-10.yaml"):
        sc = tp.load_instances(GOLDEN / name)[0]
        a = run(sc, RTDPPlanner(heuristic="max_leg"))
        b = run(sc, RTDPPlanner(heuristic="max_leg", backend="python"))
        assert a["states_touched"] == b["states_touched"] and a["backups"] == b["backups"]
        t.add_row(name, f"{a['states_touched']:,}", f"{a['backups']:,}", f"{a['wall']:.3f}", f"{b['wall']:.3f}",
                  f"{b['wall'] / a['wall']:.0f}x")
    return t


@nb.njit(cache=True)
def _typed_dict_ns(keys):
    d = Dict.empty(key_type=types.int64, value_type=types.int64)
    for i in range(len(keys)):
        d[keys[i]] = i
    acc = 0
    for i in range(len(keys)):
        acc += d[keys[i]]
    return acc


@nb.njit(cache=True)
def _table_ns(keys):
    T = K.new_table(len(keys))
    for i in range(len(keys)):
        K._insert(T, keys[i], 0.0, np.uint8(0))
    acc = 0
    for i in range(len(keys)):
        acc += K.find(T, keys[i])
    return acc


def hash_table() -> Table:
    """Insert then look up 1M packed state keys (50x50, 16 objects) in numba: typed.Dict vs the table."""
    rng = np.random.default_rng(0)
    m = 1_200_000
    keys = (rng.integers(0, 1 << 16, m) << 19) | (rng.integers(0, 8, m) << 12) | rng.integers(0, 2500, m)
    keys = np.unique(keys)[:1_000_000]
    rng.shuffle(keys)
    t = Table(title="1M packed state keys, insert + lookup, inside numba (CPU seconds)")
    for col in ("store", "seconds", "ns per key"):
        t.add_column(col, justify="right")
    for name, fn in (("numba typed.Dict", _typed_dict_ns), ("rtdp table (open addressing, arrays)", _table_ns)):
        fn(keys[:10])
        c0 = time.process_time()
        fn(keys)
        dt = time.process_time() - c0
        t.add_row(name, f"{dt:.3f}", f"{dt / len(keys) * 1e9:.0f}")
    return t


def stochastic_table(budget_s: float = 120.0) -> Table:
    """Every golden file and ten 25x25/5/2 random instances under slip 0.1, grasp_fail 0.1."""
    t = Table(title=f"rtdp under slip 0.1, grasp_fail 0.1 (budget {budget_s:.0f} s each; "
                    "VI = the exact expected-time solve)")
    for col in ("instance", "VI states", "touched", "touched %", "trials", "backups", "plan s", "proved",
                "V(s0) s", "V - V_vi rel", "h0 short %", "vi s"):
        t.add_column(col, justify="right")
    noise = tp.Dynamics(slip=0.1, grasp_fail=0.1)
    cases = [(name, tp.load_instances(GOLDEN / name)[0]) for name in FIGURES]
    cases += [(f"25x25/5/2 #{i}", sc) for i, sc in enumerate(random_instances(25, 5, 2, seed=0, episodes=10))]
    for label, sc in cases:
        mdp = tp.CleanupMDP(tp.World.from_scenario(dataclasses.replace(sc, dynamics=noise)))
        t0 = time.perf_counter()
        exact = solve_expected_values(mdp).value(mdp.initial_state)
        vi_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        st = RTDPPlanner().plan(mdp, tp.Budget(seconds=budget_s)).stats
        wall = time.perf_counter() - t0
        t.add_row(label, f"{st['vi_states']:,}", f"{st['states_touched']:,}", f"{100 * st['touched_fraction']:.1f}",
                  f"{st['trials']:,}", f"{st['backups']:,}", f"{wall:.2f}", str(st["solved"]), f"{st['value']:.3f}",
                  f"{(st['value'] - exact) / exact:+.1e}", f"{100 * (1 - st['h0'] / exact):.1f}", f"{vi_s:.2f}")
    return t


BUDGET_SETTINGS = [(50, 15), (100, 40), (200, 40), (200, 100), (200, 150)]
BUDGETS = (0.05, 0.5, 2.0)


def budget_table(seeds=(0, 1, 2)) -> Table:
    """Requested vs used wall seconds of ``plan`` (after warm-up), worst of the seeds."""
    t = Table(title="seconds budgets kept (worst of 3 seeds; allowed = s + grace_seconds(s))")
    for col in ("floor/objects", "budget s", "allowed s", "worst used s", "kept", "trials max", "what was cut",
                "plan from"):
        t.add_column(col, justify="right")
    for size, n in BUDGET_SETTINGS:
        worlds = [tp.CleanupMDP(tp.World.from_scenario(random_instances(size, n, n // 2, seed=sd)[0]))
                  for sd in seeds]
        for b in BUDGETS:
            used, trials, cuts, sources, refused = [], [], set(), set(), ""
            for mdp in worlds:
                mdp = tp.CleanupMDP(mdp.world)  # fresh caches per run
                t0 = time.perf_counter()
                try:
                    plan = RTDPPlanner().plan(mdp, tp.Budget(seconds=b))
                except tp.PlannerRefusedError as exc:
                    used.append(time.perf_counter() - t0)
                    refused = str(exc).split(";")[0].split("(")[0].strip()[:48]
                    continue
                used.append(time.perf_counter() - t0)
                tp.simulate(mdp.world, plan.actions)
                trials.append(plan.stats["trials"])
                cuts.update(c.split(" (")[0] for c in plan.stats["budget"]["cut"])
                sources.add(plan.stats["plan_source"])
            allowed = b + grace_seconds(b)
            t.add_row(f"{size}x{size}/{n}", f"{b:g}", f"{allowed:.3f}", f"{max(used):.3f}",
                      "yes" if max(used) <= allowed else "NO", str(max(trials)) if trials else "-",
                      "; ".join(sorted(cuts)) or ("refused: " + refused if refused else "-"),
                      ", ".join(sorted(sources)) or "-")
    return t


def one_big(size: int, n: int, seconds: float, max_memory: float) -> dict:
    """One plan on a huge random floor in this process: wall seconds and peak RSS."""
    from tidyplan.study.warmup import warm_up

    warm_up(["rtdp", "greedy"])
    sc = random_instances(size, n, n // 2, seed=0)[0]
    mdp = tp.CleanupMDP(tp.World.from_scenario(sc))
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    t0 = time.perf_counter()
    out = {"floor": f"{size}x{size}/{n}", "budget_s": seconds, "max_memory": max_memory, "rss_before": rss0}
    try:
        plan = RTDPPlanner(max_memory=max_memory).plan(mdp, tp.Budget(seconds=seconds))
        out.update(result=plan.stats["plan_source"], cut=plan.stats["budget"]["cut"], trials=plan.stats["trials"])
    except tp.PlannerRefusedError as exc:
        out.update(result="refused", message=str(exc))
    out["used_s"] = time.perf_counter() - t0
    out["peak_rss"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return out


def big_table() -> Table:
    t = Table(title="huge floors at 2 s (each in a fresh process; RSS includes the World and numba)")
    for col in ("floor/objects", "max_memory GB", "result", "used s", "RSS before plan GB", "peak RSS GB", "message"):
        t.add_column(col, justify="right")
    for size, n, mm in ((1000, 20, 2e9), (2000, 20, 2e9), (1000, 20, 8e9)):
        cmd = [sys.executable, __file__, "--one-big", f"{size},{n},2,{mm}"]
        r = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True, env=os.environ).stdout
                       .strip().splitlines()[-1])
        msg = r.get("message", "; ".join(r.get("cut", [])))
        t.add_row(r["floor"], f"{mm / 1e9:g}", r["result"], f"{r['used_s']:.3f}", f"{r['rss_before'] / 1e9:.2f}",
                  f"{r['peak_rss'] / 1e9:.2f}", msg[:110])
    return t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="golden files and the two 50x50 settings only")
    ap.add_argument("--stochastic", action="store_true", help="the stochastic table (6) only")
    ap.add_argument("--budgets", action="store_true", help="table 7 only: seconds budgets kept, memory on huge floors")
    ap.add_argument("--one-big", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one_big:
        size, n, sec, mm = args.one_big.split(",")
        print(json.dumps(one_big(int(size), int(n), float(sec), float(mm))))
        return
    console = Console(width=200)
    t0 = time.perf_counter()
    warm = tp.load_instances(GOLDEN / "golden-00.yaml")[0]
    run(warm, RTDPPlanner())  # JIT warm-up
    run(warm, RTDPPlanner(backend="python"))
    run(dataclasses.replace(warm, dynamics=tp.Dynamics(slip=0.1, grasp_fail=0.1)), RTDPPlanner())
    solve_expected_values(tp.CleanupMDP(tp.World.from_scenario(dataclasses.replace(
        warm, dynamics=tp.Dynamics(slip=0.1, grasp_fail=0.1)))))
    console.print(f"JIT warm-up (compile or cache load): {time.perf_counter() - t0:.1f} s")
    if args.budgets:
        from tidyplan.study.warmup import warm_up

        warm_up(["rtdp", "greedy"])
        console.print(f"uptime: {os.popen('uptime').read().strip()}")
        console.print(budget_table())
        console.print(big_table())
        console.print(f"uptime: {os.popen('uptime').read().strip()}")
        return
    if args.stochastic:
        console.print(stochastic_table())
        return
    console.print(golden_table())
    if not args.quick:
        console.print(heuristic_table())
    settings = [(50, 7, 3, False, 5), (50, 16, 8, False, 3)]
    if not args.quick:
        settings = [(25, 5, 2, False, 10), (50, 7, 3, False, 10), (50, 7, 3, True, 10), (50, 16, 8, False, 5),
                    (50, 16, 8, True, 5), (50, 18, 9, False, 3), (100, 16, 8, True, 3), (100, 18, 9, True, 2),
                    (20, 16, 8, True, 5)]
    console.print(random_table(settings))
    if not args.quick:
        console.print(limit_table())
        console.print(backend_table())
        console.print(hash_table())
        console.print(stochastic_table())


if __name__ == "__main__":
    main()
