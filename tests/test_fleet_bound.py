"""The fleet lower bound (issue 21 item 6): never above the exact optimum of tiny fleets (brute
forced here, independently of tidyplan's path code), never above the fleet baseline's judged
makespan or t_sum on random floors, and exact on a corridor worked by hand."""

import dataclasses
import itertools
import math

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.fleet.baseline import fleet_baseline
from tidyplan.fleet.bound import fleet_lower_bound
from tidyplan.fleet.judge import judge
from tidyplan.fleet.world import FleetWorld

from test_fleet_baseline import _random_fleet, corridor


def _all_pairs(free, w, h):
    """Cells x cells static distances (SPEC 2: 8 moves, diagonals sqrt 2, no corner cutting)."""
    C = w * h
    d = np.full((C, C), math.inf)
    for s in range(C):
        d[s, s] = 0.0
        todo = {s}
        while todo:  # Bellman-Ford style relaxation: tiny grids only
            nxt = set()
            for c in todo:
                x, y = c % w, c // w
                for dx, dy in itertools.product((-1, 0, 1), repeat=2):
                    tx, ty = x + dx, y + dy
                    if (dx, dy) == (0, 0) or not (0 <= tx < w and 0 <= ty < h) or not free[ty * w + tx]:
                        continue
                    if dx and dy and not (free[y * w + tx] and free[ty * w + x]):
                        continue
                    t = ty * w + tx
                    v = d[s, c] + (math.sqrt(2) if dx and dy else 1.0)
                    if v < d[s, t] - 1e-12:
                        d[s, t] = v
                        nxt.add(t)
            todo = nxt
    return d


