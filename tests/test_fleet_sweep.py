"""Sweeps over ``robots`` and ``capacity`` (SPEC 9, issue 21 item 7): every point a fleet judged
by the fleet judge, the sweep table's makespan per point, and bad values named by file and field."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.study.sweep import fleet_point, load_sweep

ROOT = Path(__file__).resolve().parents[1]
HEAD = "name: fs\ngrid: {size: 5}\nreceptacles: [drawer, bin]\n"


def test_robots_and_capacity_expand_into_fleets(write_yaml):
    p = write_yaml(HEAD + "fleet: {collisions: ignore}\n"
                   "sweep: {size: [10], objects: [4], robots: [1, 2], capacity: [1, 3], seeds: 1}\n")
    sfs = load_sweep(p)
    assert [s.name for s in sfs] == ["fs-10x10-4-k1-c1", "fs-10x10-4-k1-c3", "fs-10x10-4-k2-c1", "fs-10x10-4-k2-c3"]
    assert [fleet_point(s) for s in sfs] == [(1, 1), (1, 3), (2, 1), (2, 3)]
    assert all(s.fleet.collisions == "ignore" for s in sfs)
    insts = tp.load_instances(p)
    assert [(len(sc.robots), sc.capacity, sc.is_fleet) for sc in insts] == [(1, 1, True), (1, 3, True),
                                                                            (2, 1, True), (2, 3, True)]
    # the same floor at every fleet point of a setting (robots' starts drawn after everything else)
    assert len({sc.objects for sc in insts}) == 1


def test_a_sweep_without_robots_or_capacity_is_unchanged(write_yaml):
    sfs = load_sweep(write_yaml(HEAD + "sweep: {size: [8], objects: [2, 4], seeds: 1}\n"))
    assert [s.name for s in sfs] == ["fs-8x8-2", "fs-8x8-4"] and all(s.fleet is None for s in sfs)


@pytest.mark.parametrize("extra,sweep,field,words", [
    ("", "robots: [0]", "sweep.robots[0]", "greater than or equal to 1"),
    ("", "capacity: [2, 0]", "sweep.capacity[1]", "greater than or equal to 1"),
    ("", "robots: 2", "sweep.robots", "valid list"),
    ("", "robots: []", "sweep.robots", "at least 1"),
    ("fleet: {starts: [[0, 0]]}\n", "robots: [1, 2]", "fleet.starts", "remove fleet.starts"),
    ("fleet: {robots: [{start: [0, 0]}]}\n", "capacity: [2]", "fleet.robots[0].start", "remove the start"),
    ("fleet: {robots: 2}\n", "robots: [1, 2]", "sweep.robots", "also given by fleet.robots"),
    ("", "robots: [60]", "sweep.objects", "with 60 robots leave too little room"),
])
def test_bad_fleet_sweeps_name_the_file_and_the_field(write_yaml, capsys, extra, sweep, field, words):
    p = write_yaml(HEAD + extra + f"sweep: {{size: [8], objects: [4], {sweep}, seeds: 1}}\n")
    with pytest.raises(tp.ScenarioError) as ei:
        tp.load_instances(p)
    assert ei.value.file == str(p) and ei.value.field == field and words in ei.value.detail
    assert main(["sweep", str(p), "--out", str(p.parent / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{p}: {field}: " in err and "Traceback" not in err


def test_the_shipped_fleet_sweep_prints_makespan_per_point(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")
    p = ROOT / "scenarios" / "fleet-sweep.yaml"
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    header = next(ln.split() for ln in out.splitlines() if ln.startswith("planner") and "makespan" in ln)
    assert header[:5] == ["planner", "size", "objects", "robots", "capacity"]
    assert header[-7:] == ["makespan", "s", "t_total", "s", "vs", "greedy", "gap"]
    col = -4  # a row ends with makespan, t_total, vs greedy, gap
    rows = [ln.split() for ln in out.splitlines() if ln.startswith("greedy ") and len(ln.split()) > 8]
    assert [(int(r[3]), int(r[4])) for r in rows] == [(1, 1), (1, 3), (2, 1), (2, 3), (4, 1), (4, 3)]
    recs = [tp.Record.from_dict(json.loads(ln)) for ln in (tmp_path / "o" / "records.jsonl").open()]
    for r in rows:  # the table's makespan is the mean judged makespan of the point's runs
        mine = [x.makespan for x in recs if x.scenario.endswith(f"-k{r[3]}-c{r[4]}")]
        assert len(mine) == 2 and float(r[col]) == pytest.approx(sum(mine) / 2, abs=0.006)
    means = {(int(r[3]), int(r[4])): float(r[col]) for r in rows}
    assert means[(4, 3)] < means[(1, 1)]  # four robots with baskets of three beat one robot carrying one
