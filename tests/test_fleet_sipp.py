"""Safe-interval legs (tidyplan/fleet/sipp.py): the gaps between reservations, waiting for a
reserved cell, and the two cells beside a diagonal move."""

import numpy as np

from tidyplan.fleet.clock import RobotClock
from tidyplan.fleet.sipp import FOREVER, earliest_leg, safe_intervals

S = 10**9  # one second in ns
C = RobotClock(1.0, 0.0, 0.0)  # 1 s per cell, leg from t=0


def test_safe_intervals_are_the_gaps():
    assert safe_intervals([(5, 10), (8, 12), (20, FOREVER)]) == [(0, 5), (12, 20)]
    assert safe_intervals([]) == [(0, FOREVER)]
    assert safe_intervals([(0, 3)]) == [(3, FOREVER)]


def test_waits_until_a_reserved_cell_is_free_half_open():
    free = np.ones(3, dtype=bool)  # a 3 x 1 corridor
    steps, end, arrival = earliest_leg(free, 3, 1, 0, C, {2}, {1: [(0, 3 * S)]})
    assert steps == [("wait", 3.0), ("move", 2), ("move", 2)] and end == 2 and arrival == 5 * S


def test_no_leg_through_a_cell_parked_for_good():
    free = np.ones(3, dtype=bool)
    assert earliest_leg(free, 3, 1, 0, C, {2}, {1: [(2 * S, FOREVER)]}) is not None  # through before it parks
    assert earliest_leg(free, 3, 1, 0, C, {2}, {1: [(0, FOREVER)]}) is None
    assert earliest_leg(free, 3, 1, 0, C, {2}, {2: [(7 * S, FOREVER)]}) is None  # the goal is taken later


def test_a_diagonal_needs_the_two_cells_beside_it():
    free = np.ones(4, dtype=bool)  # 2 x 2: cells 0 (0,0), 1 (1,0), 2 (0,1), 3 (1,1)
    steps, end, arrival = earliest_leg(free, 2, 2, 0, C, {3}, {})
    assert steps == [("move", 1)] and arrival == round(np.sqrt(2) * S)
    steps, end, arrival = earliest_leg(free, 2, 2, 0, C, {3}, {1: [(0, 5 * S)]})
    assert steps == [("move", 0), ("move", 2)] and arrival == 2 * S  # around, not through the corner
    steps, end, arrival = earliest_leg(free, 2, 2, 0, C, {3}, {1: [(0, 5 * S)], 2: [(0, 5 * S)]})
    assert steps == [("wait", 5.0), ("move", 1)]


def _random_leg_case(rng):
    """A random floor, clock, goal set and reservations (many cells reserved, some for good)."""
    w, h = int(rng.integers(2, 9)), int(rng.integers(2, 9))
    free = rng.random(w * h) > 0.2
    start = int(rng.choice(np.flatnonzero(free))) if free.any() else 0
    free[start] = True
    clock = RobotClock(float(rng.choice([0.5, 1.0, 0.7071])), 1.3, 2.1)
    clock.orth, clock.diag, clock.toss, clock.handled = (int(v) for v in rng.integers(0, 4, 4))
    clock.wait = float(rng.random() * 3)
    goals = {int(c) for c in rng.choice(w * h, size=int(rng.integers(1, 4)), replace=False)}
    t0 = clock.key_at(clock.orth, clock.diag, clock.wait)
    reserved: dict = {}
    for c in rng.choice(w * h, size=int(rng.integers(0, w * h)), replace=True):
        a = t0 + int(rng.integers(-2, 12)) * S // 2 + int(rng.integers(0, 3))
        b = FOREVER if rng.random() < 0.1 else a + int(rng.integers(1, 4 * S))
        if c != start or a > t0:
            reserved.setdefault(int(c), []).append((a, b))
    return free, w, h, start, clock, goals, reserved


def test_kernel_legs_equal_the_pure_python_search_on_random_floors():
    """The numba search returns the pure-Python SIPP's legs (tests/reference_sipp.py, the search as
    it was) step for step, waits to the bit and arrivals to the ns, on 300 random reserved floors."""
    from reference_sipp import earliest_leg as reference_leg

    rng = np.random.default_rng(21)
    found = waited = 0
    for _ in range(300):
        case = _random_leg_case(rng)
        got, want = earliest_leg(*case), reference_leg(*case)
        assert got == want
        found += want is not None
        waited += want is not None and any(kind == "wait" for kind, _ in want[0])
    assert found >= 100 and waited >= 20  # the cases exercise legs and waits, not only refusals


def test_fleet_greedy_plans_equal_those_of_the_pure_python_search(monkeypatch):
    """30 random avoid fleets: the fleet greedy (and its repairs) with the kernel plans exactly what
    it planned with the pure-Python search, action for action."""
    import tidyplan as tp
    from reference_sipp import earliest_leg as reference_leg
    from test_fleet_baseline import _random_fleet
    from tidyplan.fleet import baseline, repair

    def plans(rng):
        out = []
        for _ in range(30):
            try:
                fw = _random_fleet(rng, "avoid")
                out.append(baseline.fleet_baseline(fw).robots)
            except (tp.ScenarioError, tp.PlannerRefusedError) as exc:
                out.append(type(exc).__name__)
        return out

    def reference(free, w, h, start, clock, goals, reserved):
        if not isinstance(reserved, dict):  # the baseline's reservation arrays, as the dict it passed
            cells, k0, k1 = reserved
            as_dict: dict = {}
            for c, a, b in zip(cells.tolist(), k0.tolist(), k1.tolist()):
                as_dict.setdefault(c, []).append((a, b))
            reserved = as_dict
        return reference_leg(free, w, h, start, clock, goals, reserved)

    new = plans(np.random.default_rng(5))
    monkeypatch.setattr(baseline, "earliest_leg", reference)
    monkeypatch.setattr(repair, "earliest_leg", reference)
    assert new == plans(np.random.default_rng(5))
    assert sum(not isinstance(p, str) for p in new) >= 20


def test_cached_schedules_plan_what_scheduling_every_robot_anew_plans(monkeypatch):
    """The baseline schedules a robot again only when its actions changed (``_timed``'s cache):
    on 30 random avoid fleets its plans equal those made re-scheduling every robot for every leg."""
    import tidyplan as tp
    from test_fleet_baseline import _random_fleet
    from tidyplan.fleet import baseline

    def plans(rng):
        out = []
        for _ in range(30):
            try:
                out.append(baseline.fleet_baseline(_random_fleet(rng, "avoid")).robots)
            except (tp.ScenarioError, tp.PlannerRefusedError) as exc:
                out.append(type(exc).__name__)
        return out

    cached = plans(np.random.default_rng(6))
    timed = baseline._timed

    def anew(fw, rb):
        rb.timed = None
        return timed(fw, rb)

    monkeypatch.setattr(baseline, "_timed", anew)
    assert cached == plans(np.random.default_rng(6))
