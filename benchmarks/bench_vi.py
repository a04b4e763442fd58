"""Exact value iteration (``vi``): speed and peak memory up a ladder of instance sizes.

Run:  python benchmarks/bench_vi.py [--quick]

For each rung (random instances from ``_instances.random_instances``: square floor, 4 random
receptacles, no obstacles, seed 0) it prints the state count, the size estimate ``vi`` checks before
allocating, the planning time of ``method="layered"`` (whole ``plan()``: solve and plan extraction,
after JIT warm-up, best of 3 below 10 M states, else one run), its peak memory, and the same for
``method="sweep"`` on the small rungs (its time grows with states x sweeps). Peak memory, measured
in a fresh process per rung that has only warmed up on a tiny instance, is the
growth of the process's resident-set high-water mark (``VmHWM``, which ``getrusage`` reports as
``ru_maxrss``) over the resident set before the call, after resetting the mark through
``/proc/self/clear_refs``; where that reset is unavailable the tracemalloc peak is shown instead.
Everything runs pinned to one core (numba kernels here are single-threaded anyway).

The JIT cost is reported separately: a subprocess with an empty ``NUMBA_CACHE_DIR`` (cold compile),
one with the on-disk cache (cache load), both against the warm call on the (50, 7, 3) instance.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numba
import numpy as np
from rich.console import Console
from rich.table import Table

sys.path.insert(0, str(Path(__file__).parent))
import tidyplan as tp  # noqa: E402
from _instances import random_instances  # noqa: E402
from tidyplan.planners.vi.planner import estimate_size  # noqa: E402
from tidyplan.study.resources import reset_peak  # noqa: E402

# (side, objects, toss); the last rung is over 2 GB and shows the refusal.
LADDER = [(25, 5, 2), (50, 7, 3), (50, 9, 3), (100, 9, 3), (100, 11, 3), (150, 11, 3), (200, 11, 3)]
QUICK = LADDER[:3]
SWEEP_MAX_STATES = 1_000_000  # sweep only up to (50, 7, 3): it runs hundreds of full sweeps
TARGET = (50, 7, 3)
ISSUE_REFERENCE = ("issue reference on (50, 7, 3): pymdptoolbox value iteration 39.5 s, "
                   "plain-Python layered solver 3.3 s")


def _status_kb(key: str) -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    raise KeyError(key)


def peak_mb(fn) -> tuple[float, str]:
    """Peak extra memory of ``fn()`` in MB (1e6 bytes, as the estimate) and how it was measured."""
    if reset_peak():
        before = _status_kb("VmRSS")
        fn()
        return (_status_kb("VmHWM") - before) * 1024 / 1e6, "rss"
    tracemalloc.start()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 1e6, "tracemalloc"


def memory_probe(side: int, n: int, nt: int, method: str) -> None:
    """Subprocess body: peak memory of one plan() in a process that has only warmed up on a tiny
    instance (a warm process would reuse freed heap and hide the growth)."""
    tp.make_planner("vi", method=method).plan(instance(6, 2, 1))
    mdp = instance(side, n, nt)
    planner = tp.make_planner("vi", method=method)
    mb, how = peak_mb(lambda: planner.plan(mdp))
    print(f"{mb} {how}")


def measure_memory(side: int, n: int, nt: int, method: str) -> tuple[float, str]:
    res = subprocess.run([sys.executable, __file__, "--memory-probe", str(side), str(n), str(nt), method],
                         capture_output=True, text=True, check=True)
    mb, how = res.stdout.split()
    return float(mb), how


def timed(fn, repeats: int) -> tuple[float, float, object]:
    """(best wall seconds, CPU seconds of that run, last result) over ``repeats`` calls."""
    best, cpu, out = float("inf"), float("inf"), None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall = time.perf_counter() - t0
        if wall < best:
            best, cpu = wall, time.process_time() - c0
    return best, cpu, out


def instance(side: int, n: int, nt: int) -> tp.CleanupMDP:
    return tp.CleanupMDP(tp.World.from_scenario(random_instances(side, n, nt, seed=0)[0]))


def jit_probe() -> None:
    """Subprocess body: first and warm call on the target instance, printed as two floats."""
    mdp = instance(*TARGET)
    planner = tp.make_planner("vi")
    t0 = time.perf_counter()
    planner.plan(mdp)
    first = time.perf_counter() - t0
    warm, _, _ = timed(lambda: planner.plan(mdp), 3)
    print(f"{first} {warm}")


def jit_costs() -> tuple[float, float, float]:
    """(cold compile first call, cached first call, warm call) in seconds, each in a fresh process."""
    env = dict(os.environ)
    out = []
    with tempfile.TemporaryDirectory() as cache:
        for cache_dir in (cache, cache):  # the first run fills the empty cache, the second loads it
            env["NUMBA_CACHE_DIR"] = cache_dir
            res = subprocess.run([sys.executable, __file__, "--jit-probe"], env=env, capture_output=True, text=True,
                                 check=True)
            out.append([float(v) for v in res.stdout.split()])
    return out[0][0], out[1][0], out[1][1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="only the three smallest rungs")
    ap.add_argument("--jit-probe", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--memory-probe", nargs=4, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    if args.jit_probe:
        jit_probe()
        return
    if args.memory_probe:
        side, n, nt, method = args.memory_probe
        memory_probe(int(side), int(n), int(nt), method)
        return
    tp.make_planner("vi").plan(instance(10, 3, 1))  # JIT warm-up (or cache load)
    tp.make_planner("vi", method="sweep").plan(instance(10, 3, 1))
    console = Console(width=160)
    table = Table(title="vi on random instances (one core, after JIT warm-up)")
    for col in ("(side, objects, toss)", "states", "estimate MB", "layered s (cpu s)", "layered peak MB",
                "t_total s", "sweep s", "sweeps", "sweep peak MB", "paper layered t_total s"):
        table.add_column(col, justify="right")
    how, refusal = set(), None
    for side, n, nt in (QUICK if args.quick else LADDER):
        mdp = instance(side, n, nt)
        states, nbytes = estimate_size(mdp.world)
        label = f"({side}, {n}, {nt})"
        layered = tp.make_planner("vi")
        try:
            secs, cpu, plan = timed(lambda: layered.plan(mdp), 3 if states < 10_000_000 else 1)
        except tp.PlannerRefusedError as exc:
            table.add_row(label, f"{states:,}", f"{nbytes / 1e6:,.0f}", "refused", "", "", "", "", "", "")
            refusal = str(exc)
            continue
        mb, m = measure_memory(side, n, nt, "layered")
        how.add(m)
        t_opt = tp.simulate(mdp.world, plan.actions).t_total
        assert abs(t_opt - plan.stats["value"]) < 1e-6
        paper = tp.make_planner("vi", reward="paper").plan(mdp)
        t_paper = tp.simulate(mdp.world, paper.actions).t_total
        row = [label, f"{states:,}", f"{nbytes / 1e6:,.1f}", f"{secs:.3f} ({cpu:.3f})", f"{mb:,.1f}", f"{t_opt:.2f}"]
        if states <= SWEEP_MAX_STATES:
            sweeper = tp.make_planner("vi", method="sweep")
            s_secs, _, s_plan = timed(lambda: sweeper.plan(mdp), 1)
            s_mb, m = measure_memory(side, n, nt, "sweep")
            how.add(m)
            assert abs(tp.simulate(mdp.world, s_plan.actions).t_total - t_opt) < 1e-6
            row += [f"{s_secs:.3f}", f"{s_plan.stats['sweeps']}", f"{s_mb:,.1f}"]
        else:
            row += ["(skipped)", "", ""]
        row.append(f"{t_paper:.2f} ({100 * (t_paper - t_opt) / t_opt:+.1f}%)")
        table.add_row(*row)
    console.print(table)
    console.print(f"MB = 1e6 bytes; peak MB: {' / '.join(sorted(how))}: one plan() in a fresh process "
                  "warmed up on a tiny instance "
                  "(rss = growth of VmHWM over VmRSS before the call, after resetting the high-water mark)")
    console.print(f"sweep runs only up to {SWEEP_MAX_STATES:,} states; paper: reward='paper', gamma=0.9, "
                  "the shaped plan's simulated time and its excess over the optimum")
    if refusal:
        console.print(f"refusal: {refusal}")
    console.print(ISSUE_REFERENCE)
    console.print(f"load average while running (1, 5, 15 min): {', '.join(f'{v:.2f}' for v in os.getloadavg())} "
                  f"on {os.cpu_count()} CPUs; numba {numba.__version__}, numpy {np.__version__}")
    cold, cached, warm = jit_costs()
    console.print(f"JIT on {TARGET}: first call with an empty numba cache {cold:.2f} s (compile), "
                  f"first call with the on-disk cache {cached:.2f} s, warm call {warm:.3f} s")


if __name__ == "__main__":
    main()
