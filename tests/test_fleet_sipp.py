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
