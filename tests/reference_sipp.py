"""The pure-Python safe-interval search (SIPP) that ``tidyplan.fleet.sipp`` had before its numba
kernel: a test reference only (tests/test_fleet_sipp.py checks the kernel's legs against it).

The rules it searches under (SPEC 9, integer nanoseconds, the judge's clock) are in that module's
docstring.
"""

from __future__ import annotations

import heapq
from typing import Optional

import numpy as np

from tidyplan.fleet.clock import RobotClock, key  # noqa: F401  (key: the ns rule, re-exported)

FOREVER = 1 << 62
_DX = (0, 1, 1, 1, 0, -1, -1, -1)
_DY = (1, 1, 0, -1, -1, -1, 0, 1)


def _move(free: np.ndarray, w: int, h: int, c: int, m: int) -> int:
    """The cell move ``m`` leads to from ``c``, or -1 off the grid, into a blocked cell or cutting
    a corner (SPEC 2)."""
    x, y = c % w + _DX[m], c // w + _DY[m]
    if not (0 <= x < w and 0 <= y < h) or not free[y * w + x]:
        return -1
    if m % 2 and not (free[c // w * w + x] and free[y * w + c % w]):
        return -1
    return y * w + x


def safe_intervals(reserved: list) -> list[tuple[int, int]]:
    """The gaps of a cell's reserved ``(k0, k1)`` intervals, from 0 on, in order."""
    out = []
    lo = 0
    for a, b in sorted(reserved):
        if a > lo:
            out.append((lo, a))
        lo = max(lo, b)
    if lo < FOREVER:
        out.append((lo, FOREVER))
    return out


def _clear_from(reserved: list, t: int, d: int) -> int:
    """The earliest ``t' >= t`` at which ``[t', t' + d)`` overlaps none of ``reserved``."""
    moved = True
    while moved:
        moved = False
        for a, b in reserved:
            if a < t + d and t < b:
                t = b
                moved = True
    return t


def _wait_until(clock: RobotClock, orth: int, diag: int, wait: float, t: int, want: int) -> tuple[float, int]:
    """The wait (seconds) from ``t`` after which the judge's clock reads at least ``want`` ns, and
    that reading."""
    if want <= t:
        return 0.0, t
    pause = (want - t) / 1e9
    dep = clock.key_at(orth, diag, wait + pause)
    while dep < want:  # float sums may land a nanosecond short
        pause += 1e-9
        dep = clock.key_at(orth, diag, wait + pause)
    return pause, dep


def earliest_leg(free: np.ndarray, w: int, h: int, start: int, clock: RobotClock, goals: set,
                 reserved: dict) -> Optional[tuple[list, int, int]]:
    """The earliest-arrival leg from ``start``, for a robot whose actions so far end at ``clock``,
    to a cell of ``goals`` whose safe interval never ends, over the enterable cells ``free``,
    around ``reserved`` (cell -> list of (k0, k1) ns intervals of the other robots). Returns
    ``(steps, end cell, arrival ns)`` with steps ``("wait", seconds)`` or ``("move", code)``, or
    None when no such leg exists."""
    safe_of: dict = {}

    def safe(c: int) -> list:
        got = safe_of.get(c)
        if got is None:
            got = safe_of[c] = safe_intervals(reserved.get(c, ()))
        return got

    t_start = clock.key_at(clock.orth, clock.diag, clock.wait)
    first = next((i for i, (lo, hi) in enumerate(safe(start)) if lo <= t_start < hi), None)
    if first is None:
        return None
    best = {(start, first): t_start}
    totals = {(start, first): (clock.orth, clock.diag, clock.wait)}  # the path's moves and waits in all
    parent: dict = {(start, first): None}
    heap = [(t_start, 0, start, first)]
    count = 1
    while heap:
        t, _, c, iv = heapq.heappop(heap)
        if best.get((c, iv)) != t:
            continue
        if c in goals and safe(c)[iv][1] == FOREVER:
            steps = []
            node = (c, iv)
            while parent[node] is not None:
                prev, pause, move = parent[node]
                steps.append(("move", move))
                if pause:
                    steps.append(("wait", pause))
                node = prev
            return steps[::-1], c, t
        hi_here = safe(c)[iv][1]
        orth, diag, wait = totals[(c, iv)]
        x, y = c % w, c // w
        for m in range(8):
            v = _move(free, w, h, c, m)
            if v < 0:
                continue
            after = (orth, diag + 1) if m % 2 else (orth + 1, diag)
            beside = [y * w + x + _DX[m], (y + _DY[m]) * w + x] if m % 2 else []
            for j, (lo, hi) in enumerate(safe(v)):
                if hi <= t:
                    continue
                want = max(t, lo)
                while True:  # the earliest departure that clears the cells beside a diagonal
                    if want >= min(hi_here, FOREVER - 1):
                        arr = FOREVER + 1  # not safe here until then (or never clear): no such move
                        break
                    pause, dep = _wait_until(clock, orth, diag, wait, t, want)
                    arr = clock.key_at(*after, wait + pause)
                    nxt = dep
                    for b in beside:
                        nxt = _clear_from(reserved.get(b, ()), nxt, arr - dep)
                    if nxt == dep:
                        break
                    want = nxt
                if arr > min(hi_here, FOREVER - 1) or (hi != FOREVER and arr >= hi):
                    if lo >= hi_here:
                        break  # later intervals of v start after this cell's own interval ends
                    continue  # the move would outlast this cell's safety, or v's interval
                node = (v, j)
                if arr < best.get(node, FOREVER):
                    best[node] = arr
                    totals[node] = (*after, wait + pause)
                    parent[node] = ((c, iv), pause, m)
                    heapq.heappush(heap, (arr, count, v, j))
                    count += 1
    return None
