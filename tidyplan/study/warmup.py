"""Compile (or load from numba's disk cache) every kernel before anything is timed.

Compiling is never planning, and neither is loading a compiled kernel from the cache (seconds for
a few hundred kernels): a study calls ``warm_up`` in each process that will time runs (in this
process, in every local pool worker and on every Dask worker) before its first timed run, so
``plan_s`` and every seconds budget cover planning alone.

Warm-up runs every built-in planner (the registry's, so a new one is not forgotten) through the
same code as a real run (``runner.execute``), in every mode it acts in: fully observed, under
noise, and, for the planners with an ``observing_controller``, under ``observe:`` with and without
noise; each of its parameter sets in ``WARMUP_PARAMS`` on tiny floors that reach its code paths
(the exact and the at-scale models, the exact DP and the LNS search). Kernels are compiled with
``cache=True``: numba keeps them in ``NUMBA_CACHE_DIR`` if set, else in ``__pycache__`` beside each
module (or in a user-wide folder when that is not writable). The first run after an install or
upgrade compiles them (about two minutes of CPU), later processes load them in seconds.
``tidyplan warmup`` does this ahead of time; ``on_first_compile`` lets the command line say so
exactly when numba starts compiling, never when it only loads.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, replace
from typing import Callable, Iterable, Optional

from tidyplan.model.dynamics import DETERMINISTIC, Dynamics
from tidyplan.model.scenario import ObjectSpec, Scenario

#: Per built-in planner, the parameter sets that reach its code paths on tiny floors. Every
#: built-in planner needs an entry (a test checks this table against the registry).
WARMUP_PARAMS: dict[str, tuple[dict, ...]] = {
    "greedy": ({},),
    "vi": ({},),
    "rtdp": ({},),
    "ordering": ({}, {"exact_max_s": 0.0}, {"exact_max_s": 0.0, "prove": True},
                 # the port Lagrangian (the bound above 200 jobs), and the octile bound (no static model)
                 {"exact_max_s": 0.0, "bound": "lagrangian"}, {"exact_max_s": 0.0, "max_memory": 1e5}),
    "mcts": ({}, {"model": "static"}),
    "frontier": ({},),
    "frontier_ordering": ({}, {"exact_max_s": 0.0}),
    "coverage": ({}, {"exact_max_s": 0.0}),
    "tour": ({}, {"exact_max_s": 0.0}),
    "pomcp": ({},),
    "po_vi": ({},),  # its quiet-field kernel on the small floors; refuses the 9x9 floor (a refused record)
    "ortools": ({},),
    "lkh": ({"max_trials": 5},),
    "pyvrp": ({},),  # refuses single-robot floors (a refused record); fleets only  # 49 runs of the warm-up's 50 iterations: keep them short
    "pomdppy": ({},),
}
#: Built-in planners warmed only when named: they load an optional library (and compile nothing
#: of their own, or, for pomdppy, only pomcp's model kernels).
OPTIONAL = ("ortools", "lkh", "pomdppy", "pyvrp")
#: The modes a run can be in; ``planner_modes`` says which of them a planner acts in.
MODES = ("plain", "noise", "observe", "observe+noise")
#: Planners whose kernels do not change with the floor's size: no warm-up on the many-object floor
#: (measured: rtdp there compiles nothing new and spends seconds building its heuristic).
_ONE_SIZE = ("rtdp",)
#: The budget of every warm-up run: a few iterations reach the same kernels as a long search.
_BUDGET = {"iterations": 50, "seconds": None}
#: CPU seconds a cold warm-up of every built-in planner takes (measured: 120 s of CPU, numba 0.68; the
#: notice says it; the wall time is longer on a busy machine).
COLD_ESTIMATE_S = 120

_done: set[tuple] = set()


@dataclass(frozen=True)
class WarmupTask:
    """One warm-up run: ``key`` = (planner, parameters, mode, floor) says what it covers."""

    key: tuple
    task: object  # a study.runner.RunTask


def builtin_planners() -> list[str]:
    """The registry's planners defined in tidyplan itself (plug-ins excluded), sorted."""
    from tidyplan.planners.base import _REGISTRY, available_planners

    available_planners()  # registers the built-ins
    return sorted(n for n, cls in _REGISTRY.items() if cls.__module__.split(".")[0] == "tidyplan")


