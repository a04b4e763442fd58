"""The plan back to the robot (issue 22): timed steps in the map frame, JSON / CSV / nav2 files
that plain readers load, and a plan replayed from its metres giving the same t_total."""

import csv
import json
import math

import numpy as np
import pytest
import yaml

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.study.export import STEP_FIELDS, actions_from_steps, nav2_waypoints, plan_steps

from test_maps import ROOM, write_map

SCEN = """grid: {map: map.yaml, cell_m: 0.1}
robot: {start: {m: [0.0, 0.0]}}
receptacles: {bin: {m: [0.25, 0.25]}, shelf: {m: [-0.75, -0.25]}}
objects:
  - {at: {m: [-0.35, 0.35]}, primitive: toss, receptacle: bin, name: sock}
  - {at: {m: [0.35, -0.25]}, primitive: place, receptacle: shelf, name: cup}
planners: [greedy]
"""


@pytest.fixture
def home(tmp_path):
    write_map(tmp_path, ROOM, origin="[-1.0, -0.5, 0.0]")
    p = tmp_path / "s.yaml"
    p.write_text(SCEN)
    return p


def world_and_plan(path):
    (sc,) = tp.load_instances(path)
    world = tp.World.from_scenario(sc)
    plan = tp.make_planner("greedy").plan(tp.CleanupMDP(world))
    return world, plan.actions


def test_steps_replayed_from_their_metres_give_the_same_t_total(home):
    world, actions = world_and_plan(home)
    t_total = tp.simulate(world, actions).t_total
    steps = plan_steps(world, actions)
    assert steps[-1]["t_end"] == pytest.approx(t_total)
    assert all(a["t_end"] == pytest.approx(b["t_start"]) for a, b in zip(steps, steps[1:]))
    assert {s["kind"] for s in steps} == {"move", "toss", "pick", "place"}
    # only the metres and the names: the simulator gives the same t_total
    again = actions_from_steps(world, json.loads(json.dumps(steps)))
    assert again == [int(a) for a in actions]
    assert tp.simulate(world, again).t_total == pytest.approx(t_total)
    # poses are in the map frame (origin -1, -0.5; 0.1 m cells: centres at .05)
    fr = world.scenario.map_frame
    for s in steps:
        cx, cy = fr.cell_of(s["x"], s["y"])
        assert fr.metres_of((cx, cy)) == pytest.approx((s["x"], s["y"]))
        assert -1.0 < s["x"] < 0.5 and -0.5 < s["y"] < 0.5
    pick = next(s for s in steps if s["kind"] == "pick")
    assert pick["object"] == "cup" and pick["receptacle"] == "shelf"


def test_headings_follow_the_moves(home):
    world, actions = world_and_plan(home)
    steps = plan_steps(world, actions)
    prev = world.scenario.map_frame.metres_of(world.scenario.start)
    for s in steps:
        if s["kind"] == "move":
            assert s["yaw"] == pytest.approx(math.atan2(s["y"] - prev[1], s["x"] - prev[0]))
        prev = (s["x"], s["y"])


def test_nav2_drives_are_pose_stamped_in_the_map_frame(home):
    world, actions = world_and_plan(home)
    steps = plan_steps(world, actions)
    drives = nav2_waypoints(steps)
    assert sum(len(d["poses"]) for d in drives) == sum(s["kind"] == "move" for s in steps)
    assert [d["then"]["action"] for d in drives if d["then"]] == [s["kind"] for s in steps if s["kind"] != "move"]
    p = drives[0]["poses"][0]
    assert p["header"]["frame_id"] == "map" and set(p["header"]["stamp"]) == {"sec", "nanosec"}
    q = p["pose"]["orientation"]
    assert q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2 == pytest.approx(1.0)
    assert 2 * math.atan2(q["z"], q["w"]) == pytest.approx(steps[0]["yaw"])


