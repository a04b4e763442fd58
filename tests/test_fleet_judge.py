"""The fleet judge (SPEC 9): one test per kind of violation, each naming robot, step and time; a
fleet of one with capacity 1 agrees with ``simulate`` on every plan (golden scenarios, perturbed
and random plans); and a brute-force, time-stepped reference written here agrees with it on random
plans of tiny floors."""

import numpy as np
import pytest

import tidyplan as tp
from conftest import GOLDEN, GOLDEN_FIGURES
from tidyplan.fleet.judge import judge
from tidyplan.fleet.plan import FleetPlan, Place, Wait
from tidyplan.fleet.world import FleetWorld

N, NE, E, SE, S, SW, W, NW = range(8)


def pick(i):
    return 9 + i


# 6 x 3 floor, bin at (5, 2); one second per cell (cell_m 1, v_peak 2), t_pick 2, t_toss 1
def fleet(starts, objects, collisions="avoid", capacity=1, w=6, h=3, recs=(("bin", (5, 2)),)):
    sc = tp.Scenario(width=w, height=h, start=starts[0], receptacles=recs,
                     objects=tuple(tp.ObjectSpec(c, p, "bin") for c, p in objects), v_peak=2.0, t_pick=2.0, t_toss=1.0,
                     capacity=capacity,
                     fleet=tp.Fleet(tuple(tp.RobotSpec(s, 2.0, 1, capacity) for s in starts), collisions))
    return FleetWorld.from_scenario(sc)


def refused(fw, plan):
    with pytest.raises(tp.FleetPlanError) as ei:
        judge(fw, plan)
    return ei.value


def names(e, robot, step, t):
    assert (e.robot, e.step) == (robot, step) and e.time == pytest.approx(t)
    assert f"robot {robot}, step {step}" in str(e) and f"t={t:.6f} s" in str(e)


TOSS_AT_40 = [((4, 0), "toss")]


# ----------------------------------------------------------------------------- one test per kind
def test_collision_at_a_vertex():
    fw = fleet([(0, 1), (2, 1)], TOSS_AT_40)
    e = refused(fw, [[E], [W]])  # both enter (1, 1) over [0, 1)
    names(e, 1, 0, 0.0)
    assert e.kind == "collision at a vertex" and e.cells == ([1, 1],) and "robot 0" in e.reason


def test_swap():
    fw = fleet([(0, 1), (1, 1)], TOSS_AT_40)
    e = refused(fw, [[E], [W]])
    names(e, 1, 0, 0.0)
    assert e.kind == "swap"


def test_diagonal_crossing():
    fw = fleet([(0, 0), (1, 0)], TOSS_AT_40)
    e = refused(fw, [[NE], [NW]])  # the two diagonals of one square cross
    names(e, 1, 0, 0.0)
    assert e.kind == "diagonal crossing"
    e = refused(fw, [[Wait(1), NE], [Wait(5)]])  # robot 0 passes beside robot 1, who waits
    names(e, 0, 1, 1.0)
    assert e.kind == "diagonal crossing" and e.cells == ([1, 0],) and "robot 1" in e.reason


def test_picking_an_object_another_robot_holds():
    fw = fleet([(1, 1), (3, 1)], [((2, 2), "place")])
    e = refused(fw, [[pick(0)], [Wait(3), pick(0)]])  # robot 0's pick ends at 2
    names(e, 1, 1, 3.0)
    assert e.kind == "object held" and "robot 0 holds" in e.reason


def test_picking_an_object_another_robot_started_to_pick():
    fw = fleet([(1, 1), (3, 1)], [((2, 2), "place")])
    e = refused(fw, [[pick(0)], [Wait(1), pick(0)]])
    names(e, 1, 1, 1.0)
    assert e.kind == "object claimed" and "robot 0 started to pick" in e.reason
    e = refused(fw, [[pick(0)], [pick(0)]])  # the same instant: the lower robot index gets it
    names(e, 1, 0, 0.0)
    assert "lower robot index" in e.reason
    e = refused(fw, [[Wait(1), pick(0)], [pick(0)]])
    names(e, 0, 1, 1.0)


def test_over_capacity():
    fw = fleet([(2, 1)], [((2, 2), "place"), ((3, 1), "place")])
    e = refused(fw, [[pick(0), pick(1)]])
    names(e, 0, 1, 2.0)
    assert e.kind == "over capacity" and "capacity 1" in e.reason
    fw2 = fleet([(2, 1)], [((2, 2), "place"), ((3, 1), "toss")])  # a toss needs the free slot too
    names(refused(fw2, [[pick(0), pick(1)]]), 0, 1, 2.0)


