"""The result store: one writer per --out directory, and a damaged record file is reported, not
silently shrunk (a torn last line from a kill is still tolerated)."""

import json
import os
import signal
import subprocess
import sys

import pytest

from tidyplan.cli.app import main
from tidyplan.errors import TidyplanError
from tidyplan.study.executors import LocalExecutor
from tidyplan.study.store import CorruptStoreError, ResultStore, StoreInUseError
from tidyplan.study.suite import prepare_study, run_study

STUDY = """\
name: st
grid: {size: 8}
receptacles: [drawer, bin]
random: {objects: 2, toss: 1, seed: 3, episodes: 3}
planners: [greedy]
"""
HOLDER = ("import sys; from tidyplan.study.store import ResultStore; s = ResultStore(sys.argv[1]); s.acquire(); "
          "print('locked', flush=True); sys.stdin.read()")


@pytest.fixture
def study(write_yaml):
    return prepare_study(write_yaml(STUDY))


@pytest.fixture
def filled(study, tmp_path):
    """A store with the study's 3 records in it."""
    store = ResultStore(tmp_path / "out")
    run_study(study, LocalExecutor(1), out=store)
    assert len(store.load()) == 3
    return store


# ----------------------------------------------------------------------------- one writer
def test_second_store_object_is_refused_until_the_first_releases(tmp_path):
    a, b = ResultStore(tmp_path / "d"), ResultStore(tmp_path / "d")
    a.acquire()
    with pytest.raises(StoreInUseError) as ei:
        b.acquire()
    msg = str(ei.value)
    assert isinstance(ei.value, TidyplanError) and "\n" not in msg
    assert msg == f"{tmp_path / 'd'} is in use by another tidyplan run (pid {os.getpid()}); wait for it or use another --out"
    a.acquire()  # re-acquiring through the holder is a no-op
    a.release()
    b.acquire()
    b.release()


def test_run_study_holds_the_lock_only_while_it_runs(study, tmp_path):
    store = ResultStore(tmp_path / "d")

    class Peek:
        """An executor that checks, mid-study, that a second writer is refused."""

        def run(self, tasks):
            with pytest.raises(StoreInUseError):
                ResultStore(tmp_path / "d").acquire()
            yield from LocalExecutor(1).run(tasks)

    run_study(study, Peek(), out=store)
    ResultStore(tmp_path / "d").acquire()  # released afterwards


def test_lock_is_released_when_a_study_fails(study, tmp_path):
    class Boom:
        def run(self, tasks):
            raise RuntimeError("boom")
            yield

    store = ResultStore(tmp_path / "d")
    with pytest.raises(RuntimeError):
        run_study(study, Boom(), out=store)
    with ResultStore(tmp_path / "d") as other:
        assert other.lock.held


def test_second_process_on_same_out_is_refused_with_exit_2(write_yaml, tmp_path, capsys):
    out = tmp_path / "shared-out"
    path = write_yaml(STUDY)
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert main(["run", str(path), "--out", str(out), "--workers", "1"]) == 2
        err = capsys.readouterr().err
        assert f"is in use by another tidyplan run (pid {holder.pid}); wait for it or use another --out" in err
        assert "Traceback" not in err and not (out / "records.jsonl").exists()  # nothing was computed
    finally:
        holder.send_signal(signal.SIGKILL)  # kill -9: the kernel frees the lock with the process
        holder.wait()
        holder.stdin.close()
        holder.stdout.close()
    assert main(["run", str(path), "--out", str(out), "--workers", "1"]) == 0
    assert len((out / "records.jsonl").read_text().splitlines()) == 3


FORKING_HOLDER = ("import os, sys, time; from tidyplan.study.store import ResultStore; s = ResultStore(sys.argv[1]); "
                  "s.acquire(); pid = os.fork()\n"
                  "if pid == 0:\n    print('child', s.lock.held, flush=True); time.sleep(120); os._exit(0)\n"
                  "time.sleep(0.5); print('locked', pid, flush=True); sys.stdin.read()")


