"""Earliest-arrival legs around other robots' reservations: safe-interval path planning (SIPP).

SPEC 9 under ``collisions: avoid``: a robot occupies its cell while it stands or acts, and a move
from ``a`` to ``b`` occupies both (a diagonal move also the two cells beside it) over its
half-open interval. The other robots' plans so far are reservations: per cell, the intervals they
occupy it, and from the end of a robot's plan its last cell for ever (it parks there until it
plans again, and whoever plans later goes around it). A cell's *safe intervals* are the gaps
between reservations. The search runs over (cell, safe interval) with the earliest arrival time
(Phillips and Likhachev 2011): a move may wait on its cell first, as long as that cell stays safe
until the move ends, the target cell is safe over the whole move and after it, and a diagonal's
two cells beside it are safe over the move. A leg ends on a cell reaching its target whose safe
interval never ends, so the robot can act there and park.

Times are integer nanoseconds (SPEC 6's 1e-9 s rounding) so that touching intervals tie exactly,
and every time is the judge's: the robot's ``RobotClock`` (``tidyplan.fleet.clock``) evaluated at the
path's totals of moves and waits, never a sum of rounded step durations (that drifts by up to half a
nanosecond per diagonal, and a move planned to touch another robot's interval then overlaps it).
The search is a numba kernel (``_sipp_kernel``) over per-cell CSR arrays of safe intervals and
reservations (``_csr``); tests/reference_sipp.py keeps the pure-Python search it reproduces.
"""

from __future__ import annotations

import heapq
from typing import Optional

import numba as nb
import numpy as np

from tidyplan.fleet.clock import SQRT2, RobotClock, key  # noqa: F401  (key: the ns rule, re-exported)

FOREVER = 1 << 62
_DX = (0, 1, 1, 1, 0, -1, -1, -1)
_DY = (1, 1, 0, -1, -1, -1, 0, 1)


def safe_intervals(reserved: list) -> list[tuple[int, int]]:
    """The gaps of a cell's reserved ``(k0, k1)`` intervals, from 0 on, in order (the rule ``_csr``
    applies per cell)."""
    out = []
    lo = 0
    for a, b in sorted(reserved):
        if a > lo:
            out.append((lo, a))
        lo = max(lo, b)
    if lo < FOREVER:
        out.append((lo, FOREVER))
    return out


@nb.njit(cache=True)
def _key(t: float) -> int:
    """``key`` inside the kernel: round half to even, as Python's ``round``."""
    return np.int64(np.rint(t * 1e9))


@nb.njit(cache=True)
def _wait_key(s: float, hand: float, orth: int, diag: int, wait: float, t: int, want: int):
    """The wait (seconds) from ``t`` after which the judge's clock reads at least ``want`` ns, and that
    reading (the clock as ``s`` per cell and handling seconds ``hand``)."""
    if want <= t:
        return 0.0, t
    pause = (want - t) / 1e9
    dep = _key(s * (orth + diag * SQRT2) + hand + (wait + pause))
    while dep < want:
        pause += 1e-9
        dep = _key(s * (orth + diag * SQRT2) + hand + (wait + pause))
    return pause, dep


@nb.njit(cache=True)
def _clear_csr(r_off, r_a, r_b, c: int, t: int, d: int) -> int:
    """The earliest ``t' >= t`` at which ``[t', t' + d)`` overlaps none of cell ``c``'s reservations."""
    moved = True
    while moved:
        moved = False
        for q in range(r_off[c], r_off[c + 1]):
            if r_a[q] < t + d and t < r_b[q]:
                t = r_b[q]
                moved = True
    return t


