"""Compile (or load from numba's disk cache) every kernel before anything is timed.

Compiling is never planning: a study calls ``warm_up`` in each process that will time runs
(in this process, in every local pool worker and on every Dask worker) before its first timed
run, so ``plan_s`` and every seconds budget cover planning alone.

Warm-up runs each built-in planner through the same code as a real run (``runner.execute``) on
tiny instances that reach each of its code paths: the exact and the at-scale models, the exact
DP and the LNS search, and closed loop under noise. Kernels are compiled with ``cache=True``, so
numba keeps them in ``__pycache__`` beside the installed modules (or in ``NUMBA_CACHE_DIR``); the
first run after an install or upgrade compiles them (about a minute or two on a 2-core machine),
later processes load them in a few seconds. ``tidyplan warmup`` does this ahead of time.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Iterable, Optional

from tidyplan.model.dynamics import DETERMINISTIC, Dynamics
from tidyplan.model.scenario import ObjectSpec, Scenario

#: Built-in planners and the parameter sets that reach their code paths on tiny floors.
_VARIANTS: dict[str, tuple[dict, ...]] = {
    "greedy": ({},),
    "vi": ({},),
    "rtdp": ({},),
    "ordering": ({}, {"exact_max_s": 0.0}, {"exact_max_s": 0.0, "prove": True}),
    "mcts": ({}, {"model": "static"}),
    "frontier": ({},),
    "frontier_ordering": ({}, {"exact_max_s": 0.0}),
    "coverage": ({}, {"exact_max_s": 0.0}),
    "pomcp": ({},),
}
#: Planners that act under observe: also warm up on a tiny partially observed floor.
_OBSERVING = ("frontier", "frontier_ordering", "coverage", "pomcp")
#: Planners whose warm-up is skipped unless named (they load an optional library and compile nothing).
_OPTIONAL = ("ortools", "lkh")

_done: set[tuple[str, bool]] = set()


def _tiny(n_objects: int, size: int, dynamics: Dynamics = DETERMINISTIC) -> Scenario:
    """A small furnished floor with ``n_objects`` objects, half of them tossed."""
    objs = []
    cells = [(x, y) for y in range(1, size - 1, 2) for x in range(2, size - 1, 3)]
    for i in range(n_objects):
        objs.append(ObjectSpec(cells[i], "toss" if i % 2 else "place", "bin" if i % 2 else "box", f"o{i}"))
    return Scenario(width=size, height=size, start=(0, 0), receptacles=(("bin", (size - 1, 0)), ("box", (0, size - 1))),
                    objects=tuple(objs), obstacles=((1, size // 2), (2, size // 2)), name="warmup",
                    dynamics=dynamics, mc_episodes=1 if dynamics.deterministic else 2)


def _tasks(planners: Iterable[str]):
    from tidyplan.study.runner import RunTask

    small = _tiny(3, 9)
    many = _tiny(18, 16)
    noisy = _tiny(3, 9, Dynamics(slip=0.1, grasp_fail=0.1, toss_miss=0.0))
    for name in planners:
        for params in _VARIANTS.get(name, ({},)):
            budget = {"iterations": 50, "seconds": None} if name in ("mcts", "ordering", "rtdp", "ortools") else None
            for sc in (small, many) if params else (small, noisy):
                yield RunTask(sc, name, name, dict(params), budget, "warmup")
        if name in _OBSERVING:
            from dataclasses import replace

            from tidyplan.model.observe import Observe

            yield RunTask(replace(small, observe=Observe(radius=2)), name, name, {}, None, "warmup")


def needs_compiling() -> bool:
    """True when numba's cache holds no compiled kernels for tidyplan yet (a cold first run)."""
    root = Path(os.environ.get("NUMBA_CACHE_DIR") or Path(__file__).parent)
    return not any(root.rglob("*.nbi"))


def warm_up(planners: Optional[Iterable[str]] = None) -> float:
    """Compile or load the kernels the named planners use (default: every built-in); returns seconds.

    Idempotent within a process. Planners that are not built in are not run (their own
    kernels compile on their first call; a plug-in that compiles should warm itself up)."""
    from tidyplan.errors import PlannerRefusedError, TidyplanError
    from tidyplan.study.runner import execute

    names = list(_VARIANTS) if planners is None else [p for p in dict.fromkeys(planners)
                                                      if p in _VARIANTS or p in _OPTIONAL]
    t0 = time.perf_counter()
    for task in _tasks(names):
        key = (task.planner + repr(sorted(task.params.items())), task.scenario.dynamics.deterministic)
        if key in _done:
            continue
        try:
            execute(task)
        except (PlannerRefusedError, TidyplanError, ImportError):
            pass  # a planner that declines the tiny floor or lacks its optional library compiles nothing
        _done.add(key)
    return time.perf_counter() - t0


COLD_ESTIMATE_S = 120