@pytest.mark.skipif(not hasattr(os, "fork"), reason="fork only")
def test_forked_child_does_not_keep_the_lock_after_its_parent_dies(tmp_path):
    out = tmp_path / "d"
    holder = subprocess.Popen([sys.executable, "-c", FORKING_HOLDER, str(out)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    child = None
    try:
        assert holder.stdout.readline().split() == ["child", "False"]
        word, child = holder.stdout.readline().split()
        child = int(child)
        assert word == "locked"
        with pytest.raises(StoreInUseError, match=f"pid {holder.pid}"):
            ResultStore(out).acquire()
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
        holder.stdin.close()
        holder.stdout.close()
    try:
        os.kill(child, 0)  # the forked child still lives (its parent was kill -9'd) ...
        with ResultStore(out) as store:  # ... yet the directory is free
            assert store.lock.held
    finally:
        os.kill(child, signal.SIGKILL)


# ----------------------------------------------------------------------------- damaged files
def _lines(store):
    return store.jsonl.read_text().splitlines(keepends=True)


@pytest.mark.parametrize("bad", ['{"scenario": "st", "epis\n', "not json at all\n", "[1, 2, 3]\n",
                                 '{"scenario": "st"}\n', '{"scenario_hash": 5, "planner": "greedy", "budget_label": "d"}\n'])
def test_malformed_middle_line_is_reported_with_file_and_line(filled, bad):
    lines = _lines(filled)
    filled.jsonl.write_text(lines[0] + bad + "".join(lines[1:]))
    with pytest.raises(CorruptStoreError) as ei:
        filled.load()
    msg = str(ei.value)
    assert msg.startswith(f"{filled.jsonl}: line 2: not a valid record") and "\n" not in msg
    assert "fix or delete that line" in msg


def test_malformed_last_line_with_newline_is_not_a_torn_write(filled):
    with filled.jsonl.open("a") as f:
        f.write('{"scenario": "st", "ep\n')  # complete line (newline written): damaged, not torn
    with pytest.raises(CorruptStoreError, match="line 4: not a valid record"):
        filled.load()


def test_corrupt_store_makes_the_cli_exit_2_naming_the_line(write_yaml, tmp_path, capsys):
    path, out = write_yaml(STUDY), tmp_path / "o"
    assert main(["run", str(path), "--out", str(out), "--workers", "1"]) == 0
    jsonl = out / "records.jsonl"
    lines = jsonl.read_text().splitlines(keepends=True)
    jsonl.write_text(lines[0] + "garbage\n" + "".join(lines[1:]))
    capsys.readouterr()
    assert main(["run", str(path), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert f"{jsonl}: line 2: not a valid record" in err.replace("\n", "") and "Traceback" not in err
    assert jsonl.read_text().count("\n") == 4  # nothing appended, nothing dropped


def test_torn_last_line_is_ignored_and_cut_before_appending(filled, study):
    lines = filled.jsonl.read_bytes().splitlines(keepends=True)
    removed = json.loads(lines[1])
    filled.jsonl.write_bytes(lines[0] + lines[2] + b'{"scenario": "st", "TORN')  # run 2 lost, killed mid-write
    assert len(filled.load()) == 2
    recs = run_study(study, LocalExecutor(1), out=filled)
    data = filled.jsonl.read_bytes()
    assert b"TORN" not in data and data.endswith(b"\n") and len(data.splitlines()) == 3 and len(recs) == 3
    assert json.loads(data.splitlines()[2])["scenario_hash"] == removed["scenario_hash"]  # recomputed, appended


def test_blank_lines_lose_nothing(filled):
    lines = _lines(filled)
    filled.jsonl.write_text(lines[0] + "\n" + "".join(lines[1:]))
    assert len(filled.load()) == 3
