"""Conflict repair in the path layer (issue 21 item 3 beyond SIPP): on floors of two rooms joined
by one-cell corridors, where a fixed priority order leaves robots parked in each other's only way,
the fleet greedy and the fleet ordering still give plans the judge accepts, and none deadlocks; a
parked robot makes way (drives to a wait spot off the corridor), a robot that cannot is re-ranked,
and what no repair can solve is refused with a reason."""

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.fleet.baseline import fleet_baseline
from tidyplan.fleet.judge import judge
from tidyplan.fleet.repair import Deadlock
from tidyplan.fleet.world import FleetWorld, check_fleet_feasible
from tidyplan.planners.ordering import OrderingPlanner


def two_rooms(rng, k, capacity, objective, corridor_len=None):
    """Two rooms (3-4 x 3-4) joined by a one-cell corridor of 1-3 cells (a dead-end side pocket
    on half of the floors), ``k`` robots, 3-6 objects, a receptacle in each room."""
    rw, rh = int(rng.integers(3, 5)), int(rng.integers(3, 5))
    L = int(corridor_len if corridor_len is not None else rng.integers(1, 4))
    w, h = 2 * rw + L, rh
    cy = int(rng.integers(rh))
    blocked = {(x, y) for x in range(rw, rw + L) for y in range(h) if y != cy}
    if rng.random() < 0.5 and h > 1:  # a one-cell pocket beside the corridor
        blocked.discard((rw + L // 2, (cy + 1) % h))
    free = [(x, y) for y in range(h) for x in range(w) if (x, y) not in blocked]
    order = rng.permutation(len(free))
    left = [free[i] for i in order if free[i][0] < rw]
    right = [free[i] for i in order if free[i][0] >= rw + L]
    rest = [free[i] for i in order if free[i] not in left[:1] and free[i] not in right[:1]]
    n = int(rng.integers(3, 7))
    cells = rest[:k + n]
    objs = tuple(tp.ObjectSpec(c, "toss" if rng.random() < 0.3 else "place", ["bin", "box"][int(rng.integers(2))])
                 for c in cells[k:])
    sc = tp.Scenario(width=w, height=h, start=cells[0], receptacles=(("bin", left[0]), ("box", right[0])),
                     obstacles=tuple(sorted(blocked)), objects=objs, capacity=capacity,
                     fleet=tp.Fleet(tuple(tp.RobotSpec(c, capacity=capacity) for c in cells[:k]), "avoid",
                                    objective))
    fw = FleetWorld.from_scenario(sc)
    check_fleet_feasible(fw)
    return fw


def _corridor_floors(seed, count):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        k, cap = int(rng.integers(2, 5)), int(rng.integers(1, 3))
        try:
            out.append(two_rooms(rng, k, cap, ["makespan", "sum"][len(out) % 2]))
        except tp.ScenarioError:
            continue
    return out


def test_every_plan_on_corridor_floors_is_valid_and_none_deadlocks():
    """20 seeded two-room floors (2-4 robots, baskets of 1 and 2, makespan and sum): before the
    repair, the fleet greedy deadlocked on 5 of them (robots parked in the corridor)."""
    floors = _corridor_floors(0, 20)
    assert {fw.n_robots for fw in floors} == {2, 3, 4} and {int(fw.capacity[0]) for fw in floors} == {1, 2}
    assert {fw.objective for fw in floors} == {"makespan", "sum"}
    for fw in floors:
        greedy = judge(fw, fleet_baseline(fw))  # raises on a deadlock or an invalid plan
        plan, stats = OrderingPlanner(seed=0).plan_fleet(fw, tp.Budget(iterations=60))
        res = judge(fw, plan)
        for r in (greedy, res):
            assert sum(x.objects for x in r.robots) == fw.n_objects
        assert res.t_total <= greedy.t_total + 1e-9


def _swap_floor():
    """Two 2 x 2 rooms joined by a one-cell corridor (x 2..6 on row 0, a pocket at (4, 1)); the box at (0, 1), the bin at (8, 1). Robot 0 at (1, 1) lifts object 0 at (0, 0) for
    the bin, robot 1 at (7, 1) object 1 at (8, 0) for the box: they must pass in the corridor."""
    sc = tp.Scenario(width=9, height=2, start=(1, 1), receptacles=(("box", (0, 1)), ("bin", (8, 1))),
                     obstacles=((2, 1), (3, 1), (5, 1), (6, 1)),
                     objects=(tp.ObjectSpec((0, 0), "place", "bin"), tp.ObjectSpec((8, 0), "place", "box")),
                     fleet=tp.Fleet((tp.RobotSpec((1, 1)), tp.RobotSpec((7, 1)))))
    return FleetWorld.from_scenario(sc)


def test_a_corridor_swap_makes_the_parked_robot_step_aside():
    """Robot 0 places from (7, 0), the corridor's only way into robot 1's room, and parks there:
    robot 1 would wait for good. Before the repair this was refused as a deadlock; now robot 0
    steps aside to (8, 0) and robot 1 passes."""
    fw = _swap_floor()
    plan = fleet_baseline(fw)
    res = judge(fw, plan)
    assert [r.objects for r in res.robots] == [1, 1]
    r0 = [fw.world.xy(st.target) for st in res.schedule[0]]
    assert (7, 0) in r0 and r0[-1] == (8, 0)  # it placed from (7, 0), then made way
    assert any(isinstance(a, tp.Wait) for a in plan.robots[1])


def test_a_robot_parked_in_a_dead_end_corridor_is_re_ranked():
    """No wait spot: robot 1 parks at (3, 0) in robot 0's only way to the bin, and nothing is off
    that way. Re-ranked (robot 1 first), robot 1 does the job and robot 0 stays home."""
    sc = tp.Scenario(width=8, height=1, start=(0, 0), receptacles=(("bin", (7, 0)),),
                     objects=(tp.ObjectSpec((1, 0), "place", "bin"),),
                     fleet=tp.Fleet((tp.RobotSpec((0, 0)), tp.RobotSpec((3, 0)))))
    fw = FleetWorld.from_scenario(sc)
    with pytest.raises(Deadlock):
        fleet_baseline(fw, ranking=(0, 1))  # SPEC 9's own order, unrepaired by re-ranking
    plan = fleet_baseline(fw)
    assert plan.robots[0] == () and judge(fw, plan).robots[1].objects == 1


def test_what_no_repair_resolves_is_refused_with_a_reason():
    """bin | robot 0 | robot 1 | object: robot 1 cannot leave (2, 0) before the object is lifted,
    and whoever lifts it must then pass the other to place it. Feasible for one robot alone,
    impossible for two: refused, naming the robot and its cell, never a plan the judge rejects."""
    sc = tp.Scenario(width=4, height=1, start=(1, 0), receptacles=(("bin", (0, 0)),),
                     objects=(tp.ObjectSpec((3, 0), "place", "bin"),),
                     fleet=tp.Fleet((tp.RobotSpec((1, 0)), tp.RobotSpec((2, 0)))))
    fw = FleetWorld.from_scenario(sc)
    with pytest.raises(Deadlock, match=r"robot \d is blocked at \[\d, 0\] for good.*deadlock.*collisions: ignore"):
        fleet_baseline(fw)
    with pytest.raises(tp.PlannerRefusedError, match="no collision-free plan"):
        OrderingPlanner().plan_fleet(fw, tp.Budget(iterations=50))
