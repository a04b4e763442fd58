"""The fleet baseline (SPEC 9's greedy for fleets): a fleet of one robot with capacity 1 is
section 6's greedy action for action on every golden scenario; several robots and baskets give
plans the judge accepts, with the claiming, capacity and delivery rules of SPEC 9."""

import numpy as np
import pytest

import tidyplan as tp
from conftest import GOLDEN, GOLDEN_FIGURES
from tidyplan.fleet.baseline import fleet_baseline
from tidyplan.fleet.judge import judge
from tidyplan.fleet.plan import Place
from tidyplan.fleet.world import FleetWorld


@pytest.mark.parametrize("fig", GOLDEN_FIGURES, ids=[f["file"] for f in GOLDEN_FIGURES])
def test_one_robot_is_todays_greedy_on_every_golden_figure(fig):
    (sc,) = tp.load_instances(GOLDEN / fig["file"])
    world = tp.World.from_scenario(sc)
    single = [int(a) for a in tp.make_planner("greedy").plan(tp.CleanupMDP(world)).actions]
    fw = FleetWorld.from_scenario(sc)
    plan = fleet_baseline(fw)
    assert list(plan.robots[0]) == single
    res = judge(fw, plan)
    assert res.makespan == res.t_sum == tp.simulate(world, single).t_total
    assert res.makespan == pytest.approx(fig["greedy_t_total"], abs=1e-6)


def corridor(starts, objects, capacity=1, collisions="ignore", recs=(("bin", (5, 1)),)):
    """An 11 x 2 floor, one second per cell (v_peak 2), t_pick 2, t_toss 1."""
    sc = tp.Scenario(width=11, height=2, start=starts[0], receptacles=recs,
                     objects=tuple(tp.ObjectSpec(c, p, r) for c, p, r in objects), v_peak=2.0, t_pick=2.0,
                     t_toss=1.0, capacity=capacity,
                     fleet=tp.Fleet(tuple(tp.RobotSpec(s, 2.0, 1, capacity) for s in starts), collisions))
    return FleetWorld.from_scenario(sc)


def test_each_robot_claims_what_it_reaches_soonest():
    fw = corridor([(0, 0), (10, 0)], [((8, 0), "toss", "bin"), ((2, 0), "toss", "bin")])
    plan = fleet_baseline(fw)
    assert plan.robots[0] == (2, 9 + 1) and plan.robots[1] == (6, 9 + 0)  # E then toss; W then toss
    res = judge(fw, plan)
    assert res.makespan == 2.0 and [r.objects for r in res.robots] == [1, 1]


def test_equal_times_lowest_index_claims_first():
    fw = corridor([(3, 0), (7, 0)], [((5, 0), "toss", "bin")])  # both one cell from reaching it
    plan = fleet_baseline(fw)
    assert plan.robots[0] == (2, 9) and plan.robots[1] == ()
    assert judge(fw, plan).makespan == 2.0


def test_a_basket_fills_then_delivers_nearest_receptacle_first():
    objs = [((2, 0), "place", "box"), ((3, 0), "place", "bin"), ((9, 0), "place", "box")]
    fw = corridor([(0, 0)], objs, capacity=2, collisions="avoid",
                  recs=(("bin", (5, 1)), ("box", (10, 1))))
    plan = fleet_baseline(fw)
    res = judge(fw, plan)
    assert res.valid and res.robots[0].objects == 3
    acts = plan.robots[0]
    picks = [a - 9 for a in acts if isinstance(a, int) and a >= 9]
    places = [a.obj for a in acts if isinstance(a, Place)]
    assert picks == [0, 1, 2] and places == [1, 0, 2]  # full after 0, 1: the bin is nearer than the box
    assert acts.index(9 + 2) > acts.index(Place(0))


def test_a_robot_with_nothing_in_reach_waits_for_the_floor_to_open():
    """Robot 1 is walled in by object 0, which robot 0 claims at once: robot 1 waits until its pick
    ends (t=2); robot 0, idle at that instant too and the lower index, then claims object 1, so
    robot 1 stops, and its trailing wait is dropped."""
    sc = tp.Scenario(width=8, height=3, start=(3, 1), receptacles=(("bin", (0, 2)),),
                     obstacles=((5, 0), (6, 0), (7, 0), (5, 2), (6, 2), (7, 2), (7, 1)),
                     objects=(tp.ObjectSpec((5, 1), "toss", "bin"), tp.ObjectSpec((0, 1), "toss", "bin")),
                     v_peak=2.0, t_toss=1.0,
                     fleet=tp.Fleet((tp.RobotSpec((3, 1), 2.0), tp.RobotSpec((6, 1), 2.0)), "ignore"))
    fw = FleetWorld.from_scenario(sc)
    plan = fleet_baseline(fw)
    assert plan.robots == ((2, 9, 6, 6, 6, 10), ())
    res = judge(fw, plan)
    assert res.makespan == 6.0 and res.t_sum == 6.0