def test_moving_into_an_object_before_its_pick_ends():
    fw = fleet([(1, 1), (3, 2)], [((2, 2), "place")])
    deliver = [pick(0), E, E, E, 8]  # the pick ends at 2; the place ends at 7
    e = refused(fw, [deliver, [Wait(1.5), W]])
    names(e, 1, 1, 1.5)
    assert e.kind == "object not lifted yet" and "robot 0's pick of it ends" in e.reason and e.cells == ([2, 2],)
    res = judge(fw, [deliver, [Wait(2), W]])  # half-open: at the instant it ends, the cell is free
    assert res.valid and res.makespan == 7.0 and res.t_sum == 10.0


def test_robot_runs_into_a_parked_robot():
    fw = fleet([(0, 1), (2, 1)], TOSS_AT_40)
    e = refused(fw, [[E, E, E], []])  # robot 1 never moves: it occupies its start from time 0
    names(e, 0, 1, 1.0)
    assert "standing after its last action" in e.reason


def test_other_rules_name_robot_step_and_time():
    fw = fleet([(2, 1), (0, 0)], [((2, 2), "place"), ((3, 1), "place")], capacity=2)
    e = refused(fw, [[pick(0), pick(1), 8], []])
    names(e, 0, 2, 4.0)
    assert e.kind == "ambiguous place" and "place(i)" in e.reason
    e = refused(fw, [[pick(0), Place(1)], []])
    names(e, 0, 1, 2.0)
    assert e.kind == "place of an object not carried"
    e = refused(fw, [[pick(0), Place(0)], []])  # the bin (5, 2) is not reached from (2, 1)
    names(e, 0, 1, 2.0)
    assert e.kind == "receptacle not reached"
    e = refused(fw, [[pick(7)], []])
    names(e, 0, 0, 0.0)
    assert e.kind == "no such object"
    e = refused(fw, [[], [S]])
    names(e, 1, 0, 0.0)
    assert "leaves the grid" in e.reason
    e = refused(fw, [[N], []])
    names(e, 0, 0, 0.0)
    assert e.kind == "object on the floor"
    fw1 = fleet([(3, 1), (0, 0)], [((4, 0), "toss")])
    e = refused(fw1, [[pick(0)], [Wait(1), N]])  # the episode ended at 1
    names(e, 1, 1, 1.0)
    assert e.kind == "after the end"
    e = refused(fw1, [[], []])
    assert e.robot is None and e.kind == "unfinished" and "1 object(s) not done" in str(e)
    e = refused(fw1, [[pick(0)]])
    assert e.robot is None and "1 action list(s) for 2 robot(s)" in str(e)


def test_ignore_lets_robots_pass_through_each_other():
    plan = [[E, E, SE, pick(0)], [W]]  # robot 0 drives through robot 1's cells
    with pytest.raises(tp.FleetPlanError, match="collision at a vertex"):
        judge(fleet([(0, 1), (2, 1)], TOSS_AT_40), plan)
    res = judge(fleet([(0, 1), (2, 1)], TOSS_AT_40, collisions="ignore"), plan)
    assert res.valid and res.makespan == pytest.approx(2 + np.sqrt(2) + 1)


def test_capacity_two_and_the_figures():
    """Robot 0 lifts two objects, then places both (place(i)); robot 1 tosses one; waits count."""
    fw = fleet([(2, 1), (0, 0)], [((2, 2), "place"), ((3, 1), "place"), ((0, 2), "toss")], capacity=2)
    plan = FleetPlan([[pick(0), pick(1), E, E, Place(1), Place(0)], [Wait(0.5), N, pick(2)]])
    res = judge(fw, plan)
    assert res.valid and res.objective == "makespan"
    assert res.makespan == 10.0 and res.robots[0].finish == 10.0 and res.robots[1].finish == 2.5
    assert res.t_sum == 12.5 and res.t_total == res.makespan
    r0, r1 = res.robots
    assert (r0.objects, r1.objects) == (2, 1) and (r0.t_travel, r0.t_handling, r0.path_length_m) == (2.0, 8.0, 2.0)
    assert (r1.t_wait, r1.t_travel, r1.t_handling, r1.n_actions) == (0.5, 1.0, 1.0, 3)
    fw_sum = FleetWorld(fw.world, fw.starts, fw.reach, fw.capacity, fw.s_per_cell, "avoid", "sum")
    assert judge(fw_sum, plan).t_total == 12.5
    bad = judge(fw, [[pick(0), pick(1), E, E, Place(1)], [Wait(0.5), N, pick(2)]], strict=False)
    assert not bad.valid and np.isnan(bad.makespan) and bad.violation.kind == "unfinished"


