"""Executors: pool workers die with their parent, and every timing process warms up exactly once
before its first task (compiling is never planning), without changing any record."""

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import tidyplan.study.executors as ex
from tidyplan.study.executors import LocalExecutor, planner_names, warm_then_execute
from tidyplan.study.suite import prepare_study, run_study

from _executor_helpers import LOG_ENV, failing_warm_up, log_warm_up, read_log

HERE = Path(__file__).parent
PLUGIN = "_executor_helpers:LoggingGreedy"
STUDY = f"""\
name: warm
grid: {{size: 9}}
receptacles: [drawer, bin]
random: {{objects: 3, toss: 1, seed: 7, episodes: 4}}
planners: [greedy, "{PLUGIN}"]
"""


def comparable(records):
    keep = ("scenario", "episode", "planner", "budget_label", "t_total", "t_travel", "t_handling", "optimal",
            "valid", "scenario_hash", "n_actions", "refused")
    return sorted(tuple(r.as_dict()[k] for k in keep) for r in records)


@pytest.fixture
def log(tmp_path, monkeypatch):
    p = tmp_path / "log.txt"
    monkeypatch.setenv(LOG_ENV, str(p))  # inherited by pool and Dask worker processes
    return p


@pytest.fixture
def study(write_yaml):
    return prepare_study(write_yaml(STUDY), allow_import=True)  # the file names a test helper module


def _check_warm_before_tasks(entries, n_tasks):
    """Each process that ran a task warmed up exactly once, before its first task."""
    task_pids = {pid for kind, pid, _ in entries if kind == "task"}
    assert sum(kind == "task" for kind, _, _ in entries) == n_tasks
    for pid in task_pids:
        mine = [(kind, names) for kind, p, names in entries if p == pid]
        assert mine[0] == ("warm", f"greedy,{PLUGIN}")
        assert [k for k, _ in mine].count("warm") == 1
    return task_pids


def test_planner_names_are_distinct_in_task_order(study):
    assert planner_names(study.tasks) == ["greedy", PLUGIN]


def test_one_worker_warms_up_in_process_once_before_its_tasks(study, log):
    exe = LocalExecutor(1, warm_up=log_warm_up)
    recs = list(exe.run(study.tasks))
    recs += list(exe.run(study.tasks))  # a second study on the same executor does not warm again
    entries = read_log(log)
    assert _check_warm_before_tasks(entries, 2 * 4) == {os.getpid()}
    assert len(recs) == 2 * len(study.tasks)


def test_pool_warms_each_worker_once_before_tasks_and_records_equal(study, log):
    pooled = run_study(study, LocalExecutor(2, warm_up=log_warm_up))
    entries = read_log(log)
    pids = _check_warm_before_tasks(entries, 4)
    assert os.getpid() not in pids and 1 <= len(pids) <= 2
    assert {pid for kind, pid, _ in entries if kind == "warm"} >= pids
    assert comparable(pooled) == comparable(run_study(study, LocalExecutor(1)))


def test_dask_warms_each_worker_once_before_tasks_and_records_equal(study, log):
    distributed = pytest.importorskip("distributed")
    from tidyplan.study.executors import DaskExecutor

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        with distributed.Client(cl) as client:
            recs = run_study(study, DaskExecutor(client, warm_up=log_warm_up))
    pids = _check_warm_before_tasks(read_log(log), 4)
    assert os.getpid() not in pids
    assert comparable(recs) == comparable(run_study(study, LocalExecutor(1)))


def test_warm_then_execute_warms_once_per_process(study, log):
    ex._warmed.clear()
    names = planner_names(study.tasks)
    for t in study.tasks[:4]:
        warm_then_execute(t, names, log_warm_up)  # what a Dask worker runs, joined late or not
    assert [k for k, _, _ in read_log(log)] == ["warm", "task", "task"]  # greedy tasks log nothing


@pytest.mark.parametrize("workers", [1, 2])
def test_failed_warm_up_never_kills_a_study(study, log, workers, caplog):
    with caplog.at_level(logging.WARNING, logger="tidyplan.study.executors"):
        recs = run_study(study, LocalExecutor(workers, warm_up=failing_warm_up))
    assert len(recs) == len(study.tasks) and all(r.valid for r in recs)
    if workers == 1:
        assert "warm-up of greedy" in caplog.text and "no compiler today" in caplog.text


# ----------------------------------------------------------------------------- orphans
def _state(pid: int) -> str:
    """The process state letter ('' once it is gone; 'Z' for a zombie nobody reaped yet)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return ""
    return text.rsplit(")", 1)[1].split()[0]


def _alive(pid: int) -> bool:
    if sys.platform.startswith("linux"):
        return _state(pid) not in ("", "Z", "X")
    try:
        os.kill(pid, 0)
        return True
    except ProcessLookupError:
        return False


@pytest.mark.skipif(sys.platform == "win32", reason="kill -9 of a parent is a POSIX test")
@pytest.mark.parametrize("mode", ["prctl", "watchdog"])
def test_pool_workers_exit_when_parent_is_killed(mode):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    args = [sys.executable, str(HERE / "_executor_helpers.py")] + (["--no-prctl"] if mode == "watchdog" else [])
    parent = subprocess.Popen(args, stdout=subprocess.PIPE, env=env, text=True)
    try:
        line = parent.stdout.readline()  # the first record arrived: both workers are up
        workers = json.loads(line)
        assert len(workers) == 2 and all(_alive(p) for p in workers)
    finally:
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        parent.stdout.close()
    deadline = time.monotonic() + 60  # generous: only "they go at all", never how fast
    while any(_alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [p for p in workers if _alive(p)]
    for p in left:  # do not leave them behind if the assertion fails
        os.kill(p, signal.SIGKILL)
    assert not left, f"pool workers {left} outlived their killed parent"
