"""The fleet front ends (SPEC 9, issue 21 item 7): ``run --out`` plan files, ``show`` and
``animate`` of fleets, all read from the fleet judge's schedule."""

import csv
import json
from pathlib import Path

import pytest

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.fleet.baseline import fleet_baseline
from tidyplan.fleet.judge import judge
from tidyplan.fleet.world import FleetWorld
from tidyplan.study.fleet_export import read_fleet_plan
from tidyplan.viz.fleet import FleetTimeline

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


TWO_ROBOTS = """
name: two
grid: {size: [6, 4]}
robot: {start: [0, 0], capacity: 2}
receptacles: {bin: [5, 3]}
objects:
  - {at: [2, 0], primitive: place, receptacle: bin}
  - {at: [3, 2], primitive: place, receptacle: bin}
  - {at: [1, 3], primitive: toss, receptacle: bin}
fleet: {robots: [{start: [0, 0]}, {start: [5, 0]}]}
"""



def _two_robots(write_yaml):
    path = write_yaml(TWO_ROBOTS, "two.yaml")
    return path, FleetWorld.from_scenario(tp.load_instances(path)[0])


def test_animate_draws_a_two_robot_fleet_from_the_judges_timeline(write_yaml, tmp_path, capsys):
    path, fw = _two_robots(write_yaml)
    out = tmp_path / "fleet.gif"
    assert main(["animate", str(path), "-p", "greedy", "--out", str(out), "--max-frames", "12", "--fps", "4"]) == 0
    text = capsys.readouterr().out
    res = judge(fw, fleet_baseline(fw))
    assert f"greedy: makespan {res.makespan:.2f} s" in text and out.is_file()
    from PIL import Image

    with Image.open(out) as im:
        assert 2 <= im.n_frames <= 12


def test_the_fleet_timeline_is_the_judges_schedule(write_yaml):
    path, fw = _two_robots(write_yaml)
    plan = fleet_baseline(fw)
    tl = FleetTimeline.of(fw, "greedy", plan)
    res = judge(fw, plan)
    start = tl.state(0.0)
    assert start["cells"] == [int(c) for c in fw.starts] and start["on_floor"].all() and start["baskets"] == [(), ()]
    end = tl.state(tl.t_total)
    assert not end["on_floor"].any() and end["baskets"] == [(), ()]
    assert tl.replay.done_t.max() == res.makespan and "done at" in tl.title(res.makespan)
    for r, steps in enumerate(res.schedule):  # every robot's cell after each step is the judge's
        for st in steps:
            last = max(o.index for o in steps if o.t1 <= st.t1 + 1e-9)
            assert tl.state(st.t1)["cells"][r] == steps[last].target
    # something rides in a basket at some instant: a pick's end until its place
    assert any(any(tl.state(t)["baskets"]) for t in tl.events)


def test_show_marks_every_robots_start(write_yaml, tmp_path, capsys):
    from tidyplan.viz.fleet import FleetView, draw_fleet, robot_colour

    path, fw = _two_robots(write_yaml)
    out = tmp_path / "two.png"
    assert main(["show", str(path), "--out", str(out)]) == 0 and out.is_file()
    fig = draw_fleet(fw)
    (ax,) = fig.axes
    marks = [ln for ln in ax.lines if ln.get_marker() == "x" and ln.get_visible()]
    assert sorted((tuple(ln.get_xydata()[0]), ln.get_color()) for ln in marks) == sorted(
        ((float(c % 6), float(c // 6)), robot_colour(r)) for r, c in enumerate(fw.starts))
    assert robot_colour(0) != robot_colour(1)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "robot 0" in labels and "robot 1" in labels and "start" in labels