# ----------------------------------------------------------------------------- agreement with simulate
def _perturbed(acts, rng, n_obj):
    acts = list(acts)
    kind = rng.integers(4)
    k = int(rng.integers(len(acts)))
    if kind == 0:
        del acts[k]
    elif kind == 1:
        acts.insert(k, int(rng.integers(9 + n_obj + 1)))
    elif kind == 2 and len(acts) > 1:
        j = int(rng.integers(len(acts)))
        acts[k], acts[j] = acts[j], acts[k]
    else:
        acts = acts[:k] + [int(rng.integers(8))] + acts[k:]
    return acts


def _agree(sc, acts):
    world = tp.World.from_scenario(sc)
    try:
        ref = tp.simulate(world, acts)
        ref_step = None
    except tp.InvalidPlanError as exc:
        ref, ref_step = None, exc.step
    got = judge(FleetWorld.from_scenario(sc), FleetPlan.single(acts), strict=False)
    if ref_step is None:
        assert got.valid and got.makespan == ref.t_total and got.t_sum == ref.t_total == got.t_total
        assert got.robots[0].t_travel == ref.t_travel and got.robots[0].path_length_m == ref.path_length_m
    else:
        assert not got.valid and got.violation.step == ref_step, (acts, got.violation, ref_step)
    return ref_step is None


def test_one_robot_agrees_with_simulate_on_golden_and_perturbed_plans():
    rng = np.random.default_rng(21)
    n_valid = n_invalid = 0
    for fig in GOLDEN_FIGURES:
        (sc,) = tp.load_instances(GOLDEN / fig["file"])
        acts = [int(a) for a in tp.make_planner("greedy").plan(tp.CleanupMDP(tp.World.from_scenario(sc))).actions]
        assert _agree(sc, acts)
        assert judge(FleetWorld.from_scenario(sc), FleetPlan.single(acts)).makespan == pytest.approx(
            fig["greedy_t_total"], abs=1e-6)
        for _ in range(15):
            ok = _agree(sc, _perturbed(acts, rng, sc.n_objects))
            n_valid += ok
            n_invalid += not ok
    assert n_invalid > 20 and n_valid >= 1


