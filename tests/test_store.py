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


# ----------------------------------------------------------------------------- issue 25: bad values
@pytest.mark.parametrize("field, value, why", [
    ("t_total", '"12.5"', "field 't_total' is \"12.5\", expected a number or null"),
    ("t_total", "NaN", "field 't_total' is not a finite number"),
    ("t_travel", "Infinity", "field 't_travel' is not a finite number"),
    ("plan_s", "-1e999", "field 'plan_s' is not a finite number"),
    ("valid", '"yes"', "field 'valid' is \"yes\", expected true or false"),
    ("episode", "1.5", "field 'episode' is 1.5, expected an integer"),
    ("stats", '{"mc": {"t_totals": [1.0, NaN]}}', "field 'stats.mc.t_totals[1]' is not a finite number"),
])
def test_a_line_with_a_bad_value_is_reported_with_line_and_field(filled, field, value, why):
    lines = _lines(filled)
    d = json.loads(lines[1])
    d[field] = "@@"
    lines[1] = json.dumps(d).replace('"@@"', value) + "\n"
    filled.jsonl.write_text("".join(lines))
    with pytest.raises(CorruptStoreError) as ei:
        filled.load()
    msg = str(ei.value)
    assert msg.startswith(f"{filled.jsonl}: line 2: not a valid record ({why}): ") and "\n" not in msg


def test_a_string_t_total_makes_the_cli_exit_2_without_a_traceback(write_yaml, tmp_path, capsys):
    path, out = write_yaml(STUDY), tmp_path / "o"
    assert main(["run", str(path), "--out", str(out), "--workers", "1"]) == 0
    jsonl = out / "records.jsonl"
    lines = jsonl.read_text().splitlines(keepends=True)
    d = json.loads(lines[2])
    d["t_total"] = "fast"
    jsonl.write_text(lines[0] + lines[1] + json.dumps(d) + "\n")
    capsys.readouterr()
    assert main(["run", str(path), "--out", str(out), "--workers", "1"]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert f"{jsonl}: line 3: not a valid record (field 't_total' is \"fast\", expected a number or null)" in err
    assert "Traceback" not in err


def test_records_csv_holds_every_json_line_not_only_the_last_study(write_yaml, tmp_path):
    import csv

    store = ResultStore(tmp_path / "out")
    run_study(prepare_study(write_yaml(STUDY, "a.yaml")), LocalExecutor(1), out=store)
    other = STUDY.replace("name: st", "name: other").replace("seed: 3", "seed: 9")
    recs = run_study(prepare_study(write_yaml(other, "b.yaml")), LocalExecutor(1), out=store)
    assert len(recs) == 3
    rows = list(csv.DictReader(store.csv.open()))
    assert [r["scenario"] for r in rows] == ["st"] * 3 + ["other"] * 3
    assert [r["scenario_hash"] for r in rows] == [r.scenario_hash for r in store.load()]


def test_a_records_csv_that_cannot_be_replaced_is_one_line(write_yaml, tmp_path, capsys):
    out = tmp_path / "o"
    (out / "records.csv").mkdir(parents=True)  # os.replace cannot put a file there
    assert main(["run", str(write_yaml(STUDY)), "--out", str(out), "--workers", "1"]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert f"tidyplan: error: --out {out}: cannot write records.csv: " in err
    assert "the records are safe in records.jsonl" in err and "Traceback" not in err
    assert (out / "records.jsonl").read_text().count("\n") == 3
    assert [p.name for p in out.iterdir() if p.name.endswith(".tmp")] == []


# ----------------------------------------------------------------------------- issue 25: links
@pytest.mark.parametrize("name", [".lock", "records.jsonl", "records.csv", "improvement.png", "budget_curves.svg"])
def test_a_link_in_out_is_refused_and_its_target_kept(write_yaml, tmp_path, capsys, name):
    out = tmp_path / "o"
    out.mkdir()
    target = tmp_path / "precious.txt"
    target.write_text("precious\n")
    (out / name).symlink_to(target)
    assert main(["run", str(write_yaml(STUDY)), "--out", str(out), "--workers", "1"]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert f"--out {out}: {name} is a symbolic link; tidyplan writes no file through a link: remove it" in err
    assert target.read_text() == "precious\n" and "Traceback" not in err


def test_a_planted_temporary_name_is_never_written_through(write_yaml, tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    target = tmp_path / "precious.txt"
    target.write_text("precious\n")
    (out / "records.csv.tmp").symlink_to(target)  # the name the csv was once written under
    assert main(["run", str(write_yaml(STUDY)), "--out", str(out), "--workers", "1"]) == 0
    assert target.read_text() == "precious\n" and (out / "records.csv").read_text().startswith("scenario,")
    assert (out / "records.csv.tmp").is_symlink()  # left as it was


@pytest.mark.parametrize("name", [".lock", "records.jsonl"])
def test_a_hard_link_opened_in_place_is_refused(tmp_path, name):
    out = tmp_path / "o"
    out.mkdir()
    target = tmp_path / "precious.txt"
    target.write_text("precious\n")
    os.link(target, out / name)
    store = ResultStore(out)
    with pytest.raises(TidyplanError, match=rf"{name} is a hard link \(2 names\); tidyplan writes no file through a link"):
        store.acquire()  # refused before any work
    assert target.read_text() == "precious\n" and not store.lock.held


def test_out_directory_itself_may_be_a_link(write_yaml, tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "via").symlink_to(real, target_is_directory=True)
    assert main(["run", str(write_yaml(STUDY)), "--out", str(tmp_path / "via"), "--workers", "1"]) == 0
    assert (real / "records.jsonl").read_text().count("\n") == 3


def test_a_link_planted_mid_study_is_not_appended_through(filled, tmp_path):
    target = tmp_path / "precious.txt"
    target.write_text("precious\n")
    rec = filled.load()[0]
    filled.jsonl.unlink()
    filled.jsonl.symlink_to(target)
    with pytest.raises(TidyplanError, match="records.jsonl is a symbolic link"):
        filled.append(rec)
    with pytest.raises(TidyplanError, match="records.jsonl is a symbolic link"):
        filled.repair()
    assert target.read_text() == "precious\n"
