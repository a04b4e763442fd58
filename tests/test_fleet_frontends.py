"""The fleet front ends (SPEC 9, issue 21 item 7): ``run --out`` plan files, ``show`` and
``animate`` of fleets, all read from the fleet judge's schedule."""

import csv
import json
from pathlib import Path

import pytest

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.fleet.judge import judge
from tidyplan.fleet.world import FleetWorld
from tidyplan.study.fleet_export import read_fleet_plan

FLEET_SMALL = Path(__file__).resolve().parents[1] / "scenarios" / "fleet-small.yaml"


def test_run_out_writes_fleet_plan_files_that_round_trip(tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["run", str(FLEET_SMALL), "--episodes", "1", "--out", str(out), "--json"]) == 0
    (rec,) = json.loads(capsys.readouterr().out)
    js, cs = out / "plans" / "fleet-small-ep0-greedy-default.json", out / "plans" / "fleet-small-ep0-greedy-default.csv"
    assert js.is_file() and cs.is_file()
    doc = json.loads(js.read_text())
    assert doc["makespan"] == rec["makespan"] and doc["planner"] == "greedy" and len(doc["starts"]) == 3
    plan = read_fleet_plan(js)
    assert plan.to_json() == doc["plan"]
    sc = tp.load_instances(FLEET_SMALL, episodes=1)[0]
    res = judge(FleetWorld.from_scenario(sc), plan)
    assert res.makespan == rec["makespan"] and res.t_sum == pytest.approx(rec["t_sum"])
    rows = list(csv.DictReader(cs.open()))
    assert len(rows) == len(doc["steps"]) == rec["n_actions"] == sum(len(a) for a in plan.robots)
    assert {int(r["robot"]) for r in rows} == {0, 1, 2}
    assert max(float(r["t_end"]) for r in rows if r["kind"] in ("toss", "place")) == pytest.approx(rec["makespan"])


def test_read_fleet_plan_refuses_a_file_that_is_not_a_plan(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(tp.TidyplanError, match="bad.json: cannot read a fleet plan"):
        read_fleet_plan(bad)
