"""SPEC 9's scenario fields (``robot.capacity``, ``fleet:``): loaded into ``Scenario.fleet`` and
``Scenario.capacity``, bad ones refused with one message naming the file, the field and the fix,
the CLI exiting 2; random starts never on a cut cell; files without them unchanged."""

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.model.cut_cells import is_cut_cell
from tidyplan.study.records import scenario_hash

from test_scenario_errors import BASE, err_of  # the base file and the error helper of the loader's tests


def test_fleet_with_starts_and_overrides_loads(write_yaml):
    text = BASE.replace("start: [1, 1]", "start: [1, 1], capacity: 2") + (
        "fleet:\n  robots: [{}, {start: [6, 1], v_peak: 0.3, capacity: 1}, {start: [8, 3], reach: 2}]\n"
        "  collisions: ignore\n  objective: sum\n")
    (sc,) = tp.load_instances(write_yaml(text))
    assert sc.is_fleet and sc.capacity == 2 and sc.start == (1, 1)
    assert sc.fleet.collisions == "ignore" and sc.fleet.objective == "sum"
    assert sc.robots == (tp.RobotSpec((1, 1), 0.45, 1, 2), tp.RobotSpec((6, 1), 0.3, 1, 1),
                         tp.RobotSpec((8, 3), 0.45, 2, 2))


def test_robot_count_draws_the_other_starts_reproducibly(write_yaml):
    p = write_yaml(BASE + "fleet: {robots: 4}\n")
    (a,), (b,) = tp.load_instances(p), tp.load_instances(p)
    assert a == b and a.fleet.n_robots == 4 and a.fleet.robots[0].start == (1, 1)
    starts = [r.start for r in a.robots]
    taken = {(9, 7), (0, 7), (5, 5), (3, 2)}
    assert len(set(starts)) == 4 and not taken & set(starts)
    assert a.fleet.collisions == "avoid" and a.fleet.objective == "makespan"  # the defaults


def test_capacity_alone_is_a_fleet_of_one(write_yaml):
    (sc,) = tp.load_instances(write_yaml(BASE.replace("start: [1, 1]", "start: [1, 1], capacity: 3")))
    assert sc.is_fleet and sc.fleet is None and sc.robots == (tp.RobotSpec((1, 1), 0.45, 1, 3),)


def test_without_fleet_fields_nothing_changes(write_yaml):
    """Same instance, same hash as the pins of the files of sections 1-8 (tests/test_hardening.py
    pins the hashes of the shipped scenarios); capacity 1 without fleet is not a fleet."""
    (sc,) = tp.load_instances(write_yaml(BASE))
    assert not sc.is_fleet and sc.capacity == 1 and sc.fleet is None
    (sc1,) = tp.load_instances(write_yaml(BASE.replace("start: [1, 1]", "start: [1, 1], capacity: 1"), "scenario.yml"))
    assert sc1 == sc and scenario_hash(sc1) == scenario_hash(sc)
    (fl,) = tp.load_instances(write_yaml(BASE + "fleet: {robots: 1}\n", "f1.yaml"))
    assert fl.is_fleet and scenario_hash(fl) != scenario_hash(sc)


def test_random_fleet_of_one_draws_the_same_floor(write_yaml):
    rand = BASE.split("objects:")[0] + "random: {objects: 5, toss: 2, seed: 4, episodes: 3}\n"
    plain = tp.load_instances(write_yaml(rand))
    fleet = tp.load_instances(write_yaml(rand + "fleet: {robots: 3}\n", "fleet.yaml"))
    assert [(s.objects, s.start) for s in plain] == [(s.objects, s.start) for s in fleet]