@nb.njit(cache=True)
def _sipp_kernel(free, w: int, h: int, start: int, s: float, hand: float, orth0: int, diag0: int, wait0: float,
                 goals, s_off, s_lo, s_hi, r_off, r_a, r_b):
    """The search of ``earliest_leg`` over (cell, safe interval) nodes ``s_off[c] + j``; returns
    (end node or -1, arrival ns, per node its parent, move and pause)."""
    n_nodes = s_hi.shape[0]
    best = np.full(n_nodes, FOREVER, dtype=np.int64)
    tor = np.zeros(n_nodes, dtype=np.int64)
    tdi = np.zeros(n_nodes, dtype=np.int64)
    twa = np.zeros(n_nodes, dtype=np.float64)
    par = np.full(n_nodes, -1, dtype=np.int64)
    pmove = np.zeros(n_nodes, dtype=np.int64)
    ppause = np.zeros(n_nodes, dtype=np.float64)
    dx = np.array([0, 1, 1, 1, 0, -1, -1, -1])
    dy = np.array([1, 1, 0, -1, -1, -1, 0, 1])
    t_start = _key(s * (orth0 + diag0 * SQRT2) + hand + wait0)
    first = -1
    for q in range(s_off[start], s_off[start + 1]):
        if s_lo[q] <= t_start < s_hi[q]:
            first = q
            break
    if first < 0:
        return -2, 0, par, pmove, ppause
    best[first] = t_start
    tor[first], tdi[first], twa[first] = orth0, diag0, wait0
    heap = [(t_start, 0, start, first)]
    count = 1
    while len(heap):
        t, _, c, node = heapq.heappop(heap)
        if best[node] != t:
            continue
        hi_here = s_hi[node]
        if goals[c] and hi_here == FOREVER:
            return node, t, par, pmove, ppause
        orth, diag, wait = tor[node], tdi[node], twa[node]
        x, y = c % w, c // w
        cap = min(hi_here, FOREVER - 1)
        for m in range(8):
            vx, vy = x + dx[m], y + dy[m]
            if not (0 <= vx < w and 0 <= vy < h) or not free[vy * w + vx]:
                continue
            if m % 2 and not (free[y * w + vx] and free[vy * w + x]):
                continue
            v = vy * w + vx
            o2, d2 = (orth, diag + 1) if m % 2 else (orth + 1, diag)
            for j in range(s_off[v], s_off[v + 1]):
                lo, hi = s_lo[j], s_hi[j]
                if hi <= t:
                    continue
                want = max(t, lo)
                pause = 0.0
                while True:
                    if want >= cap:
                        arr = FOREVER + 1
                        break
                    pause, dep = _wait_key(s, hand, orth, diag, wait, t, want)
                    arr = _key(s * (o2 + d2 * SQRT2) + hand + (wait + pause))
                    nxt = dep
                    if m % 2:
                        nxt = _clear_csr(r_off, r_a, r_b, y * w + vx, nxt, arr - dep)
                        nxt = _clear_csr(r_off, r_a, r_b, vy * w + x, nxt, arr - dep)
                    if nxt == dep:
                        break
                    want = nxt
                if arr > cap or (hi != FOREVER and arr >= hi):
                    if lo >= hi_here:
                        break
                    continue
                if arr < best[j]:
                    best[j] = arr
                    tor[j], tdi[j], twa[j] = o2, d2, wait + pause
                    par[j], pmove[j], ppause[j] = node, m, pause
                    heapq.heappush(heap, (arr, count, v, j))
                    count += 1
    return -1, 0, par, pmove, ppause


def reservation_arrays(reserved: dict) -> tuple:
    """``reserved`` (cell -> list of (k0, k1) ns intervals) as three int64 arrays: cells, k0, k1."""
    cells = [c for c, res in reserved.items() for _ in res]
    pairs = [iv for res in reserved.values() for iv in res]
    return (np.array(cells, dtype=np.int64), np.array([p[0] for p in pairs], dtype=np.int64),
            np.array([p[1] for p in pairs], dtype=np.int64))


