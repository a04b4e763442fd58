"""Reproduce the seed paper's table and time the seed MDP solver."""

from __future__ import annotations

import statistics
import time
from typing import Any

from tidyplan.seed.baseline import seed_baseline
from tidyplan.seed.mdp import seed_value_iteration
from tidyplan.seed.scene import PAPER_SCENES, SeedScene


def time_seed(scene: SeedScene, repeats: int = 5) -> tuple[float, float, float]:
    """Time the seed MDP on ``scene``: ``(compile_s, median_solve_s, table_build_s)``.

    ``compile_s`` is the wall time of a first, warm-up call (tables, value iteration, policy,
    rollout); it contains the JIT compilation (or numba cache load) only if this process has not
    run the kernels yet.  Then ``repeats`` calls are timed: ``median_solve_s`` is the median time
    of value iteration + policy + rollout, ``table_build_s`` the median time to build the tables.
    """
    if repeats < 1:
        raise ValueError("repeats must be at least 1")
    t0 = time.perf_counter()
    seed_value_iteration(scene)
    compile_s = time.perf_counter() - t0
    runs = [seed_value_iteration(scene).stats for _ in range(repeats)]
    return (
        compile_s,
        statistics.median(s.seconds for s in runs),
        statistics.median(s.table_seconds for s in runs),
    )


def reproduce_paper() -> list[dict[str, Any]]:
    """Run both seed methods on the paper's two reference scenes.

    One row per scene: ``scene`` (label ``"(N, n, nT)"``), ``paper_baseline`` and ``paper_mdp``
    (published, rounded), ``seed_baseline`` and ``seed_mdp`` (this re-implementation's times, s),
    ``vi_sweeps``, ``vi_seconds`` (solve time after warm-up) and ``compile_seconds`` (the warm-up
    call's wall time: JIT compile or cache load, so it is large in the first row only).
    """
    rows = []
    for ps in PAPER_SCENES:
        t0 = time.perf_counter()
        seed_value_iteration(ps.scene)
        compile_s = time.perf_counter() - t0
        mdp = seed_value_iteration(ps.scene)
        base = seed_baseline(ps.scene)
        rows.append(
            {
                "scene": ps.label,
                "paper_baseline": ps.paper_baseline,
                "paper_mdp": ps.paper_mdp,
                "seed_baseline": base.time_s,
                "seed_mdp": mdp.time_s,
                "vi_sweeps": mdp.stats.sweeps,
                "vi_seconds": mdp.stats.seconds,
                "compile_seconds": compile_s,
            }
        )
    return rows
