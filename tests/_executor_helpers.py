"""Picklable helpers for the executor tests: a warm-up hook and a planner that log which process
ran them (to the file named by $TIDYPLAN_TEST_LOG), and a parent process for the orphan test."""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass

from tidyplan.planners.base import Planner, make_planner

LOG_ENV = "TIDYPLAN_TEST_LOG"


def _log(kind: str, detail: str = "") -> None:
    line = f"{kind} {os.getpid()} {detail}\n".encode()
    fd = os.open(os.environ[LOG_ENV], os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line)  # one small O_APPEND write: lines from several processes never mix
    finally:
        os.close(fd)


def log_warm_up(names):
    """A fake warm-up that only records the process and the planner names it was given."""
    _log("warm", ",".join(names))


def failing_warm_up(names):
    raise RuntimeError("no compiler today")


def no_warm_up(names):
    return 0.0


@dataclass
class LoggingGreedy(Planner):
    """greedy, recording the process that ran it."""

    def plan(self, mdp, budget=None):
        _log("task")
        return make_planner("greedy").plan(mdp, budget)


def read_log(path) -> list[tuple[str, int, str]]:
    out = []
    for line in open(path).read().splitlines():
        kind, pid, *rest = line.split(" ", 2)
        out.append((kind, int(pid), rest[0] if rest else ""))
    return out


def orphan_parent(no_prctl: bool) -> None:
    """Start a 2-worker pool, print its worker pids, then hang with the pool open (until killed)."""
    import multiprocessing

    import tidyplan.study.executors as ex
    from tidyplan.model.scenario import parse_scenario
    from tidyplan.study.suite import prepare_study

    if no_prctl:  # exercise the portable fallback alone (the pool forks, so workers see this)
        ex._set_parent_death_signal = lambda: False
    sf = parse_scenario({"name": "orphans", "grid": {"size": 8}, "receptacles": ["drawer", "bin"],
                         "random": {"objects": 2, "toss": 1, "seed": 1, "episodes": 4}, "planners": ["greedy"]})
    tasks = prepare_study("<orphans>", scenarios=[sf]).tasks
    for _ in ex.LocalExecutor(2, warm_up=no_warm_up).run(tasks):
        pids = sorted(p.pid for p in multiprocessing.active_children())
        print(json.dumps(pids), flush=True)
        time.sleep(600)


if __name__ == "__main__":
    orphan_parent("--no-prctl" in sys.argv)