def test_export_command_writes_files_yaml_and_csv_readers_load(home, tmp_path, capsys):
    out = tmp_path / "ex"
    assert main(["export", str(home), "--planner", "greedy", "--out", str(out)]) == 0
    world, actions = world_and_plan(home)
    t_total = tp.simulate(world, actions).t_total
    doc = json.loads((out / "s-ep0-greedy.json").read_text())
    assert doc["frame"] == "map" and doc["origin"] == [-1.0, -0.5] and doc["t_total"] == pytest.approx(t_total)
    with open(out / "s-ep0-greedy.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == STEP_FIELDS and len(rows) == len(actions)
    assert float(rows[-1]["t_end"]) == pytest.approx(t_total)
    drives = yaml.safe_load((out / "s-ep0-greedy.nav2.yaml").read_text())
    assert drives[0]["poses"][0]["header"]["frame_id"] == "map"
    assert "t_total" in capsys.readouterr().out


def test_export_bad_flags_refused_in_one_line(home, tmp_path, capsys):
    assert main(["export", str(home), "--planner", "nope", "--out", str(tmp_path / "x")]) == 2
    f = tmp_path / "afile"
    f.write_text("")
    assert main(["export", str(home), "--planner", "greedy", "--out", str(f)]) == 2
    err = capsys.readouterr().err
    assert "unknown planner 'nope'" in err and "expected a folder" in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_run_out_writes_each_runs_plan(home, tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(home), "--out", str(out), "--workers", "1"]) == 0
    rec = json.loads((out / "records.jsonl").read_text().splitlines()[0])
    doc = json.loads((out / "plans" / "s-ep0-greedy-default.json").read_text())
    assert doc["t_total"] == pytest.approx(rec["t_total"])
    assert (out / "plans" / "s-ep0-greedy-default.csv").exists()


def test_export_without_a_map_uses_cell_m_from_origin_zero(write_yaml, tmp_path):
    p = write_yaml("grid: {size: [6, 4], cell_m: 0.5}\nrobot: {start: [0, 0]}\nreceptacles: {bin: [5, 3]}\n"
                   "objects: [{at: [3, 1], primitive: toss, receptacle: bin}]\n")
    world, actions = world_and_plan(p)
    steps = plan_steps(world, actions)
    assert steps[0]["x"] in (0.25, 0.75) and np.isclose(steps[-1]["t_end"], tp.simulate(world, actions).t_total)


def test_records_keep_cells_and_carry_the_map_frame(home, tmp_path, capsys):
    from tidyplan.study.records import record_from_json

    assert main(["run", str(home), "--json", "--workers", "1"]) == 0
    (rec,) = json.loads(capsys.readouterr().out)
    assert rec["grid"] == [15, 10] and "plan_actions" not in rec
    assert rec["map"]["origin"] == [-1.0, -0.5] and rec["map"]["cell_m"] == 0.1
    assert rec["map"]["start_m"] == [0.05, 0.05] and rec["map"]["source"].endswith("map.yaml")
    assert record_from_json(rec).map == rec["map"]
    with pytest.raises(ValueError, match="field 'map'"):
        record_from_json({**rec, "map": 3})


def test_records_without_a_map_carry_no_map(write_yaml, capsys):
    p = write_yaml("grid: {size: [6, 4]}\nrobot: {start: [0, 0]}\nreceptacles: {bin: [5, 3]}\n"
                   "objects: [{at: [3, 1], primitive: toss, receptacle: bin}]\n")
    assert main(["run", str(p), "--json", "--workers", "1"]) == 0
    (rec,) = json.loads(capsys.readouterr().out)
    assert rec["map"] is None and "plan_actions" not in rec


def test_run_out_names_its_plans_on_a_line_of_their_own(home, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(home), "--out", str(out), "--workers", "1"]) == 0
    flat = "".join(capsys.readouterr().err.split())  # whitespace dropped: a console may fold long lines
    assert flat.count("wrote8filesto") == 1 and "improvement.svgplans:" in flat
    assert f"plans:1run(s)astimedstepsinmetres(JSON,CSV)in{out / 'plans'}" in flat
