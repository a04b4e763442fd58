"""Partial observability (scenario field ``observe:``, SPEC section 8): sight, and what is known.

The robot sees, at the start and after every action, every cell ``c`` with Chebyshev distance at
most ``radius`` from its own cell ``p``. With ``occlusion`` on, ``c`` is seen only when at least
one of the two Bresenham lines ``p -> c`` and ``c -> p`` passes no obstacle or receptacle cell
strictly between its ends (objects never occlude). Cells within the robot's reach are always
seen: with reach >= 2 an occluded cell could otherwise be picked from without ever being seen,
and SPEC 8 promises that every cell a pick could touch was seen first. Bresenham here is the classic integer
algorithm stepping along the longer axis (``|dx| >= |dy|`` steps x; the error term starts at
``2*minor - major`` and the minor coordinate steps when it is ``> 0``), so the two directions can
differ on ties, which is why both are tried.

Sight depends only on the static map, so a ``SightTable`` precomputes, per cell, the cells seen
from it (CSR arrays) when that fits ``max_bytes``, and otherwise computes a cell's sight when it
is asked for (cached per cell). ``Knowledge`` is the robot's state of information: the seen mask
and the objects known so far (numbered in the order they were discovered, never by their index in
the true instance, so that nothing about the unseen objects leaks through a name).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numba as nb
import numpy as np

#: Default memory bound of a precomputed sight table (CSR arrays), bytes.
SIGHT_TABLE_BYTES = 256 * 2**20


@dataclass(frozen=True)
class Observe:
    """What the robot sees (``radius``, ``occlusion``) and knows a priori (``count_known``)."""

    radius: int = 6
    occlusion: bool = True
    count_known: bool = True


# ----------------------------------------------------------------------------- the sight kernel
@nb.njit(cache=True)
def line_clear(blocked, w, x0, y0, x1, y1):
    """Does the Bresenham line (x0, y0) -> (x1, y1) pass no ``blocked`` cell strictly between its ends?"""
    dx = abs(x1 - x0)
    dy = abs(y1 - y0)
    sx = 1 if x1 >= x0 else -1
    sy = 1 if y1 >= y0 else -1
    # one loop for both octant families: (mx, my) steps the longer axis, (nx, ny) the shorter
    if dx >= dy:
        major, minor, mx, my, nx, ny = dx, dy, sx, 0, 0, sy
    else:
        major, minor, mx, my, nx, ny = dy, dx, 0, sy, sx, 0
    e = 2 * minor - major
    x = x0
    y = y0
    for _ in range(major - 1):
        if e > 0:
            x += nx
            y += ny
            e -= 2 * major
        e += 2 * minor
        x += mx
        y += my
        if blocked[y * w + x]:
            return False
    return True


@nb.njit(cache=True)
def sight_cells(blocked, w, h, p, radius, occlusion, near=1):
    """Cells seen from cell ``p``, ascending (``blocked``: obstacles and receptacles); cells within
    Chebyshev ``near`` (the robot's reach) are seen whatever occludes them."""
    px = p % w
    py = p // w
    x0 = max(0, px - radius)
    x1 = min(w - 1, px + radius)
    y0 = max(0, py - radius)
    y1 = min(h - 1, py + radius)
    out = np.empty((x1 - x0 + 1) * (y1 - y0 + 1), dtype=np.int64)
    k = 0
    for y in range(y0, y1 + 1):
        for x in range(x0, x1 + 1):
            if (not occlusion or max(abs(x - px), abs(y - py)) <= near or line_clear(blocked, w, px, py, x, y)
                    or line_clear(blocked, w, x, y, px, py)):
                out[k] = y * w + x
                k += 1
    return out[:k]


@nb.njit(cache=True)
def _sight_csr(blocked, w, h, cells, radius, occlusion, near):
    """Sight of every cell in ``cells`` as CSR: (offsets[len(cells)+1], seen cells int32)."""
    side = 2 * radius + 1
    cap = len(cells) * side * side
    data = np.empty(cap, dtype=np.int32)
    off = np.zeros(len(cells) + 1, dtype=np.int64)
    k = 0
    for i in range(len(cells)):
        s = sight_cells(blocked, w, h, cells[i], radius, occlusion, near)
        for j in range(len(s)):
            data[k + j] = s[j]
        k += len(s)
        off[i + 1] = k
    return off, data[:k]


@nb.njit(cache=True)
def _gain(off, data, row_of, unseen, cells):
    """For each cell in ``cells`` (rows ``row_of``): how many ``unseen`` cells its sight holds."""
    out = np.zeros(len(cells), dtype=np.int64)
    for i in range(len(cells)):
        r = row_of[cells[i]]
        if r < 0:
            continue
        n = 0
        for j in range(off[r], off[r + 1]):
            if unseen[data[j]]:
                n += 1
        out[i] = n
    return out


class SightTable:
    """The cells seen from each cell of one static map, precomputed where that fits ``max_bytes``.

    Rows exist for the cells the robot can stand on (``static_free``) and the start; ``cells(p)``
    answers for any cell. Memory: 4 bytes per (cell, seen cell) pair, at most
    ``(2 radius + 1)^2`` per cell; over ``max_bytes`` rows are computed on demand and cached."""

    def __init__(self, static_free: np.ndarray, width: int, height: int, start: int, observe: Observe,
                 max_bytes: int = SIGHT_TABLE_BYTES, reach: int = 1):
        self.w, self.h = int(width), int(height)
        self.near = int(reach)
        self.radius, self.occlusion = int(observe.radius), bool(observe.occlusion)
        self.blocked = ~np.asarray(static_free, dtype=np.bool_)
        stand = np.asarray(static_free, dtype=np.bool_).copy()
        stand[start] = True
        self.stand = np.flatnonzero(stand).astype(np.int64)
        side = min(2 * self.radius + 1, max(self.w, self.h))
        self.estimate_bytes = int(len(self.stand) * min(side * side, self.w * self.h) * 4)
        self.precomputed = self.estimate_bytes <= max_bytes
        self._lazy: dict[int, np.ndarray] = {}
        if self.precomputed:
            r = min(self.radius, max(self.w, self.h))
            self.off, self.data = _sight_csr(self.blocked, self.w, self.h, self.stand, r, self.occlusion, self.near)
            self.row_of = np.full(self.w * self.h, -1, dtype=np.int64)
            self.row_of[self.stand] = np.arange(len(self.stand))

    def cells(self, p: int) -> np.ndarray:
        """Cells seen from ``p`` (ascending)."""
        if self.precomputed and self.row_of[p] >= 0:
            r = self.row_of[p]
            return self.data[self.off[r]:self.off[r + 1]].astype(np.int64)
        hit = self._lazy.get(int(p))
        if hit is None:
            hit = sight_cells(self.blocked, self.w, self.h, np.int64(p), np.int64(min(self.radius, max(self.w, self.h))),
                              self.occlusion, self.near)
            if len(self._lazy) > 100_000:
                self._lazy.clear()
            self._lazy[int(p)] = hit
        return hit

    def gain(self, cells: np.ndarray, unseen: np.ndarray) -> np.ndarray:
        """int64[len(cells)]: unseen cells each of ``cells`` would see."""
        cells = np.asarray(cells, dtype=np.int64)
        if self.precomputed:
            out = _gain(self.off, self.data, self.row_of, unseen, cells)
            for i in np.flatnonzero(self.row_of[cells] < 0):  # cells nobody stands on (obstacles, receptacles)
                out[i] = int(unseen[self.cells(int(cells[i]))].sum())
            return out
        return np.array([int(unseen[self.cells(int(c))].sum()) for c in cells], dtype=np.int64)


def observable_cells(static_free: np.ndarray, width: int, height: int, start: int, table: SightTable) -> np.ndarray:
    """bool[C]: cells seen from at least one cell enterable on the map without objects.

    "Enterable" is read as reachable from the start on the object-free map: a cell the robot can
    never stand on adds nothing it could ever see (the episode would otherwise never end)."""
    from tidyplan.model.paths import reachable_mask

    reach = reachable_mask(np.asarray(static_free, dtype=np.bool_), width, height, int(start))
    out = np.zeros(width * height, dtype=np.bool_)
    for p in np.flatnonzero(reach):
        out[table.cells(int(p))] = True
    return out


# ----------------------------------------------------------------------------- knowledge
@dataclass(frozen=True)
class KnownObject:
    """An object the robot has seen: discovery id, cell, primitive and receptacle index."""

    id: int
    cell: int
    toss: bool
    receptacle: int


class Knowledge:
    """What the robot knows: the seen mask and the objects seen so far (``Belief``-free).

    ``truth_of[k]`` is the true index of known object ``k`` (the judge's side; a controller only
    ever reads ``objects``). ``see(cells, obj_at, obj_toss, obj_rec)`` marks cells seen and makes
    every object on them known; objects found by one observation get the next ids in their order in
    the instance (so with everything in sight at the start the ids are the instance's indices: the
    relative order of objects seen together says nothing about the unseen ones). It returns the
    number of new objects."""

    def __init__(self, n_cells: int):
        self.seen = np.zeros(n_cells, dtype=np.bool_)
        self.objects: list[KnownObject] = []
        self.truth_of: list[int] = []
        self._known_truth: dict[int, int] = {}

    @property
    def n_known(self) -> int:
        return len(self.objects)

    def id_of(self, true_index: int) -> Optional[int]:
        return self._known_truth.get(int(true_index))

    def see(self, cells: np.ndarray, obj_at: np.ndarray, obj_toss: np.ndarray, obj_rec: np.ndarray) -> int:
        new = cells[~self.seen[cells]]
        self.seen[new] = True
        found = sorted((int(obj_at[c]), int(c)) for c in new if obj_at[c] >= 0 and int(obj_at[c]) not in self._known_truth)
        for i, c in found:  # one observation's finds are numbered in instance order
            self._add(i, c, bool(obj_toss[i]), int(obj_rec[i]))
        return len(found)

    def _add(self, i: int, cell: int, toss: bool, rec: int) -> None:
        k = len(self.objects)
        self._known_truth[i] = k
        self.truth_of.append(i)
        self.objects.append(KnownObject(k, cell, toss, rec))

    def moved(self, true_index: int, cell: int) -> None:
        """A known object now lies on ``cell`` (a missed toss: the robot sees where its throw lands)."""
        k = self._known_truth[int(true_index)]
        o = self.objects[k]
        self.objects[k] = KnownObject(k, int(cell), o.toss, o.receptacle)


__all__ = ["Observe", "SightTable", "Knowledge", "KnownObject", "sight_cells", "line_clear", "observable_cells",
           "SIGHT_TABLE_BYTES"]
