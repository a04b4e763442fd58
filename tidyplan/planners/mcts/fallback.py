"""The plan ``mcts`` computes first, so that it always has one to return by its deadline.

Nearest object first by straight-line (octile) distance, each leg driven by A* towards the cells
that reach the target (the heuristic is the octile distance to the target's reach box, which is
consistent, so every leg is a shortest drive on the current floor). No distance field over the
whole floor is ever built, which is what makes it cheap on floors of millions of cells where a
single Dijkstra takes a large part of a small budget: a leg settles cells near the straight line
between its ends. Like ``greedy``, an object that cannot be reached now (or whose receptacle
cannot be reached once it is lifted) is skipped until it can.

``nearest_first`` also counts the cells it settles, so that the planner can turn the seconds it
took into a seconds-per-cell rate for estimating what its other steps would cost on this floor,
on this machine, under its current load (``FallbackPlan.rate``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from tidyplan.model.actions import PICK0, PLACE
from tidyplan.model.paths import DX, DY, MOVE_LEN, heap_pop, heap_push

SQRT2M1 = float(np.sqrt(2.0) - 1.0)
TIE = 1e-7   # among equal f, expand the cell nearer the goal first (legs stay within 1e-7 of shortest)


@nb.njit(cache=True, inline="always")
def _h(c, w, tx, ty, reach):
    """Octile distance from cell ``c`` to the box of cells within Chebyshev ``reach`` of (tx, ty)."""
    dx = max(0, abs(c % w - tx) - reach)
    dy = max(0, abs(c // w - ty) - reach)
    lo = min(dx, dy)
    return max(dx, dy) + SQRT2M1 * lo


@nb.njit(cache=True)
def astar_leg(free, w, h, src, target, reach, g, parent, mark, stamp, heap):
    """Shortest drive from ``src`` to a cell of ``free`` within Chebyshev ``reach`` of ``target``.

    ``g``/``parent`` (per cell) are valid where ``mark >= 2 * stamp``, closed cells have ``mark ==
    2 * stamp + 1``; ``stamp`` must exceed every earlier call's (nothing is reset). Returns (goal cell
    or -1, travel cells, settled cells, heap) - the heap may have grown."""
    tx = target % w
    ty = target // w
    hk, hv = heap
    n = 0
    g[src] = 0.0
    parent[src] = -1
    open_ = 2 * stamp
    done_ = open_ + 1
    mark[src] = open_
    hk, hv, n = heap_push(hk, hv, n, _h(src, w, tx, ty, reach), src)
    settled = 0
    while n > 0:
        f, c, n = heap_pop(hk, hv, n)
        if mark[c] == done_:
            continue
        mark[c] = done_
        settled += 1
        x = c % w
        y = c // w
        if (free[c] or c == src) and abs(x - tx) <= reach and abs(y - ty) <= reach:
            return c, g[c], settled, (hk, hv)
        gc = g[c]
        for d in range(8):
            nx = x + DX[d]
            ny = y + DY[d]
            if nx < 0 or ny < 0 or nx >= w or ny >= h:
                continue
            t = ny * w + nx
            if not free[t] or mark[t] == done_:
                continue
            if DX[d] != 0 and DY[d] != 0:
                if not free[y * w + nx] or not free[ny * w + x]:
                    continue
            nd = gc + MOVE_LEN[d]
            if mark[t] < open_ or nd < g[t]:
                mark[t] = open_
                g[t] = nd
                parent[t] = c
                ht = _h(t, w, tx, ty, reach)
                hk, hv, n = heap_push(hk, hv, n, nd + ht * (1.0 + TIE), t)
    return -1, np.inf, settled, (hk, hv)


@nb.njit(cache=True)
def _append_path(parent, goal, w, acts, na):
    """Append the moves from the leg's source to ``goal`` to ``acts[na:]``; returns the new length."""
    k = 0
    c = goal
    while parent[c] >= 0:
        k += 1
        c = parent[c]
    c = goal
    for i in range(k - 1, -1, -1):
        p = parent[c]
        dx = c % w - p % w
        dy = c // w - p // w
        for d in range(8):
            if DX[d] == dx and DY[d] == dy:
                acts[na + i] = d
                break
        c = p
    return na + k


@nb.njit(cache=True)
def _room(acts, na, more):
    """``acts`` (``na`` used) with room for ``more`` entries: itself, or a copy twice as large."""
    if na + more <= len(acts):
        return acts
    a2 = np.empty(max(2 * len(acts), na + more), dtype=np.int64)
    a2[:na] = acts[:na]
    return a2


