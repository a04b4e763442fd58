"""What the command line says when piped and when given bad flags (issue 24, "first contact"):
one message is one line whatever the width, tables keep cert. gap at 80 columns, every bad flag
value is one short line naming the flag (exit 2, no traceback), and nothing is written or planned
before the flags are checked."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tidyplan.cli.app import main
from tidyplan.errors import TidyplanError

from conftest import GOLDEN, table_lines

ROOT = Path(__file__).parents[1]
SMALL = ROOT / "scenarios" / "small.yaml"
G0 = str(GOLDEN / "golden-00.yaml")
OBSERVE = """\
name: po
grid: {size: 6}
robot: {start: [0, 0]}
receptacles: {bin: [5, 5]}
objects: [{at: [3, 2], primitive: toss, receptacle: bin}]
observe: {radius: 2}
"""


def _one_line_error(capsys, *needles: str) -> str:
    """The command's stderr: exactly one line, no traceback, short, holding every needle."""
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tidyplan"), err
    assert "Traceback" not in err and len(err) < 400, err
    for n in needles:
        assert n in err, (n, err)
    return lines[0]


# ----------------------------------------------------------------------------- 1. plain output
def test_validate_report_is_one_line_when_piped_at_40_columns(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("COLUMNS", "40")
    deep = tmp_path / ("a-rather-long-folder-name-" * 3)
    deep.mkdir()
    (deep / "room.yaml").write_text((GOLDEN / "golden-00.yaml").read_text())
    assert main(["validate", str(deep / "room.yaml")]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and out.startswith("ok ") and out.rstrip().endswith("all feasible"), out


def test_messages_on_stdout_and_stderr_are_one_line_when_piped_at_40_columns(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("COLUMNS", "40")
    png = tmp_path / "a-picture-with-a-rather-long-file-name.png"
    assert main(["show", G0, "--out", str(png)]) == 0
    assert capsys.readouterr().out == f"wrote {png}\n"
    out = tmp_path / "a-results-folder-with-a-long-name"
    assert main(["run", G0, "--json", "--out", str(out)]) == 0
    wrote = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("wrote ")]
    assert len(wrote) == 1 and wrote[0].startswith(f"wrote 8 files to {out}: records.jsonl, records.csv, ")
    assert wrote[0].endswith("improvement.svg")
    assert main(["run", str(tmp_path / "no-such-file-with-a-long-name.yaml")]) == 2
    _one_line_error(capsys, "no-such-file-with-a-long-name.yaml")


def test_run_table_at_80_columns_keeps_cert_gap(monkeypatch, capsys):
    monkeypatch.setenv("COLUMNS", "80")
    # a budget label as wide as "it=1000,s=0.5" pushed cert. gap out of the table at 80 columns
    assert main(["run", str(SMALL), "-p", "ordering", "--budget", "0.5s,1000it", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    table = "\n".join(table_lines(out))
    assert max(len(ln) for ln in table_lines(out)) <= 80
    assert "cert." in table and "<=0.00%" in table and "it=1000,s=0.5" in table
    note = next(ln for ln in out.splitlines() if ln.startswith("t_total s:"))
    assert "cert. gap: the worst excess" in note
    assert "Not shown at this width: " in note and "cert. gap" not in note.split("Not shown at this width: ")[1]


# ----------------------------------------------------------------------------- 2. --budget and numbers
@pytest.mark.parametrize("value, words", [
    ("86401s", ["at most 86400"]),
    ("1000000001it", ["1..1000000000"]),
    ("9" * 5000 + "it", ["1..1000000000"]),
    ("9" * 5000 + "s", ["at most 86400"]),
    ("\u0663it", ["digits 0-9"]),           # an Arabic-Indic three
    ("x" * 100_000, ["2s,5000it"]),
])
def test_bad_budget_is_one_short_line(value, words, capsys):
    assert main(["run", G0, "--budget", value]) == 2
    line = _one_line_error(capsys, "--budget", *words)
    assert value[:20] in line  # a short prefix of the value, never all of it


@pytest.mark.parametrize("argv, flag, allowed", [
    (["run", G0, "--seed", "\u0663"], "--seed", "0..4294967295"),
    (["run", G0, "--seed", "9" * 5000], "--seed", "0..4294967295"),
    (["run", G0, "--seed", "-1"], "--seed", "0..4294967295"),
    (["validate", G0, "--episodes", "\u0663"], "--episodes", "1..10000"),
    (["run", G0, "--episodes", "1_0"], "--episodes", "1..10000"),
    (["run", G0, "--workers", "\u0663"], "--workers", "1..1024"),
    (["show", G0, "--out", "x.png", "--episode", "\u0663"], "--episode", "0..9999"),
    (["animate", G0, "-p", "greedy", "--out", "x.gif", "--fps", "\u0663"], "--fps", "1..100"),
])
def test_numeric_flags_take_ascii_digits_in_range(argv, flag, allowed, capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # today's code reads the digit and writes x.png / x.gif here
    assert main(argv) == 2
    _one_line_error(capsys, f"tidyplan: error: {flag}: ", allowed)


def test_argparse_errors_are_one_short_line(capsys):
    assert main(["run", G0, "--nosuch", "z" * 10_000]) == 2
    line = _one_line_error(capsys, "unrecognized arguments: --nosuch zzz", "--help")
    assert "z" * 50 not in line
    assert main(["run"]) == 2
    _one_line_error(capsys, "required: file")


# ----------------------------------------------------------------------------- 3. scheduler, --out '', workers
def test_scheduler_garbage_is_one_line_naming_the_forms(capsys):
    pytest.importorskip("distributed")
    for bad in ("garbage", "http://host:8786", "host:0", "sched.json"):
        assert main(["run", G0, "--scheduler", bad]) == 2
        _one_line_error(capsys, f"--scheduler '{bad}'", "tcp://host:port", "host:port")


def test_scheduler_takes_addresses_and_scheduler_files(tmp_path):
    pytest.importorskip("distributed")
    from tidyplan.cli.flags import scheduler_address

    assert scheduler_address("tcp://10.0.0.1:8786") == "tcp://10.0.0.1:8786"
    assert scheduler_address("10.0.0.1:8786") == "10.0.0.1:8786"
    f = tmp_path / "scheduler.json"
    f.write_text(json.dumps({"type": "Scheduler", "address": "tcp://10.0.0.2:8786"}))
    assert scheduler_address(str(f)) == "tcp://10.0.0.2:8786"
    f.write_text("{}")
    with pytest.raises(TidyplanError, match="not a Dask scheduler file"):
        scheduler_address(str(f))


@pytest.mark.parametrize("argv", [
    ["run", G0, "-p", "greedy", "--out", ""],
    ["sweep", str(ROOT / "scenarios" / "sweep.yaml"), "-p", "greedy", "--out", ""],
    ["show", G0, "--out", ""],
    ["animate", G0, "-p", "greedy", "--out", ""],
])
def test_empty_out_is_refused_and_nothing_is_written(argv, monkeypatch, tmp_path, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    _one_line_error(capsys, "--out ''", "expected a")
    assert list(tmp_path.iterdir()) == []


def test_workers_zero_and_negative_follow_one_rule(capsys):
    for n in ("0", "-1", "1025"):
        assert main(["run", G0, "--workers", n]) == 2
        _one_line_error(capsys, "--workers", "1..1024")
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert "1..1024" in capsys.readouterr().out


# ----------------------------------------------------------------------------- 4. --out names a directory
@pytest.mark.parametrize("cmd, name", [(["show"], "d.png"), (["animate", "-p", "vi"], "d.gif")])
def test_out_naming_a_directory_is_refused_before_planning(cmd, name, monkeypatch, tmp_path, capsys):
    from tidyplan.planners import base

    planned = []
    monkeypatch.setattr(base, "make_planner", lambda *a, **k: planned.append(a))
    (tmp_path / name).mkdir()
    assert main([cmd[0], G0, *cmd[1:], "--out", str(tmp_path / name)]) == 2
    _one_line_error(capsys, "is a directory")
    assert planned == []
    (tmp_path / "f").write_text("")
    assert main([cmd[0], G0, *cmd[1:], "--out", str(tmp_path / "f" / name)]) == 2
    _one_line_error(capsys, "is a file, not a directory")
    assert planned == []


# ----------------------------------------------------------------------------- 6. one prefix
@pytest.mark.parametrize("cmd", [["run"], ["animate", "--out", "x.gif"]])
def test_observe_refusal_names_the_planner_once(cmd, write_yaml, monkeypatch, tmp_path, capsys):
    monkeypatch.chdir(tmp_path)
    p = write_yaml(OBSERVE)
    assert main([cmd[0], str(p), "-p", "greedy", *cmd[1:]]) == 2
    line = _one_line_error(capsys, "--planner: planner 'greedy' cannot act under partial observability",
                           "use one of: coverage, frontier, frontier_ordering, po_vi, pomcp, pomdppy, tour")
    assert line.count("'greedy'") == 1


# ----------------------------------------------------------------------------- 7. the sweep's own fields
def test_sweep_errors_name_the_field_the_user_wrote(write_yaml, capsys):
    p = write_yaml("grid: {size: 5}\nreceptacles: [drawer, bin]\n"
                   "sweep: {size: [8], objects: [2], seeds: 3, seed: 4294967295}\n")
    assert main(["validate", str(p)]) == 2
    line = _one_line_error(capsys, ": sweep.seed: seed + seeds - 1 must be at most 4294967295")
    assert "random" not in line
    walls = "obstacles: [{rect: [2, 0, 2, 8]}, {rect: [5, 0, 5, 8]}, {rect: [0, 4, 8, 4]}]\n"
    p = write_yaml("grid: {size: 9}\nreceptacles: [drawer]\n" + walls + "sweep: {size: [9], objects: [10], seeds: 1}\n")
    assert main(["validate", str(p)]) == 2
    line = _one_line_error(capsys, ": sweep: size 9, 10 objects: no feasible instance")
    assert "random" not in line


def test_a_huge_file_argument_is_echoed_short(capsys):
    assert main(["validate", "f" * 100_000]) == 2
    _one_line_error(capsys, "FILE 'ffff", "at most 4096 characters")
