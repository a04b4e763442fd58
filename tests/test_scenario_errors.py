"""Bad scenario files are refused with one message naming the file, the field and the fix;
the CLI exits 2 without a traceback and without half-written output. One test per class."""

import pytest

import tidyplan as tp
from tidyplan.cli.app import main

BASE = """\
grid: {size: [10, 8]}
robot: {start: [1, 1]}
receptacles: {drawer: [9, 7], bin: [0, 7]}
objects:
  - {at: [5, 5], primitive: toss, receptacle: bin}
  - {at: [3, 2], primitive: place, receptacle: drawer}
"""


def err_of(write_yaml, text):
    p = write_yaml(text)
    with pytest.raises(tp.ScenarioError) as ei:
        tp.load_instances(p)
    e = ei.value
    assert e.file == str(p)
    assert str(p) in str(e)
    return e


def test_base_is_valid(write_yaml):
    (sc,) = tp.load_instances(write_yaml(BASE))
    assert (sc.width, sc.height, sc.n_objects, sc.n_toss) == (10, 8, 2, 1)


def test_unknown_key(write_yaml):
    e = err_of(write_yaml, BASE.replace("robot: {", "robot: {speed: 3, "))
    assert e.field == "robot.speed"
    assert "unknown key 'speed'" in e.detail and "v_peak" in e.detail


def test_unknown_top_level_key(write_yaml):
    e = err_of(write_yaml, BASE + "colour: red\n")
    assert e.field == "colour" and "unknown key" in e.detail


def test_wrong_type(write_yaml):
    e = err_of(write_yaml, BASE.replace("v_peak", "").replace("robot: {start: [1, 1]}", "robot: {start: [1, 1], v_peak: fast}"))
    assert e.field == "robot.v_peak" and "fast" in e.detail


def test_wrong_cell_shape(write_yaml):
    e = err_of(write_yaml, BASE.replace("start: [1, 1]", "start: [1, 1, 2]"))
    assert e.field == "robot.start" and "[x, y]" in e.detail


def test_bad_primitive(write_yaml):
    e = err_of(write_yaml, BASE.replace("primitive: toss", "primitive: throw"))
    assert e.field == "objects[0].primitive" and "'toss'" in e.detail


def test_cell_off_grid(write_yaml):
    e = err_of(write_yaml, BASE.replace("at: [5, 5]", "at: [10, 5]"))
    assert e.field == "objects[0].at" and "outside the 10x8 grid" in e.detail


def test_obstacle_rect_off_grid(write_yaml):
    e = err_of(write_yaml, BASE + "obstacles: [{rect: [8, 0, 12, 1]}]\n")
    assert e.field == "obstacles[0]" and "outside" in e.detail


def test_two_items_on_one_cell(write_yaml):
    e = err_of(write_yaml, BASE.replace("at: [3, 2]", "at: [5, 5]"))
    assert e.field == "objects[1].at" and "already taken by objects[0].at" in e.detail


def test_object_on_obstacle(write_yaml):
    e = err_of(write_yaml, BASE + "obstacles: [[5, 5]]\n")
    assert e.field == "objects[0].at" and "obstacle" in e.detail


def test_missing_receptacle(write_yaml):
    e = err_of(write_yaml, BASE.replace("receptacle: drawer", "receptacle: sink"))
    assert e.field == "objects[1].receptacle" and "'sink'" in e.detail and "drawer, bin" in e.detail


def test_negative_time(write_yaml):
    e = err_of(write_yaml, BASE.replace("start: [1, 1]", "start: [1, 1], t_pick: -1"))
    assert e.field == "robot.t_pick" and "greater than or equal to 0" in e.detail


def test_zero_speed(write_yaml):
    e = err_of(write_yaml, BASE.replace("start: [1, 1]", "start: [1, 1], v_peak: 0"))
    assert e.field == "robot.v_peak" and "greater than 0" in e.detail


def test_toss_more_than_objects(write_yaml):
    text = BASE.split("objects:")[0] + "random: {objects: 3, toss: 5}\n"
    e = err_of(write_yaml, text)
    assert e.field == "random.toss" and "toss <= objects" in e.detail


def test_yaml_syntax_error_has_line_number(write_yaml):
    e = err_of(write_yaml, BASE.replace("robot: {start: [1, 1]}", "robot: {start: [1, 1]"))
    assert e.field.startswith("line ") and "YAML syntax error" in e.detail


def test_empty_file(write_yaml):
    e = err_of(write_yaml, "")
    assert "empty" in e.detail


def test_top_level_not_a_mapping(write_yaml):
    e = err_of(write_yaml, "- 1\n- 2\n")
    assert "mapping" in e.detail


def test_missing_required(write_yaml):
    e = err_of(write_yaml, "grid: {size: 5}\nreceptacles: {bin: [0, 0]}\n")
    assert e.field == "objects" and "missing" in e.detail
    e = err_of(write_yaml, "receptacles: {bin: [0, 0]}\nobjects: []\n")
    assert e.field == "grid" and "missing" in e.detail


def test_both_objects_and_random(write_yaml):
    e = err_of(write_yaml, BASE + "random: {objects: 2}\n")
    assert e.field == "random" and "not both" in e.detail


def test_receptacle_list_needs_random(write_yaml):
    e = err_of(write_yaml, BASE.replace("{drawer: [9, 7], bin: [0, 7]}", "[drawer, bin]"))
    assert e.field == "receptacles"


def test_bad_planner_entry(write_yaml):
    e = err_of(write_yaml, BASE + "planners: [{budget: {iterations: 3}}]\n")
    assert e.field.startswith("planners[0]")


def test_file_not_found(tmp_path):
    with pytest.raises(tp.ScenarioError, match="file not found"):
        tp.load_instances(tmp_path / "nope.yaml")


def test_infeasible_names_unreachable_items(write_yaml):
    # The drawer at (9, 7) is walled in by obstacles; object 1 (place -> drawer) can never be done.
    e = err_of(write_yaml, BASE + "obstacles: [[8, 7], [8, 6], [9, 6]]\n")
    assert isinstance(e, tp.InfeasibleScenarioError)
    assert "drawer" in e.detail and "object 1" in e.detail and "object 0" not in e.detail


def test_infeasible_enclosed_object(write_yaml):
    e = err_of(write_yaml, BASE + "obstacles: [{rect: [4, 4, 6, 4]}, {rect: [4, 6, 6, 6]}, [4, 5], [6, 5]]\n")
    assert isinstance(e, tp.InfeasibleScenarioError)
    assert "object 0" in e.detail and "receptacle" not in e.detail.split(";")[1]


@pytest.mark.parametrize("cmd", [["run"], ["validate"], ["run", "--json"]])
def test_cli_bad_file_exits_2_without_traceback(write_yaml, capsys, cmd):
    p = write_yaml(BASE.replace("robot: {", "robot: {speed: 3, "))
    rc = main([cmd[0], str(p)] + cmd[1:])
    out, err = capsys.readouterr()
    assert rc == 2
    assert out == ""  # nothing half-written on stdout
    assert "Traceback" not in err and str(p) in err and "robot.speed" in err


def test_cli_unknown_planner(write_yaml, capsys):
    rc = main(["run", str(write_yaml(BASE)), "--planner", "nosuch"])
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and "unknown planner 'nosuch'" in err and "greedy" in err