@nb.njit(cache=True)
def nearest_first(static_free, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, on_floor, cell, carried,
                  g, parent, mark):
    """The fallback plan from (cell, objects ``on_floor``, ``carried`` or -1).

    ``g``/``parent`` (f8/int32 per cell, any content) and ``mark`` (int32 per cell, zero) are the
    searches' work arrays, allocated by the caller with numpy, whose fresh pages cost nothing
    until a search touches them (on a floor of millions of cells a leg touches a few thousand).
    Returns (actions int64[], order int64[], leg cells f8[], travel cells, settled cells, ok); ``ok``
    is False when some object could not be finished (an infeasible instance)."""
    n = len(obj_cell)
    free = static_free.copy()
    for j in range(n):
        if on_floor[j]:
            free[obj_cell[j]] = False
    heap = (np.empty(1024), np.empty(1024, dtype=np.int64))
    acts = np.empty(1024, dtype=np.int64)
    na = 0
    order = np.empty(n + 1, dtype=np.int64)
    no = 0
    legs = np.empty(2 * n + 2)
    nl = 0
    travel = 0.0
    settled = 0
    stamp = 0
    left = 0
    for j in range(n):
        if on_floor[j]:
            left += 1
    floor = on_floor.copy()
    key = np.empty(n)
    if carried >= 0:
        stamp += 1
        goal, d, s, heap = astar_leg(free, w, h, cell, rec_cell[obj_rec[carried]], reach, g, parent, mark, stamp,
                                     heap)
        settled += s
        if goal < 0:
            return acts[:0], order[:0], legs[:0], np.inf, settled, False
        acts = _room(acts, na, int(d) + 2)
        na = _append_path(parent, goal, w, acts, na)
        acts[na] = PLACE
        na += 1
        travel += d
        legs[nl] = d
        nl += 1
        cell = goal
    while left > 0:
        for j in range(n):
            key[j] = _h(cell, w, obj_cell[j] % w, obj_cell[j] // w, reach) if floor[j] else np.inf
        cands = np.argsort(key, kind="mergesort")
        took = False
        for q in range(left):
            j = cands[q]
            stamp += 1
            goal, d, s, heap = astar_leg(free, w, h, cell, obj_cell[j], reach, g, parent, mark, stamp, heap)
            settled += s
            if goal < 0:
                continue
            acts = _room(acts, na, int(d) + 2)
            undo = na
            na = _append_path(parent, goal, w, acts, na)
            acts[na] = PICK0 + j
            na += 1
            free[obj_cell[j]] = True  # lifted
            if obj_toss[j]:
                travel += d
                legs[nl] = d
                nl += 1
                cell = goal
            else:
                stamp += 1
                goal2, d2, s2, heap = astar_leg(free, w, h, goal, rec_cell[obj_rec[j]], reach, g, parent, mark,
                                                stamp, heap)
                settled += s2
                if goal2 < 0:  # its receptacle is out of reach even once lifted: skip it for now
                    free[obj_cell[j]] = False
                    na = undo
                    continue
                acts = _room(acts, na, int(d2) + 2)
                na = _append_path(parent, goal2, w, acts, na)
                acts[na] = PLACE
                na += 1
                travel += d + d2
                legs[nl] = d
                legs[nl + 1] = d2
                nl += 2
                cell = goal2
            floor[j] = False
            order[no] = j
            no += 1
            left -= 1
            took = True
            break
        if not took:
            return acts[:na], order[:no], legs[:nl], np.inf, settled, False
    return acts[:na], order[:no], legs[:nl], travel, settled, True


@dataclass
class FallbackPlan:
    """A complete plan from some state: actions, job order, seconds to go, and what it cost to find."""

    actions: list
    order: list
    legs: np.ndarray
    seconds: float
    settled: int
    elapsed_s: float

    @property
    def rate(self) -> float:
        """Measured seconds per settled cell (at least 1 ns, so tiny floors do not read as free)."""
        return max(self.elapsed_s / max(self.settled, 1), 1e-9)


def fallback_plan(world, clock, on_floor=None, cell=None, carried: int = -1) -> FallbackPlan:
    """``nearest_first`` from the initial state (or the given one), timed on ``clock``.

    ``seconds`` is the plan's cost to go (travel + the handling of what it does); inf when it could
    not finish every object."""
    n = world.n_objects
    fl = np.ones(n, dtype=np.bool_) if on_floor is None else np.asarray(on_floor, dtype=np.bool_)
    c0 = int(world.start if cell is None else cell)
    t0 = clock()
    C = world.n_cells
    work = (np.empty(C), np.empty(C, dtype=np.int32), np.zeros(C, dtype=np.int32))
    acts, order, legs, travel, settled, ok = nearest_first(
        world.static_free, world.obj_cell, world.obj_toss, world.obj_rec, world.rec_cell, np.int64(world.width),
        np.int64(world.height), np.int64(world.reach), fl, np.int64(c0), np.int64(carried), *work)
    elapsed = clock() - t0
    sec = np.inf
    if ok:
        toss = int(world.obj_toss[order].sum()) if len(order) else 0
        sec = float(travel * world.s_per_cell + toss * world.t_toss + 2 * (len(order) - toss) * world.t_pick
                    + (world.t_pick if carried >= 0 else 0.0))
    return FallbackPlan([int(a) for a in acts], [int(j) for j in order], legs, sec, int(settled), float(elapsed))
