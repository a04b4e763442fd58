"""Executors: where the runs of a study are computed.

``LocalExecutor`` uses a process pool (``workers=1`` runs in this process) and ``DaskExecutor``
sends the same tasks to a Dask distributed scheduler (extra ``tidyplan[dask]``). Both yield records
as runs complete, so the caller can write each one at once; the records are the same whichever
executor computes them, because each run is a pure function of its task.

Compiling, or loading compiled kernels from numba's cache, is never planning: every process that
times runs first calls ``warm_up`` for the study's planners (this process when ``workers=1``, each
pool worker in its initializer, each Dask worker before its first task, workers that join later
included), so ``plan_s`` and seconds budgets cover planning alone. A local pool warms up in this
process first, so a cold cache is compiled once rather than by every worker at the same time. A failed warm-up is logged and never stops a study (the kernels
then compile on their first real call, as before). Pool workers exit when their parent dies
(``kill -9`` included), so an interrupted study leaves no idle processes behind.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Callable, Iterable, Iterator, Optional, Sequence

from tidyplan.errors import TidyplanError
from tidyplan.study.runner import Record, RunTask, execute

log = logging.getLogger("tidyplan.study.executors")

WarmUp = Callable[[list], object]
"""A warm-up hook: called with the study's planner names before the first timed run."""

#: How often a pool worker's watchdog checks that its parent is still alive (seconds).
WATCHDOG_PERIOD_S = 1.0
_PR_SET_PDEATHSIG = 1


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def planner_names(tasks: Iterable[RunTask]) -> list[str]:
    """The distinct planner names of ``tasks``, in first-seen order (what warm-up compiles)."""
    return list(dict.fromkeys(t.planner for t in tasks))


def _default_warm_up(names: list) -> object:
    from tidyplan.study.warmup import warm_up

    return warm_up(names)


def safe_warm_up(names: Sequence[str], hook: Optional[WarmUp] = None) -> bool:
    """Run the warm-up hook (default ``tidyplan.study.warmup.warm_up``); log and return False on failure.

    A warm-up failure must never kill a study: the runs still work, they just pay the compile."""
    try:
        (hook or _default_warm_up)(list(names))
        return True
    except Exception as exc:  # noqa: BLE001 - any failure here only costs speed, never results
        log.warning("warm-up of %s failed (%s: %s); kernels compile on their first run instead",
                    ", ".join(names) or "no planners", type(exc).__name__, exc)
        return False


# ----------------------------------------------------------------------------- pool workers
def _set_parent_death_signal() -> bool:
    """Linux: ask the kernel to SIGKILL this process when its parent dies (prctl PR_SET_PDEATHSIG)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):  # pragma: no cover - exotic libc
        return False


def _watch_parent(parent_pid: int, period: float) -> None:
    """Portable fallback: exit as soon as the parent is gone (we get re-parented, so getppid changes)."""
    ev = threading.Event()
    while not ev.wait(period):
        if os.getppid() != parent_pid:
            os._exit(1)


def _init_worker(parent_pid: int, names: list, hook: Optional[WarmUp], period: float) -> None:
    """Pool initializer: die with the parent, then compile the study's kernels before any task."""
    _set_parent_death_signal()
    if os.getppid() != parent_pid:  # the parent died before the death signal was armed
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid, period), name="tidyplan-parent-watchdog",
                     daemon=True).start()
    safe_warm_up(names, hook)


class LocalExecutor:
    """Runs tasks in a local process pool of ``workers`` processes (1 = in this process).

    ``warm_up`` replaces the default warm-up hook (``tidyplan.study.warmup.warm_up``); it must be a
    picklable module-level function when ``workers > 1``."""

    def __init__(self, workers: Optional[int] = None, *, warm_up: Optional[WarmUp] = None):
        self.workers = workers or default_workers()
        if self.workers < 1:
            raise TidyplanError(f"--workers: expected a positive integer, got {workers}")
        self.warm_up = warm_up
        self._warmed_here: set[str] = set()

    def run(self, tasks: Sequence[RunTask]) -> Iterator[Record]:
        tasks = list(tasks)
        if not tasks:
            return
        names = planner_names(tasks)
        if self.workers == 1 or len(tasks) <= 1:
            todo = [n for n in names if n not in self._warmed_here]
            if todo:
                safe_warm_up(todo, self.warm_up)
                self._warmed_here.update(todo)
            for t in tasks:
                yield execute(t)
            return
        if self.warm_up is None:  # warm up here first: a cold cache compiles once, not in every worker at
            safe_warm_up(names)  # once, and forked workers start with the kernels loaded (theirs is then instant)
        with ProcessPoolExecutor(max_workers=min(self.workers, len(tasks)), initializer=_init_worker,
                                 initargs=(os.getpid(), names, self.warm_up, WATCHDOG_PERIOD_S)) as pool:
            # Submit at most 2 tasks per worker at a time, so an interrupt loses little work.
            it = iter(tasks)
            pending = set()
            for t in it:
                pending.add(pool.submit(execute, t))
                if len(pending) >= 2 * self.workers:
                    break
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    yield f.result()
                    nxt = next(it, None)
                    if nxt is not None:
                        pending.add(pool.submit(execute, nxt))


# ----------------------------------------------------------------------------- dask
_warm_lock = threading.Lock()
_warmed: set[tuple] = set()


def warm_then_execute(task: RunTask, names: list, hook: Optional[WarmUp] = None) -> Record:
    """Run on a Dask worker: warm up the study's planners once per process (tasks that arrive
    meanwhile wait for it), then execute ``task``. Warming here, not in a plugin, also covers
    workers that join the cluster after the study started; the warm-up is outside ``plan_s``."""
    key = (tuple(names), hook)
    if key not in _warmed:
        with _warm_lock:
            if key not in _warmed:
                safe_warm_up(names, hook)
                _warmed.add(key)
    return execute(task)


class DaskExecutor:
    """Runs tasks on a Dask distributed cluster: ``scheduler`` is an address (``tcp://host:8786``)
    or an existing ``distributed.Client``/cluster object. ``warm_up`` as for ``LocalExecutor``."""

    def __init__(self, scheduler, *, warm_up: Optional[WarmUp] = None):
        try:
            from distributed import Client
        except ImportError:
            raise TidyplanError("--scheduler needs Dask distributed: pip install 'tidyplan[dask]'") from None
        self._own = not hasattr(scheduler, "submit")
        self.warm_up = warm_up
        try:
            self.client = Client(scheduler) if self._own else scheduler
        except OSError as exc:
            raise TidyplanError(f"--scheduler: cannot connect to {scheduler!r}: {exc}") from None

    def run(self, tasks: Sequence[RunTask]) -> Iterator[Record]:
        from distributed import as_completed

        tasks = list(tasks)
        names = planner_names(tasks)
        futures = [self.client.submit(warm_then_execute, t, names, self.warm_up, pure=False) for t in tasks]
        try:
            for f in as_completed(futures):
                yield f.result()
        finally:
            if self._own:
                self.client.close()


def make_executor(workers: Optional[int] = None, scheduler: Optional[str] = None):
    """The executor for the CLI's ``--workers`` / ``--scheduler`` options."""
    return DaskExecutor(scheduler) if scheduler else LocalExecutor(workers)