def _reach(fw, cell, r):
    w, h = fw.world.width, fw.world.height
    x, y = cell % w, cell // w
    q = int(fw.reach[r])
    return [c for c in range(w * h) if fw.world.static_free[c] and max(abs(c % w - x), abs(c // w - y)) <= q]


def _robot_best(fw, D, r, objs):
    """The least time robot ``r`` (collisions ignored, objects not blocking) completes every object
    of ``objs``: every order of picks and places its basket allows, the best cells for each."""
    wd = fw.world
    s = float(fw.s_per_cell[r])
    cap = int(fw.capacity[r])
    C = wd.width * wd.height
    t0 = np.full(C, math.inf)
    t0[int(fw.starts[r])] = 0.0
    best = math.inf if objs else 0.0

    def step(t, cells, secs):
        arrive = np.min(t[:, None] + D * s, axis=0)
        out = np.full(C, math.inf)
        out[cells] = arrive[cells] + secs
        return out

    def go(t, left, carried):
        nonlocal best
        if not left and not carried:
            best = min(best, float(t.min()))
            return
        if float(t.min()) >= best:
            return
        if len(carried) < cap:
            for i in left:
                toss = bool(wd.obj_toss[i])
                nt = step(t, _reach(fw, int(wd.obj_cell[i]), r), wd.t_toss if toss else wd.t_pick)
                go(nt, left - {i}, carried if toss else carried | {i})
        for i in carried:
            nt = step(t, _reach(fw, int(wd.rec_cell[wd.obj_rec[i]]), r), wd.t_pick)
            go(nt, left, carried - {i})

    go(t0, frozenset(objs), frozenset())
    return best


def _relaxed_optimum(fw):
    """The exact optimum (makespan, t_sum) of the relaxation (collisions ignored, objects not
    blocking): a lower value than any real plan's, so a bound below it is below the true optimum."""
    D = _all_pairs(fw.world.static_free, fw.world.width, fw.world.height)
    n, k = fw.n_objects, fw.n_robots
    best = {r: {} for r in range(k)}
    mk = sm = math.inf
    for owner in itertools.product(range(k), repeat=n):
        parts = [frozenset(i for i in range(n) if owner[i] == r) for r in range(k)]
        times = []
        for r, p in enumerate(parts):
            if p not in best[r]:
                best[r][p] = _robot_best(fw, D, r, p)
            times.append(best[r][p])
        mk, sm = min(mk, max(times)), min(sm, sum(times))
    return mk, sm


def _tiny_fleet(rng):
    w, h = int(rng.integers(3, 6)), int(rng.integers(3, 5))
    n = int(rng.integers(2, 5)) if rng.random() < 0.5 else 2
    cells = [(int(c) % w, int(c) // w) for c in rng.permutation(w * h)[:5 + n]]
    objs = tuple(tp.ObjectSpec(c, "toss" if rng.random() < 0.3 else "place", ["bin", "box"][int(rng.integers(2))])
                 for c in cells[5:])
    caps = [int(rng.integers(1, 3)) for _ in range(2)]
    sc = tp.Scenario(width=w, height=h, start=cells[2], receptacles=(("bin", cells[0]), ("box", cells[1])),
                     objects=objs, obstacles=(cells[4],), capacity=max(caps),
                     fleet=tp.Fleet(tuple(tp.RobotSpec(cells[2 + r], v_peak=[0.45, 0.6][r], capacity=caps[r])
                                          for r in range(2)), "ignore"))
    fw = FleetWorld.from_scenario(sc)
    tp.fleet.world.check_fleet_feasible(fw)
    return fw


def test_never_above_the_exact_optimum_of_tiny_fleets():
    """2 robots (different speeds and baskets), 2-4 objects, grids up to 5x4 with an obstacle."""
    rng = np.random.default_rng(21)
    n_ok, ratios = 0, []
    while n_ok < 12:
        try:
            fw = _tiny_fleet(rng)
        except tp.ScenarioError:
            continue
        b = fleet_lower_bound(fw)
        mk, sm = _relaxed_optimum(fw)
        assert b.makespan <= mk + 1e-9 and b.t_sum <= sm + 1e-9, (b, mk, sm)
        ratios.append(b.makespan / mk)
        n_ok += 1
    assert np.mean(ratios) > 0.7  # a bound, and not a trivial one


@pytest.mark.parametrize("collisions", ["ignore", "avoid"])
def test_never_above_the_fleet_baselines_judged_figures(collisions):
    rng = np.random.default_rng(5)
    n_ok = 0
    for _ in range(40):
        try:
            fw = _random_fleet(rng, collisions)
        except tp.ScenarioError:
            continue
        try:
            res = judge(fw, fleet_baseline(fw))
        except tp.PlannerRefusedError:  # a deadlock under avoid (repair is not built): no plan to compare
            continue
        b = fleet_lower_bound(fw)
        assert 0 < b.makespan <= res.makespan + 1e-9 and b.t_sum <= res.t_sum + 1e-9
        assert b.for_objective("sum") == b.t_sum and b.for_objective("makespan") == b.makespan
        n_ok += 1
    assert n_ok >= 25


def test_a_corridor_worked_by_hand():
    """11x2 floor, 1 s a cell, t_pick 2, t_toss 1; robots at x=0 and x=10, bin at (5, 1); a toss
    object at (2, 0) and one at (9, 0). Longest job: robot 1 drives 10 -> 10 (reaches 9) and
    tosses: 1 s; robot 0 drives to x=1 (1 s) and tosses: 2 s. Forest: root-(2,0) 1 cell,
    root-(9,0) 0 cells: (1 + 2 tosses) / 2 = 1.5 s. So the bound is 2 s, the optimum too."""
    fw = corridor([(0, 0), (10, 0)], [((2, 0), "toss", "bin"), ((9, 0), "toss", "bin")])
    b = fleet_lower_bound(fw)
    assert b.longest_job == pytest.approx(2.0) and b.forest == pytest.approx(1.5)
    assert b.makespan == pytest.approx(2.0) == judge(fw, fleet_baseline(fw)).makespan
    assert b.t_sum == pytest.approx(3.0) and "longest job" in b.method


def test_capacity_bound_counts_each_carry_once_per_basket_slot():
    """One robot, two place objects beside it, a bin 8 cells away: capacity 1 carries 2 x 6 cells
    (x=2 reaches them, x=8 the bin), capacity 2 carries them together."""
    objs = [((1, 0), "place", "bin"), ((1, 1), "place", "bin")]
    one = fleet_lower_bound(corridor([(0, 0)], objs, capacity=1, recs=(("bin", (9, 1)),)))
    two = fleet_lower_bound(corridor([(0, 0)], objs, capacity=2, recs=(("bin", (9, 1)),)))
    assert one.capacity == pytest.approx(2 * 6 + 4 * 2.0)
    assert two.capacity == pytest.approx(6 + 4 * 2.0)


def test_fleet_records_carry_the_bound_and_the_certified_gap(capsys):
    from test_fleet_run import FLEET_SMALL, run_json

    for r in run_json(capsys, FLEET_SMALL, "--episodes", "1"):
        assert 0 < r["lower_bound"] <= r["t_total"] and "fleet bound" in r["bound_method"]
        assert r["certified_gap"] == pytest.approx((r["t_total"] - r["lower_bound"]) / r["t_total"])


def test_the_route_lp_counts_the_way_back_from_a_receptacle():
    """One robot at (0, 0), two place objects beside it at (1, 0) and (1, 1), a bin at (9, 1);
    1 s a cell, t_pick 2 s. Capacity 1: the robot picks the first from x=0 (it reaches both from
    there) and carries it to x=8 (8 cells), comes back to x=2 (6 cells), carries the other
    (6 cells): 20 cells + 4 x 2 s = 28 s, the optimum. Main's LP gave 26 s: it let the first
    carry leave the objects' reach cells from x=2 while the walk arrived at x=0; a place pick's
    arc in is now priced through the one cell it picks from. The capacity term alone gives
    12 + 8 = 20 s; with a basket of 2, one carry: 6 + 8 = 14 s."""
    objs = [((1, 0), "place", "bin"), ((1, 1), "place", "bin")]
    fw = corridor([(0, 0)], objs, capacity=1, recs=(("bin", (9, 1)),))
    one = fleet_lower_bound(fw)
    two = fleet_lower_bound(corridor([(0, 0)], objs, capacity=2, recs=(("bin", (9, 1)),)))
    assert one.routes == pytest.approx(28.0) and one.makespan == pytest.approx(28.0) and one.capacity < 26.0 - 1
    assert _relaxed_optimum(fw)[0] == pytest.approx(28.0)
    assert "route LP" in one.method
    assert two.routes == pytest.approx(14.0) and two.makespan == pytest.approx(14.0)


def _below_brute_force(rng, basket: int, count: int) -> list:
    """The bounds of ``count`` tiny fleets (``_tiny_fleet``, both baskets ``basket``), each checked
    never above the brute-forced optimum (makespan and t_sum)."""
    out = []
    while len(out) < count:
        try:
            fw = _tiny_fleet(rng)
        except tp.ScenarioError:
            continue
        fw = dataclasses.replace(fw, capacity=np.full(2, basket, dtype=np.int64))
        b = fleet_lower_bound(fw)
        mk, sm = _relaxed_optimum(fw)
        assert b.makespan <= mk + 1e-9 and b.t_sum <= sm + 1e-9, (b, mk, sm)
        out.append(b)
    return out


@pytest.mark.parametrize("basket", [1, 2, 3])
def test_never_above_the_exact_optimum_of_tiny_fleets_with_baskets_of(basket):
    """The route LP's full-basket rule (baskets of one: a place pick is followed by its own
    receptacle) and its carried load (baskets of two) on tiny fleets, against brute force."""
    got = _below_brute_force(np.random.default_rng(33), basket, 8)
    tighter = sum(b.routes > max(b.longest_job, b.forest, b.capacity) + 1e-9 for b in got)
    assert tighter >= 1 or basket > 1  # baskets of two: the tightening is shown on fleet-small (below)


def test_the_carried_load_tightens_the_route_lp_for_baskets(monkeypatch):
    """fleet-small (3 robots, baskets of 2): carrying each object to its own receptacle raises the
    route LP above what it gives without the carried load, and above the path-forest and capacity
    terms (the longest job still decides its makespan bound; t_sum rises)."""
    import tidyplan.fleet.bound as bound
    from test_fleet_run import FLEET_SMALL

    fw = FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    monkeypatch.setattr(bound, "CUT_ROUNDS", 0)  # the LP alone: cuts (used where the load is left out) make up most of it
    monkeypatch.setattr(bound, "_CACHE", {})
    with_load = fleet_lower_bound(fw)
    monkeypatch.setattr(bound, "CARRIED_LOAD_MAX_OBJECTS", 0)
    monkeypatch.setattr(bound, "_CACHE", {})  # not the remembered bound of the same instance
    without = fleet_lower_bound(fw)
    assert with_load.routes > without.routes + 1.0
    assert with_load.routes > max(with_load.capacity, with_load.forest) and with_load.t_sum > without.t_sum


def test_the_bound_is_remembered_per_instance_not_per_object():
    """Two FleetWorlds of one instance share the computed bound; another basket size does not."""
    from test_fleet_run import FLEET_SMALL

    a = fleet_lower_bound(FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0]))
    fw = FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    assert fleet_lower_bound(fw) is a
    assert fleet_lower_bound(dataclasses.replace(fw, capacity=np.ones(3, dtype=np.int64))).routes != a.routes


def test_two_jobs_of_one_robot_bind_where_two_robots_meet_three_objects():
    """Robots at x=4 and x=6 of the corridor (bin at (5, 1)), tosses at (0, 0), (0, 1) and (10, 0).
    Each object alone: 3 cells + 1 s = 4 s (longest job); path forest and route LP: 6 cells + 3
    tosses over 2 robots = 4.5 s. But one robot does two of the three: the two at x=0 from x=1
    (3 cells + 2 tosses = 5 s), any other pair 11 cells + 2 s. So the bound is 5 s, the optimum
    too (main's bound: 4.5 s)."""
    fw = corridor([(4, 0), (6, 0)], [((0, 0), "toss", "bin"), ((0, 1), "toss", "bin"), ((10, 0), "toss", "bin")])
    b = fleet_lower_bound(fw)
    assert b.longest_job == pytest.approx(4.0) and b.forest == pytest.approx(4.5) and b.routes < 4.5 + 1e-6
    assert b.two_jobs == pytest.approx(5.0) and b.makespan == pytest.approx(5.0)
    assert judge(fw, fleet_baseline(fw)).makespan == pytest.approx(5.0) and "two jobs" in b.method
    assert _relaxed_optimum(fw)[0] == pytest.approx(5.0)


def test_the_two_jobs_term_needs_a_basket_for_interleaved_orders():
    """One robot (a fleet of one: any two objects are its pair) at (0, 0), place objects at (1, 0)
    and (1, 1), a bin at (9, 1): with a basket of one it carries, comes back, carries (18 cells +
    4 x 2 s = 26 s); with two it picks both and carries once (6 cells + 8 s = 14 s). Never above
    the brute-forced optimum."""
    objs = [((1, 0), "place", "bin"), ((1, 1), "place", "bin")]
    got = {}
    for cap in (1, 2):
        fw = corridor([(0, 0)], objs, capacity=cap, recs=(("bin", (9, 1)),))
        got[cap] = fleet_lower_bound(fw).two_jobs
        assert got[cap] <= _relaxed_optimum(fw)[0] + 1e-9
    assert got == {1: pytest.approx(26.0), 2: pytest.approx(14.0)}


@pytest.mark.parametrize("basket", [2, 3])
def test_the_route_lp_with_cuts_instead_of_the_carried_load(monkeypatch, basket):
    """Where the carried load is left out (many objects; forced here), cuts (connectivity,
    rounded capacity, delivery) tighten the route LP: never above the brute-forced optimum of tiny
    fleets, and above the LP without them on fleet-small."""
    import tidyplan.fleet.bound as bound
    from test_fleet_run import FLEET_SMALL

    monkeypatch.setattr(bound, "CARRIED_LOAD_MAX_OBJECTS", 0)
    monkeypatch.setattr(bound, "_CACHE", {})
    _below_brute_force(np.random.default_rng(8 + basket), basket, 6)
    fw = FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    fw = dataclasses.replace(fw, capacity=np.full(fw.n_robots, basket, dtype=np.int64))
    tab = bound.static_tables(fw)
    assert bound.route_lp(fw, tab) > bound.route_lp(fw, tab, cut_rounds=0) + 1.0


def test_a_cycle_of_picks_no_robot_reaches_is_cut():
    """Two picks joined in a 2-cycle, the start's arc unused: the connectivity cut (enter them and the
    visit, which no flow from the start reaches either) and the rounded capacity cut (two place objects, a basket of one: leave them twice)."""
    from tidyplan.fleet.bound_cuts import violated_cuts

    # nodes: picks 0, 1; visit 2 (receptacle 0); start 3; end 4
    tail = np.array([0, 1, 3, 0, 2, 2])
    head = np.array([1, 0, 0, 2, 0, 4])
    x = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    cuts = violated_cuts(x, tail, head, 5, np.array([0, 1]), np.array([3]), 4, np.array([0, 0, -1, -1, -1]),
                         np.array([-1, -1, 0, -1, -1]), 1)
    got = {(tuple(sorted(c.tolist())), rhs) for c, rhs in cuts}
    assert ((2,), 1.0) in got  # into {0, 1, the visit}, which nothing reaches: only the start's arc
    assert ((3,), 2.0) in got  # out of {0, 1}: only the arc to the visit


@pytest.mark.parametrize("basket", [2, 3])
def test_basket_levels_tighten_the_route_lp(basket):
    """fleet-small (10 objects, 3 robots) with baskets of 2 and 3: tracking how full the basket is
    on every arc (bound_levels) raises the route LP above the carried load alone (baskets of 2:
    18.0 -> 25.0 cells); the brute-force tests above hold it below the optimum. ``quick`` (for
    planners inside their budget) leaves the levels out and is never above the full bound."""
    import tidyplan.fleet.bound as bound
    from test_fleet_run import FLEET_SMALL

    fw = FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    fw = dataclasses.replace(fw, capacity=np.full(fw.n_robots, basket, dtype=np.int64))
    tab = bound.static_tables(fw)
    assert bound.route_lp(fw, tab) > bound.route_lp(fw, tab, levels=False) + 1.0
    bound._CACHE.clear()
    quick, full = fleet_lower_bound(fw, quick=True), fleet_lower_bound(fw)
    assert quick.routes < full.routes - 1e-6 and quick.makespan <= full.makespan
    assert fleet_lower_bound(fw, quick=True) is full  # the full bound, once remembered


def test_a_failed_levels_lp_falls_back_to_the_carried_load(monkeypatch):
    """If HiGHS fails on the basket levels' LP (made infeasible here), the route term is the LP
    without them, not left out."""
    import tidyplan.fleet.bound_levels as levels
    import tidyplan.fleet.bound as bound
    from test_fleet_run import FLEET_SMALL

    fw = FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    tab = bound.static_tables(fw)
    plain = bound.route_lp(fw, tab, levels=False)
    real = levels.with_basket_levels

    def infeasible(*a):
        A_eq, b_eq, A_ub, b_ub, cost = real(*a)
        return A_eq, b_eq + 1e3, A_ub, b_ub, cost

    monkeypatch.setattr(levels, "with_basket_levels", infeasible)
    assert bound.route_lp(fw, tab) == pytest.approx(plain)
