"""The fleet's world and plan format (SPEC 9): ``FleetWorld`` holds every robot's start, reach,
basket and speed; ``FleetPlan`` is one action list per robot (codes, ``wait(s)``, ``place(i)``)
that round-trips through JSON exactly and refuses a malformed entry naming its robot and step."""

import json

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.fleet.plan import FleetPlan, Place, Wait, action_label
from tidyplan.fleet.world import FleetWorld

SC = dict(width=8, height=5, start=(0, 0), receptacles=(("bin", (7, 4)), ("box", (0, 4))),
          objects=(tp.ObjectSpec((3, 2), "toss", "bin"), tp.ObjectSpec((5, 1), "place", "box")))


def test_fleet_world_holds_every_robot():
    fl = tp.Fleet((tp.RobotSpec((0, 0), 0.45, 1, 1), tp.RobotSpec((6, 0), 0.3, 2, 3)), "ignore", "sum")
    fw = FleetWorld.from_scenario(tp.Scenario(**SC, fleet=fl))
    assert fw.n_robots == 2 and fw.n_objects == 2 and (fw.collisions, fw.objective) == ("ignore", "sum")
    assert fw.starts.tolist() == [0, 6] and fw.reach.tolist() == [1, 2] and fw.capacity.tolist() == [1, 3]
    assert fw.s_per_cell.tolist() == [2 / 0.45, 2 / 0.3]
    r1 = fw.robot_world(1)
    assert (r1.start, r1.reach, r1.s_per_cell) == (6, 2, 2 / 0.3) and r1.obj_cell is fw.world.obj_cell
    assert fw.robot_world(0).start == fw.world.start == 0


def test_plain_scenario_is_a_fleet_of_one():
    fw = FleetWorld.from_scenario(tp.Scenario(**SC, capacity=2))
    assert fw.n_robots == 1 and fw.capacity.tolist() == [2] and fw.collisions == "avoid" and fw.objective == "makespan"


def test_json_round_trip_is_exact():
    plan = FleetPlan(([2, 1, np.int64(9), Wait(0.1 + 0.2), 8], [Place(1), Wait(3), 10], []))
    data = json.loads(json.dumps(plan.to_json()))
    assert data == {"robots": [[2, 1, 9, {"wait": 0.30000000000000004}, 8], [{"place": 1}, {"wait": 3.0}, 10], []]}
    back = FleetPlan.from_json(data)
    assert back == plan and back.robots[0][3].seconds == 0.1 + 0.2 and FleetPlan.from_json(data["robots"]) == plan
    assert [action_label(a) for a in plan.robots[0]] == ["E", "NE", "pick(0)", "wait(0.3)", "place"]
    assert FleetPlan.single([0, 9]).robots == ((0, 9),)


@pytest.mark.parametrize("entry, words", [
    (True, "bool"), (2.0, "float"), (-1, "outside"), ("N", "str"), ({"wait": -1}, "finite number >= 0"),
    ({"wait": float("inf")}, "finite number >= 0"), ({"wait": True}, "finite number >= 0"),
    ({"place": -2}, "object index >= 0"), ({"place": 1.0}, "object index >= 0"), ({"jump": 1}, "{wait: seconds}"),
])
def test_malformed_entry_names_robot_and_step(entry, words):
    with pytest.raises(tp.FleetPlanError) as ei:
        FleetPlan.from_json({"robots": [[0, 2], [4, 4, entry]]})
    e = ei.value
    assert (e.robot, e.step, e.kind, e.time) == (1, 2, "malformed", None)
    assert "robot 1, step 2" in str(e) and words in str(e)
    assert isinstance(e, tp.InvalidPlanError) and isinstance(e, tp.TidyplanError)


@pytest.mark.parametrize("data", [{"robot": [[0]]}, "N E", [[0], "E"], 3])
def test_malformed_plan_is_refused(data):
    with pytest.raises(tp.FleetPlanError, match="invalid fleet plan"):
        FleetPlan.from_json(data)
