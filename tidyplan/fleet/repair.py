"""Conflict repair for the path layer under ``collisions: avoid`` (issue 21 item 3 beyond SIPP).

Prioritised SIPP (``tidyplan.fleet.sipp``) plans one robot's leg around the others' plans so far,
each of which ends with its robot parked for good on its last cell. Where that fixed order fails
(a robot would wait forever: every way to its job runs through a cell another robot is parked on,
or a set of robots each waits for another at one instant), two repairs run, in this order:

1. **Make way** (``wanted_cells``, ``wait_spot_leg``): the robots parked on the blocked robot's
   shortest drive (robots ignored) drive to the nearest cell off it that is safe for good (a wait
   spot), around everyone's reservations, and the blocked robot plans again.
2. **Re-prioritise** (``priorities``): when no parked robot can get out of the way, the plan is
   made again from scratch with the blocked robot ranked earlier (robots of equal time decide in
   rank order), then with the other rankings, until one gives a plan.

What neither repairs is a ``Deadlock`` (a ``PlannerRefusedError`` naming the robot and its cell),
never a plan the judge rejects. The judge has the last word on every plan either way.
"""

from __future__ import annotations

import itertools
from typing import Callable, Iterator, Optional, Sequence

import numpy as np

from tidyplan.errors import PlannerRefusedError
from tidyplan.fleet.sipp import _DX, _DY, RobotClock, earliest_leg

#: re-planned rankings tried at most (every one of up to 4 robots; a sample beyond)
MAX_RANKINGS = 24


class Deadlock(PlannerRefusedError):
    """No collision-free plan: robot ``robot`` at ``cell`` (x, y) would wait for good."""

    def __init__(self, message: str, robot: int, cell: list):
        super().__init__(message)
        self.robot, self.cell = robot, cell


def path_cells(free: np.ndarray, w: int, start: int, moves: Sequence[int]) -> set:
    """Every cell a drive of ``moves`` from ``start`` occupies: the cells it passes and, for a
    diagonal move, the two cells beside it (SPEC 9's occupancy)."""
    out, c = {start}, start
    for m in moves:
        x, y = c % w, c // w
        if m % 2:
            out.update((y * w + x + _DX[m], (y + _DY[m]) * w + x))
        c = (y + _DY[m]) * w + x + _DX[m]
        out.add(c)
    return out


def wait_spot_leg(free: np.ndarray, w: int, h: int, start: int, clock: RobotClock, not_at: set,
                  reserved: dict, depart: int) -> Optional[tuple[list, int, int]]:
    """The earliest-arrival leg (``earliest_leg``'s triple) of a parked robot at ``start`` to the
    nearest enterable cell outside ``not_at`` that is safe for good, leaving no earlier than
    ``depart`` ns (the instant the floor it plans on holds); None when there is no such cell. Its
    first step is the wait until ``depart``."""
    goals = {int(c) for c in np.flatnonzero(free)} - set(not_at)
    if not goals:
        return None
    now = clock.key_at(clock.orth, clock.diag, clock.wait)
    pause = 0.0
    if depart > now:
        pause = (depart - now) / 1e9
        while clock.key_at(clock.orth, clock.diag, clock.wait + pause) < depart:
            pause += 1e-9
    moved = RobotClock(clock.s, clock.t_toss, clock.t_pick)
    moved.orth, moved.diag, moved.toss, moved.handled = clock.orth, clock.diag, clock.toss, clock.handled
    moved.wait = clock.wait + pause
    found = earliest_leg(free, w, h, start, moved, goals, reserved)
    if found is None:
        return None
    steps, end, arrival = found
    return ([("wait", pause)] if pause else []) + steps, end, arrival


def priorities(k: int, first: Sequence[int], blocked: int, tried: set) -> Iterator[tuple]:
    """The rankings to re-plan with after robot ``blocked`` deadlocked under ranking ``first``:
    ``blocked`` moved to the front, then every other ranking in order (``MAX_RANKINGS`` in all)."""
    lead = (blocked, *[r for r in first if r != blocked])
    for rank in itertools.chain([lead], itertools.permutations(range(k))):
        if len(tried) >= MAX_RANKINGS:
            return
        if rank not in tried:
            tried.add(rank)
            yield rank


def with_reprioritisation(run: Callable[[Optional[tuple]], object], k: int) -> object:
    """``run(None)`` (the robots' own order); on a ``Deadlock``, ``run(ranking)`` for the rankings
    of ``priorities`` until one returns; the first deadlock is raised when none does."""
    try:
        return run(None)
    except Deadlock as exc:
        first = exc
    tried = {tuple(range(k))}
    blocked = first.robot
    for rank in priorities(k, tuple(range(k)), blocked, tried):
        try:
            return run(rank)
        except Deadlock:
            continue
    raise first


__all__ = ["Deadlock", "MAX_RANKINGS", "path_cells", "priorities", "wait_spot_leg", "with_reprioritisation"]