@pytest.mark.parametrize("text, field, words", [
    (BASE.replace("start: [1, 1]", "start: [1, 1], capacity: 0"), "robot.capacity", "greater than or equal to 1"),
    (BASE + "fleet: {robots: 0}\n", "fleet.robots", "1..1000"),
    (BASE + "fleet: {robots: []}\n", "fleet.robots", "list of 1..1000"),
    (BASE + "fleet: {robots: many}\n", "fleet.robots", "'many'"),
    (BASE + "fleet: {robots: 1001}\n", "fleet.robots", "1..1000"),
    (BASE + "fleet: {robots: [{}, {capacity: 0}]}\n", "fleet.robots[1].capacity", "greater than or equal to 1"),
    (BASE + "fleet: {robots: [{}, {speed: 2}]}\n", "fleet.robots[1].speed", "v_peak"),
    (BASE + "fleet: {robots: 2, colisions: avoid}\n", "fleet.colisions", "did you mean 'collisions'"),
    (BASE + "fleet: {robots: 2, collisions: sometimes}\n", "fleet.collisions", "'avoid' or 'ignore'"),
    (BASE + "fleet: {robots: 2, objective: fastest}\n", "fleet.objective", "'makespan' or 'sum'"),
])
def test_bad_field_values(write_yaml, text, field, words):
    e = err_of(write_yaml, text)
    assert e.field == field and words in e.detail and "more problem" not in e.detail


@pytest.mark.parametrize("fleet, field, words", [
    ("{starts: [[1, 1], [1, 1]]}", "fleet.starts[1]", "already taken by robot.start"),
    ("{starts: [[1, 1], [4, 4]]}", "fleet.starts[1]", "obstacle"),
    ("{starts: [[1, 1], [5, 5]]}", "fleet.starts[1]", "already taken by objects[0].at"),
    ("{starts: [[1, 1], [9, 7]]}", "fleet.starts[1]", "already taken by receptacles.drawer"),
    ("{starts: [[1, 1], [10, 7]]}", "fleet.starts[1]", "outside the 10x8 grid"),
    ("{robots: [{}, {start: [2, 2]}, {start: [2, 2]}]}", "fleet.robots[2].start", "already taken by fleet.robots[1]"),
    ("{robots: 3, starts: [[1, 1], [2, 2]]}", "fleet.starts", "2 start(s) for 3 robot(s)"),
    ("{robots: [{}, {start: [2, 2]}], starts: [[1, 1], [3, 3]]}", "fleet.robots[1].start", "give it once"),
    ("{starts: [[2, 1], [3, 3]]}", "fleet.starts[0]", "robot.start"),
    ("{robots: 80}", "fleet.robots", "only 74 free cell(s)"),
])
def test_bad_starts(write_yaml, fleet, field, words):
    e = err_of(write_yaml, BASE + "obstacles: [[4, 4]]\nfleet: " + fleet + "\n")
    assert e.field == field and words in e.detail


def test_too_many_robots_for_a_random_floor(write_yaml):
    e = err_of(write_yaml, BASE.split("objects:")[0] + "random: {objects: 10}\nfleet: {robots: 70}\n")
    assert e.field == "random.objects" and "69 more robot start(s)" in e.detail


@pytest.mark.parametrize("extra, field", [("observe: {radius: 3}\n", "fleet"), ("dynamics: {slip: 0.1}\n", "fleet")])
def test_modes_not_built_yet_are_refused(write_yaml, extra, field):
    e = err_of(write_yaml, BASE + "fleet: {robots: 2}\n" + extra)
    assert e.field == field and "not supported yet" in e.detail
    e = err_of(write_yaml, BASE.replace("start: [1, 1]", "start: [1, 1], capacity: 2") + extra)
    assert e.field == "robot.capacity" and "not supported yet" in e.detail


def test_cli_refuses_a_bad_fleet_with_exit_2(write_yaml, capsys):
    p = write_yaml(BASE + "fleet: {starts: [[1, 1], [1, 1]]}\n")
    assert main(["run", str(p)]) == 2
    out = capsys.readouterr()
    assert "fleet.starts[1]" in out.err and "Traceback" not in out.err and out.out == ""


# ----------------------------------------------------------------------------- cut cells, feasibility
CORRIDOR = """\
grid: {size: [7, 5]}
receptacles: {bin: [6, 4]}
obstacles: [{rect: [3, 0, 3, 1]}, {rect: [3, 3, 3, 4]}]
random: {objects: 1, toss: 1, seed: 0, episodes: 60}
fleet: {robots: 12}
"""