def planner_modes(name: str) -> tuple[str, ...]:
    """The modes planner ``name`` acts in: plain and noise always, observe ones with an ``observing_controller``."""
    from tidyplan.planners.base import resolve_planner

    observing = callable(getattr(resolve_planner(name), "observing_controller", None))
    return MODES if observing else MODES[:2]


def _tiny(n_objects: int, size: int, dynamics: Dynamics = DETERMINISTIC) -> Scenario:
    """A small furnished floor with ``n_objects`` objects, half of them tossed."""
    objs = []
    cells = [(x, y) for y in range(1, size - 1, 2) for x in range(2, size - 1, 3)]
    for i in range(n_objects):
        objs.append(ObjectSpec(cells[i], "toss" if i % 2 else "place", "bin" if i % 2 else "box", f"o{i}"))
    return Scenario(width=size, height=size, start=(0, 0), receptacles=(("bin", (size - 1, 0)), ("box", (0, size - 1))),
                    objects=tuple(objs), obstacles=((1, size // 2), (2, size // 2)), name="warmup",
                    dynamics=dynamics, mc_episodes=1 if dynamics.deterministic else 2)


def _tiny_fleet() -> Scenario:
    """The small floor with two robots with baskets of two (SPEC 9): the fleet planners' kernels
    (``plan_fleet``, e.g. fleet ``mcts``'s leaf model on the search engine)."""
    from tidyplan.model.scenario import Fleet, RobotSpec

    sc = _tiny(3, 9)
    return replace(sc, capacity=2, fleet=Fleet((RobotSpec((0, 0), capacity=2), RobotSpec((8, 8), capacity=2)),
                                                "avoid", "makespan"))


def _floors(mode: str) -> dict[str, Scenario]:
    """The tiny floors of one mode, by name: fully observed ones also on a floor with many objects
    (the at-scale paths)."""
    from tidyplan.model.observe import Observe

    noise = Dynamics(slip=0.1, grasp_fail=0.1, toss_miss=0.0)
    if mode == "plain":
        return {"small": _tiny(3, 9), "many": _tiny(18, 16), "fleet": _tiny_fleet()}
    if mode == "noise":
        return {"small": _tiny(3, 9, noise)}
    dynamics = noise if mode == "observe+noise" else DETERMINISTIC
    return {"small": replace(_tiny(3, 9, dynamics), observe=Observe(radius=2))}


def warmup_tasks(planners: Optional[Iterable[str]] = None) -> list[WarmupTask]:
    """The warm-up runs of the named planners (default: every built-in but the optional ones);
    names that are not built in are skipped. Each run's ``key`` is distinct."""
    from tidyplan.study.runner import RunTask

    builtins = builtin_planners()
    names = ([n for n in builtins if n not in OPTIONAL] if planners is None
             else [p for p in dict.fromkeys(planners) if p in builtins])
    floors = {mode: _floors(mode) for mode in MODES}
    out = []
    for name in names:
        for params in WARMUP_PARAMS.get(name, ({},)):  # a built-in without an entry still warms its defaults
            for mode in planner_modes(name):
                for floor, sc in floors[mode].items():
                    if floor == "many" and name in _ONE_SIZE:
                        continue
                    first = params is WARMUP_PARAMS.get(name, ({},))[0]
                    if floor == "fleet" and not (first and _plans_fleets(name)):
                        continue  # fleet hooks take none of these parameters: one run each
                    key = (name, repr(sorted(params.items())), mode, floor)
                    out.append(WarmupTask(key, RunTask(sc, name, name, dict(params), dict(_BUDGET), "warmup")))
    return out


def _plans_fleets(name: str) -> bool:
    """Whether the built-in planner ``name`` plans SPEC 9 instances (greedy, or a ``plan_fleet`` hook)."""
    from tidyplan.planners.base import resolve_planner

    return name == "greedy" or callable(getattr(resolve_planner(name), "plan_fleet", None))


def warm_up(planners: Optional[Iterable[str]] = None) -> float:
    """Compile or load the kernels the named planners use (default: every built-in); returns seconds.

    Idempotent within a process. Planners that are not built in are not run (their own
    kernels compile on their first call; a plug-in that compiles should warm itself up)."""
    from tidyplan.errors import TidyplanError
    from tidyplan.study.runner import execute

    t0 = time.perf_counter()
    if ("fleet", "sipp") not in _done:  # the fleet path layer's kernel (collisions: avoid legs)
        from tidyplan.fleet.sipp import warm_up_kernel

        warm_up_kernel()
        _done.add(("fleet", "sipp"))
    for wt in warmup_tasks(planners):
        if wt.key in _done:
            continue
        try:
            execute(wt.task)  # a refusal becomes a refused record
        except (TidyplanError, ImportError):
            pass  # a planner that declines the tiny floor or lacks its optional library compiles nothing
        _done.add(wt.key)
    return time.perf_counter() - t0


# ----------------------------------------------------------------------------- what numba did
def _kernels() -> list:
    """The numba dispatchers of the tidyplan modules imported in this process."""
    from numba.core.dispatcher import Dispatcher

    seen = {}
    for name, mod in list(sys.modules.items()):
        if mod is not None and (name == "tidyplan" or name.startswith("tidyplan.")):
            for obj in list(vars(mod).values()):
                if isinstance(obj, Dispatcher):
                    seen[id(obj)] = obj
    return list(seen.values())


@dataclass(frozen=True)
class KernelCounts:
    """tidyplan's kernel signatures this process compiled and loaded from numba's cache, and the
    folders numba keeps them in."""

    compiled: int
    loaded: int
    cache_dirs: tuple[str, ...]


def kernel_counts() -> KernelCounts:
    """What numba has done for tidyplan's kernels in this process so far (dispatcher statistics)."""
    ks = [k.stats for k in _kernels()]
    return KernelCounts(sum(len(s.cache_misses) for s in ks), sum(len(s.cache_hits) for s in ks),
                        tuple(sorted({s.cache_path for s in ks if s.cache_path})))


def cache_location(dirs: Iterable[str]) -> str:
    """Where numba keeps tidyplan's kernels, in words: ``NUMBA_CACHE_DIR``, the ``__pycache__``
    folders beside the modules, or numba's user-wide folder when those are not writable."""
    import numba

    if numba.config.CACHE_DIR:
        return str(numba.config.CACHE_DIR)
    pkg = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    dirs = sorted(set(dirs))
    beside = [d for d in dirs if os.path.basename(d) == "__pycache__" and d.startswith(pkg + os.sep)]
    if dirs and len(beside) == len(dirs):
        return f"__pycache__ folders beside the modules under {pkg}"
    others = sorted({os.path.dirname(d) for d in dirs if d not in beside})
    if not others:
        return f"__pycache__ folders beside the modules under {pkg} (nothing cached yet)"
    return f"{', '.join(others)} (tidyplan's own folders are not writable)"


_notice: list[Optional[Callable[[], None]]] = [None]
_listening: list[bool] = [False]


def _is_cached_kernel(dispatcher) -> bool:
    from numba.core.caching import FunctionCache

    mod = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
    return (mod == "tidyplan" or mod.startswith("tidyplan.")) and isinstance(getattr(dispatcher, "_cache", None),
                                                                              FunctionCache)


def _on_compile_start(event) -> None:
    say = _notice[0]
    if say is not None and _is_cached_kernel(event.data.get("dispatcher")):
        _notice[0] = None
        say()


def on_first_compile(say: Optional[Callable[[], None]]) -> None:
    """Call ``say()`` once, when numba next starts compiling one of tidyplan's cached kernels in this
    process (a cold cache); loading from the cache never calls it. ``None`` cancels."""
    if not _listening[0]:
        import numba.core.event as ev

        class _Listener(ev.Listener):
            def on_start(self, event):
                _on_compile_start(event)

            def on_end(self, event):
                pass

        ev.register("numba:compile", _Listener())
        _listening[0] = True
    _notice[0] = say