def test_a_robot_blocked_at_an_instant_lets_the_others_decide_first():
    """A one-cell corridor under avoid: robot 0 decides first at t=0, but robot 1 is parked in its
    way; robot 0 lets robot 1 decide at that instant (it takes the object) instead of calling it a
    deadlock."""
    sc = tp.Scenario(width=8, height=1, start=(0, 0), receptacles=(("bin", (7, 0)),),
                     objects=(tp.ObjectSpec((6, 0), "toss", "bin"),),
                     fleet=tp.Fleet((tp.RobotSpec((0, 0)), tp.RobotSpec((2, 0)))))
    fw = FleetWorld.from_scenario(sc)
    plan = fleet_baseline(fw)
    assert plan.robots == ((), (2, 2, 2, 9))
    assert judge(fw, plan).robots[1].objects == 1


def _random_fleet(rng, collisions, n_objects=(1, 9), size=((4, 12), (3, 10))):
    w, h = int(rng.integers(*size[0])), int(rng.integers(*size[1]))
    k, n = int(rng.integers(2, 5)), int(rng.integers(*n_objects))
    cells = [(int(c) % w, int(c) // w) for c in rng.permutation(w * h)[:2 + k + n]]
    objs = tuple(tp.ObjectSpec(c, "toss" if rng.random() < 0.4 else "place", ["bin", "box"][int(rng.integers(2))])
                 for c in cells[2 + k:])
    cap = int(rng.integers(1, 4))
    sc = tp.Scenario(width=w, height=h, start=cells[2], receptacles=(("bin", cells[0]), ("box", cells[1])),
                     objects=objs, capacity=cap,
                     fleet=tp.Fleet(tuple(tp.RobotSpec(c, capacity=cap) for c in cells[2:2 + k]), collisions))
    fw = FleetWorld.from_scenario(sc)
    tp.fleet.world.check_fleet_feasible(fw)
    return fw


def _fleets_with_a_greedy_floor(seed, collisions, tries):
    """(fleet world, its judged fleet greedy) for ``tries`` random fleets of ``_random_fleet``,
    skipping those where a deadlock no repair resolves leaves no greedy floor to compare."""
    rng = np.random.default_rng(seed)
    for _ in range(tries):
        try:
            fw = _random_fleet(rng, collisions)
            greedy = judge(fw, fleet_baseline(fw))
        except (tp.ScenarioError, tp.PlannerRefusedError):
            continue
        yield fw, greedy


@pytest.mark.parametrize("collisions", ["ignore", "avoid"])
def test_random_fleets_give_plans_the_judge_accepts(collisions):
    """60 random fleets (2-4 robots, baskets of 1-3): every plan is judged valid; under avoid some
    legs wait for other robots."""
    rng = np.random.default_rng(3)
    n_ok = waits = 0
    for case in range(60):
        try:
            fw = _random_fleet(rng, collisions)
        except tp.ScenarioError:
            continue
        plan = fleet_baseline(fw)
        res = judge(fw, plan)
        assert sum(r.objects for r in res.robots) == fw.n_objects
        n_ok += 1
        waits += sum(isinstance(a, tp.Wait) for acts in plan.robots for a in acts)
    assert n_ok >= 50
    if collisions == "avoid":
        assert waits >= 10


def test_avoid_legs_wait_for_a_crossing_robot():
    """Two one-cell corridors crossing at (3, 3): robot 0 drives east to object 0, robot 1 north to
    object 1, both through the crossing at the same time. Under ignore the plans collide (the
    judge refuses them on the avoid floor); under avoid robot 1 waits until robot 0 has passed."""
    walls = tuple((x, y) for x in range(7) for y in range(7) if x != 3 and y != 3)

    def world(collisions):
        sc = tp.Scenario(width=7, height=7, start=(0, 3), receptacles=(("bin", (6, 6)),), obstacles=walls[:-1],
                         objects=(tp.ObjectSpec((6, 3), "toss", "bin"), tp.ObjectSpec((3, 6), "toss", "bin")),
                         fleet=tp.Fleet((tp.RobotSpec((0, 3)), tp.RobotSpec((3, 0))), collisions))
        return FleetWorld.from_scenario(sc)

    naive = fleet_baseline(world("ignore"))
    assert naive.robots == ((2,) * 5 + (9,), (0,) * 5 + (10,))
    with pytest.raises(tp.FleetPlanError, match="robot 1, step 2"):
        judge(world("avoid"), naive)
    plan = fleet_baseline(world("avoid"))
    res = judge(world("avoid"), plan)
    assert plan.robots[0] == naive.robots[0] and any(isinstance(a, tp.Wait) for a in plan.robots[1])
    assert [a for a in plan.robots[1] if not isinstance(a, tp.Wait)] == list(naive.robots[1])
    assert res.makespan > judge(world("ignore"), naive).makespan


def test_avoid_plans_on_random_floors_are_never_rejected_at_an_interval_boundary():
    """120 random avoid floors (seed 8 held one the judge rejected as a diagonal crossing, one
    nanosecond over a half-open boundary, when SIPP summed rounded step
    durations): every plan the fleet greedy returns is judged valid."""
    rng = np.random.default_rng(8)
    rejected = []
    for case in range(120):
        try:
            fw = _random_fleet(rng, "avoid")
            plan = fleet_baseline(fw)
        except (tp.ScenarioError, tp.PlannerRefusedError):
            continue
        res = judge(fw, plan, strict=False)
        if not res.valid:
            rejected.append((case, res.reason))
    assert rejected == []
