"""Distance-field speed and greedy planning time (issue: foundation).

Run:  python benchmarks/bench_foundation.py
Prints cells settled per second of the jitted multi-source Dijkstra and the greedy baseline's
planning time (wall, after JIT warm-up) on 50x50/7, 100x100/40 and 200x200/100 objects.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

sys.path.insert(0, str(Path(__file__).parent))
import tidyplan as tp  # noqa: E402
from _instances import random_instances  # noqa: E402
from tidyplan.model.paths import dijkstra  # noqa: E402

SETTINGS = [(50, 7, 3), (100, 40, 20), (200, 100, 50)]


def field_speed(world: tp.World, repeats: int = 20) -> tuple[float, float]:
    """(cells settled per second, median seconds per field) for single-source fields."""
    free = world.enterable()
    dist = np.empty(world.n_cells)
    parent = np.empty(world.n_cells, dtype=np.int64)
    rng = np.random.default_rng(0)
    sources = rng.choice(np.flatnonzero(free), size=repeats)
    times, settled = [], 0
    for s in sources:
        t0 = time.perf_counter()
        settled += dijkstra(free, world.width, world.height, np.array([s]), np.zeros(1), dist, parent)
        times.append(time.perf_counter() - t0)
    return settled / sum(times), statistics.median(times)


def main() -> None:
    t0 = time.perf_counter()
    warm = random_instances(10, 2, 1)[0]
    tp.make_planner("greedy").plan(tp.CleanupMDP(tp.World.from_scenario(warm)))
    compile_s = time.perf_counter() - t0
    table = Table(title="distance fields and greedy planning (one core, after JIT warm-up)")
    for col in ("instance", "cells", "settled cells/s", "field ms", "greedy plan s (median of 3)", "greedy t_total s"):
        table.add_column(col, justify="right")
    for size, n, nt in SETTINGS:
        insts = random_instances(size, n, nt, seed=1, episodes=3, furniture=True)
        speed, field_s = field_speed(tp.World.from_scenario(insts[0]))
        plan_times, totals = [], []
        for sc in insts:
            world = tp.World.from_scenario(sc)
            mdp = tp.CleanupMDP(world)
            t1 = time.perf_counter()
            plan = tp.make_planner("greedy").plan(mdp)
            plan_times.append(time.perf_counter() - t1)
            totals.append(tp.simulate(world, plan.actions).t_total)
        table.add_row(f"{size}x{size} / {n} obj", f"{size * size}", f"{speed / 1e6:.1f} M", f"{field_s * 1e3:.2f}",
                      f"{statistics.median(plan_times):.3f}", f"{np.mean(totals):.1f}")
    console = Console(width=140)
    console.print(table)
    console.print(f"JIT warm-up (compile or cache load) before timing: {compile_s:.2f} s")


if __name__ == "__main__":
    main()