def test_one_robot_agrees_with_simulate_on_random_plans():
    rng = np.random.default_rng(7)
    kinds = set()
    for case in range(60):
        w, h = int(rng.integers(3, 7)), int(rng.integers(3, 6))
        cells = [(int(c) % w, int(c) // w) for c in rng.permutation(w * h)[:5]]
        objs = tuple(tp.ObjectSpec(c, "toss" if rng.random() < 0.5 else "place", "bin") for c in cells[2:])
        sc = tp.Scenario(width=w, height=h, start=cells[0], receptacles=(("bin", cells[1]),), objects=objs)
        for _ in range(5):
            acts = [int(a) for a in rng.integers(0, 9 + len(objs) + 1, size=int(rng.integers(0, 12)))]
            _agree(sc, acts)
            got = judge(FleetWorld.from_scenario(sc), FleetPlan.single(acts), strict=False)
            kinds.add(got.violation.kind if got.violation else "valid")
    assert {"illegal move", "over capacity", "unfinished", "object not reached"} <= kinds


# ----------------------------------------------------------------------------- a brute-force reference
def reference(fw, plan, t_pick=2, t_toss=1):
    """SPEC 9 replayed one second at a time (integer durations: orthogonal moves of 1 s, waits of
    whole seconds): the first violation as (time, robot, step), or the figures. Independent of the
    judge: no events, no intervals, just the state at every whole second."""
    w, h = fw.world.width, fw.world.height
    free = fw.world.static_free
    ocell = [int(c) for c in fw.world.obj_cell]
    toss = [bool(t) for t in fw.world.obj_toss]
    rec = [int(fw.world.rec_cell[r]) for r in fw.world.obj_rec]
    n, k = len(ocell), fw.n_robots
    acts = plan.robots
    dur = []
    for r in range(k):
        ds = []
        for a in acts[r]:
            if isinstance(a, Wait):
                ds.append(int(a.seconds))
            elif isinstance(a, Place) or a == 8:
                ds.append(t_pick)
            elif a < 8:
                ds.append(1)
            else:
                ds.append(t_toss if a - 9 < n and toss[a - 9] else t_pick)
        dur.append(ds)
    begin = [np.concatenate([[0], np.cumsum(d)]).astype(int) for d in dur]
    T = max(int(b[-1]) for b in begin) + 2
    pos = [int(s) for s in fw.starts]
    floor = [True] * n
    claimed = [None] * n
    done = [False] * n
    held = [[] for _ in range(k)]
    cap = [int(c) for c in fw.capacity]
    rule = None
    last_done = 0
    moving = {}  # robot -> (from, to) while a move runs
    for t in range(T):
        for r in range(k):  # ends at t
            for j, a in enumerate(acts[r]):
                if begin[r][j + 1] == t and rule is None:
                    if isinstance(a, Wait):
                        continue
                    if isinstance(a, Place) or a == 8:
                        i = a.obj if isinstance(a, Place) else held[r][0]
                        held[r].remove(i)
                        done[i] = True
                        last_done = max(last_done, t)
                    elif a < 8:
                        pos[r] = moving.pop(r)[1]
                    else:
                        i = a - 9
                        floor[i] = False
                        if toss[i]:
                            done[i] = True
                            last_done = max(last_done, t)
                        else:
                            held[r].append(i)
        for r in range(k):  # starts at t, lower robot first
            for j, a in enumerate(acts[r]):
                if begin[r][j] != t or rule is not None:
                    continue
                bad = False
                if all(done):
                    bad = True
                elif isinstance(a, Wait):
                    pass
                elif isinstance(a, Place) or a == 8:
                    i = a.obj if isinstance(a, Place) else (held[r][0] if len(held[r]) == 1 else None)
                    if i is None or i not in held[r]:
                        bad = True
                    else:
                        c = pos[r]
                        bad = max(abs(c % w - rec[i] % w), abs(c // w - rec[i] // w)) > int(fw.reach[r])
                elif a < 8:
                    x, y = pos[r] % w + (0, 1, 1, 1, 0, -1, -1, -1)[a], pos[r] // w + (1, 1, 0, -1, -1, -1, 0, 1)[a]
                    c = y * w + x
                    bad = not (0 <= x < w and 0 <= y < h) or not free[c] or (c in ocell and floor[ocell.index(c)])
                    if not bad:
                        moving[r] = (pos[r], c)
                else:
                    i = a - 9
                    c = pos[r]
                    bad = (i >= n or len(held[r]) >= cap[r] or not floor[i] or claimed[i] is not None
                           or max(abs(c % w - ocell[i] % w), abs(c // w - ocell[i] // w)) > int(fw.reach[r]))
                    if not bad:
                        claimed[i] = r
                if bad:
                    rule = (t, r, j)
        if rule is not None:
            break
    # collisions: the cells each robot occupies during [t, t + 1), second by second
    clash = None
    if fw.collisions == "avoid":
        cells_at = []
        for r in range(k):
            c = int(fw.starts[r])
            occ = []
            for j, a in enumerate(acts[r]):
                step_cells = {c}
                if not isinstance(a, (Wait, Place)) and a < 8:
                    x, y = c % w + (0, 1, 1, 1, 0, -1, -1, -1)[a], c // w + (1, 1, 0, -1, -1, -1, 0, 1)[a]
                    if not (0 <= x < w and 0 <= y < h):
                        break
                    c2 = y * w + x
                    step_cells = {c, c2}
                    c = c2
                occ += [(step_cells, int(begin[r][j]), j)] * dur[r][j]
            cells_at.append((occ, c, len(acts[r])))
        for t in range(T):
            for r in range(k):
                for s in range(r + 1, k):
                    now = []
                    for q in (r, s):
                        occ, last, nk = cells_at[q]
                        now.append(occ[t] if t < len(occ) else ({last}, len(occ), nk))
                    if now[0][0] & now[1][0]:
                        (_, b0, j0), (_, b1, j1) = now
                        blamed = (b1, s, j1) if (b1, s) > (b0, r) else (b0, r, j0)
                        if clash is None or blamed < clash:
                            clash = blamed
            if clash is not None:
                break
    first = min((v for v in (rule, clash) if v is not None), default=None)
    if first is not None:
        return ("invalid",) + first
    if not all(done):
        return ("unfinished",)
    return ("valid", last_done, sum(int(b[-1]) for b in begin))


def _random_plan(fw, rng):
    """Per robot a route to a random share of the objects (picks, places, whole-second waits), on
    shortest orthogonal paths that avoid objects, then perturbed now and then: many of them
    collide or break a rule, some are valid."""
    w, h = fw.world.width, fw.world.height
    n = fw.n_objects
    owner = rng.integers(fw.n_robots, size=n)
    lifted = set()

    def path(a, goal_cells):
        from collections import deque

        prev = {a: None}
        q = deque([a])
        while q:
            v = q.popleft()
            if v in goal_cells:
                out = []
                while prev[v] is not None:
                    u = prev[v]
                    out.append({1: E, -1: W, w: N, -w: S}[v - u])
                    v = u
                return out[::-1], out and None
            for d in (1, -1, w, -w):
                u = v + d
                if d in (1, -1) and u // w != v // w or not 0 <= u < w * h or u in prev:
                    continue
                if not fw.world.static_free[u] or (u in set(map(int, fw.world.obj_cell)) and u not in lifted):
                    continue
                prev[u] = v
                q.append(u)
        return None, None

    def near(c):
        return {v for v in range(w * h) if max(abs(v % w - c % w), abs(v // w - c // w)) <= 1}

    plans = []
    for r in range(fw.n_robots):
        c = int(fw.starts[r])
        acts = []
        for i in [int(i) for i in rng.permutation(n) if owner[i] == r]:
            route, _ = path(c, near(int(fw.world.obj_cell[i])))
            if route is None:
                continue
            if rng.random() < 0.4:
                acts.append(Wait(int(rng.integers(1, 4))))
            acts += route
            for m in route:
                c += {E: 1, W: -1, N: w, S: -w}[m]
            acts.append(9 + i)
            lifted.add(int(fw.world.obj_cell[i]))
            if not fw.world.obj_toss[i]:
                route, _ = path(c, near(int(fw.world.rec_cell[fw.world.obj_rec[i]])))
                if route is None:
                    break
                acts += route
                for m in route:
                    c += {E: 1, W: -1, N: w, S: -w}[m]
                acts.append(Place(i) if rng.random() < 0.5 else 8)
        if acts and rng.random() < 0.3:
            j = int(rng.integers(len(acts)))
            acts.insert(j, [N, E, S, W, Wait(1), 9 + int(rng.integers(n + 1))][int(rng.integers(6))])
        plans.append(acts)
    return FleetPlan(plans)


def test_judge_agrees_with_a_brute_force_reference_on_tiny_floors():
    rng = np.random.default_rng(9)
    outcomes = {}
    for case in range(150):
        w, h = int(rng.integers(3, 6)), int(rng.integers(3, 5))
        k = int(rng.integers(2, 4))
        n = int(rng.integers(1, 4))
        cells = [(int(c) % w, int(c) // w) for c in rng.permutation(w * h)[:1 + k + n]]
        objs = [(c, "toss" if rng.random() < 0.5 else "place") for c in cells[1 + k:]]
        capacity = int(rng.integers(1, 3))
        mode = "avoid" if rng.random() < 0.8 else "ignore"
        try:
            fw = fleet(cells[1:1 + k], objs, mode, capacity, w, h, recs=(("bin", cells[0]),))
        except tp.ScenarioError:
            continue
        plan = _random_plan(fw, rng)
        ref = reference(fw, plan)
        got = judge(fw, plan, strict=False)
        if got.valid:
            mine = ("valid", got.makespan, got.t_sum)
        elif got.violation.kind == "unfinished":
            mine = ("unfinished",)
        else:
            v = got.violation
            mine = ("invalid", v.time, v.robot, v.step)
        assert mine == ref, (case, plan, got.violation)
        outcomes[ref[0]] = outcomes.get(ref[0], 0) + 1
    assert outcomes.get("valid", 0) >= 10 and outcomes.get("invalid", 0) >= 30, outcomes


def test_the_judge_imports_no_planner_or_simulator_code():
    """Independent of the planners' code (and of the MDP and ``simulate``): it imports only the
    plan format, the fleet's world, the errors and the shared clock (which imports nothing of
    tidyplan: the one time rule the path layer plans with)."""
    from test_layers import imports_of

    assert {t for t, _ in imports_of("tidyplan.fleet.judge", type_checking=True)} == {
        "tidyplan.errors", "tidyplan.fleet.clock", "tidyplan.fleet.plan", "tidyplan.fleet.world"}
    assert {t for t, _ in imports_of("tidyplan.fleet.clock", type_checking=True)} == set()