def test_random_starts_are_never_cut_cells(write_yaml):
    """A wall with a one-cell door at (3, 2): the door, and the cells that close a pocket, are cut
    cells; 60 episodes of 12 drawn starts never use one (a plain draw would: 12 of 31 cells)."""
    insts = tp.load_instances(write_yaml(CORRIDOR))
    floor = tp.World.from_scenario(insts[0]).static_free
    cuts = {(c % 7, c // 7) for c in np.flatnonzero(floor) if is_cut_cell(floor, 7, 5, int(c))}
    assert (3, 2) in cuts
    used = {r.start for sc in insts for r in sc.robots}
    assert not used & cuts and len(used) > 20


def test_cut_cell_check_agrees_with_networkx():
    import networkx as nx

    rng = np.random.default_rng(5)
    for _ in range(30):
        w, h = int(rng.integers(2, 9)), int(rng.integers(2, 9))
        floor = rng.random(w * h) < 0.7
        g = nx.grid_2d_graph(w, h)
        g.remove_nodes_from([(c % w, c // w) for c in range(w * h) if not floor[c]])
        for c in np.flatnonzero(floor):
            x, y = int(c) % w, int(c) // w
            comps = nx.number_connected_components(g.subgraph([n for n in g if n != (x, y)]))
            nbr = nx.node_connected_component(g, (x, y))
            rest = nx.number_connected_components(g.subgraph([n for n in nbr if n != (x, y)]))
            assert is_cut_cell(floor, w, h, int(c)) == (rest > 1), (w, h, floor, c, comps)


def test_feasible_when_another_robot_can_do_the_job(write_yaml):
    """Robot 0 is walled into a corner; robot 1 does everything: feasible for the fleet (any robot
    does any job), while the same floor with robot 0 alone is refused."""
    text = """\
grid: {size: [6, 4]}
robot: {start: [0, 0]}
receptacles: {bin: [5, 3]}
obstacles: [[1, 0], [1, 1], [0, 1]]
objects: [{at: [3, 2], primitive: toss, receptacle: bin}]
"""
    with pytest.raises(tp.InfeasibleScenarioError):
        tp.load_instances(write_yaml(text))
    (sc,) = tp.load_instances(write_yaml(text + "fleet: {starts: [[0, 0], [4, 0]]}\n", "f.yaml"))
    assert sc.fleet.n_robots == 2
    boxed = text.replace("[0, 1]]", "[0, 1], [3, 0], [2, 1], [3, 1]]")  # robot 1 walled in at (2, 0) too
    e = err_of(write_yaml, boxed + "fleet: {starts: [[0, 0], [2, 0]]}\n")
    assert isinstance(e, tp.InfeasibleScenarioError) and "object 0" in e.detail


def test_scenario_built_in_code_is_checked_like_a_file():
    base = dict(width=6, height=4, start=(0, 0), receptacles=(("bin", (5, 3)),),
                objects=(tp.ObjectSpec((3, 2), "toss", "bin"),))
    ok = tp.Scenario(**base, fleet=tp.Fleet((tp.RobotSpec((0, 0)), tp.RobotSpec((4, 0), capacity=2))))
    assert ok.fleet.n_robots == 2
    for fleet, field in [((tp.RobotSpec((1, 0)),), "fleet.robots[0].start"),
                         ((tp.RobotSpec((0, 0)), tp.RobotSpec((3, 2))), "fleet.robots[1].start"),
                         ((tp.RobotSpec((0, 0)), tp.RobotSpec((4, 0), capacity=0)), "fleet.robots[1].capacity"),
                         ((), "fleet.robots")]:
        with pytest.raises(tp.ScenarioError) as ei:
            tp.Scenario(**base, fleet=tp.Fleet(fleet))
        assert ei.value.field == field
    with pytest.raises(tp.ScenarioError) as ei:
        tp.Scenario(**base, capacity=0)
    assert ei.value.field == "capacity"


def test_single_robot_planners_refuse_a_fleet(write_yaml, capsys):
    # ordering plans fleets (tidyplan.fleet.ordering); rtdp is single-robot only
    p = write_yaml(BASE + "fleet: {robots: 2}\n")
    assert main(["run", str(p), "--json", "--planner", "rtdp"]) == 0
    import json

    recs = json.loads(capsys.readouterr().out)
    (rec,) = [r for r in recs if r["planner"] == "rtdp"]
    assert rec["valid"] is False and rec["t_total"] is None and "SPEC 9" in rec["refused"]