@nb.njit(cache=True)
def _csr(n: int, cells, k0, k1):
    """Per cell its reservations and its safe intervals (``safe_intervals``), as CSR arrays."""
    r_off = np.zeros(n + 1, dtype=np.int64)
    for c in cells:
        r_off[c + 1] += 1
    for c in range(n):
        r_off[c + 1] += r_off[c]
    fill = r_off[:-1].copy()
    r_a = np.empty(cells.shape[0], dtype=np.int64)
    r_b = np.empty(cells.shape[0], dtype=np.int64)
    for q in range(cells.shape[0]):
        c = cells[q]
        r_a[fill[c]], r_b[fill[c]] = k0[q], k1[q]
        fill[c] += 1
    s_lo = np.empty(cells.shape[0] + n, dtype=np.int64)  # at most one gap per reservation, plus one
    s_hi = np.empty(cells.shape[0] + n, dtype=np.int64)
    s_off = np.zeros(n + 1, dtype=np.int64)
    k = 0
    for c in range(n):
        m = r_off[c + 1] - r_off[c]
        if m == 0:  # most cells: safe for ever
            s_lo[k], s_hi[k] = 0, FOREVER
            k += 1
            s_off[c + 1] = k
            continue
        # by start (equal starts: the gaps do not depend on their order)
        order = np.argsort(r_a[r_off[c]:r_off[c + 1]]) if m > 1 else np.zeros(1, dtype=np.int64)
        lo = 0
        for q in order:
            a, b = r_a[r_off[c] + q], r_b[r_off[c] + q]
            if a > lo:
                s_lo[k], s_hi[k] = lo, a
                k += 1
            lo = max(lo, b)
        if lo < FOREVER:
            s_lo[k], s_hi[k] = lo, FOREVER
            k += 1
        s_off[c + 1] = k
    return s_off, s_lo[:k].copy(), s_hi[:k].copy(), r_off, r_a, r_b


def earliest_leg(free: np.ndarray, w: int, h: int, start: int, clock: RobotClock, goals: set,
                 reserved) -> Optional[tuple[list, int, int]]:
    """The earliest-arrival leg from ``start``, for a robot whose actions so far end at ``clock``,
    to a cell of ``goals`` whose safe interval never ends, over the enterable cells ``free``,
    around ``reserved`` (cell -> list of (k0, k1) ns intervals of the other robots, or those as
    ``reservation_arrays``). Returns
    ``(steps, end cell, arrival ns)`` with steps ``("wait", seconds)`` or ``("move", code)``, or
    None when no such leg exists. The search is a numba kernel (``_sipp_kernel``) over per-cell
    CSR arrays of safe intervals; tests/reference_sipp.py keeps the pure-Python search it
    reproduces leg for leg."""
    n = w * h
    goal_mask = np.zeros(n, dtype=np.bool_)
    goal_mask[list(goals)] = True
    if isinstance(reserved, dict):
        reserved = reservation_arrays(reserved)
    s_off, s_lo, s_hi, r_off, r_a, r_b = _csr(n, *reserved)
    end, t, par, pmove, ppause = _sipp_kernel(
        np.ascontiguousarray(free, dtype=np.bool_), w, h, int(start), float(clock.s), float(clock.handling),
        int(clock.orth), int(clock.diag), float(clock.wait), goal_mask, s_off, s_lo, s_hi, r_off, r_a, r_b)
    if end < 0:
        return None
    steps = []
    node = int(end)
    while par[node] >= 0:
        steps.append(("move", int(pmove[node])))
        if ppause[node]:
            steps.append(("wait", float(ppause[node])))
        node = int(par[node])
    cell = int(np.searchsorted(s_off, end, side="right") - 1)
    return steps[::-1], cell, int(t)


def warm_up_kernel() -> None:
    """Compile or load the search kernel (``tidyplan.study.warmup`` calls this): one leg on a 2 x 2
    floor that waits for a reserved cell and weighs a diagonal."""
    free = np.ones(4, dtype=np.bool_)
    earliest_leg(free, 2, 2, 0, RobotClock(1.0, 0.0, 0.0), {3}, {1: [(0, 5 * 10**9)], 2: [(0, 5 * 10**9)]})
