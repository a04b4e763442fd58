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
is asked for (the last rows kept, at most ``LAZY_BYTES``). ``map_sight`` keeps the table and the
observable cells of the last map asked for, so the judge and the controller of an episode (and
every random layout of one map) share one. Sight is symmetric (``c`` is seen from ``p`` iff ``p``
is seen from ``c``: both Bresenham lines are tried, and the radius is a distance), which
``SightCounts`` uses to keep, per cell, how many wanted cells its sight holds, updating only the
cells a new observation changes. ``Knowledge`` is the robot's state of information: the seen mask
(and the order cells were first seen) and the objects known so far (numbered in the order they
were discovered, never by their index in the true instance, so that nothing about the unseen
objects leaks through a name).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Optional

import numba as nb
import numpy as np

#: Default memory bound of a precomputed sight table (CSR arrays), bytes.
SIGHT_TABLE_BYTES = 256 * 2**20
#: Most bytes of sight rows a table that is not precomputed keeps (the oldest are dropped).
LAZY_BYTES = 64 * 2**20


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
    cap = len(cells) * min(side, w) * min(side, h)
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


@nb.njit(cache=True)
def _gain_direct(blocked, w, h, cells, radius, occlusion, near, unseen):
    """``_gain`` without a table: each cell's sight computed, counted and dropped."""
    out = np.zeros(len(cells), dtype=np.int64)
    for i in range(len(cells)):
        s = sight_cells(blocked, w, h, cells[i], radius, occlusion, near)
        n = 0
        for j in range(len(s)):
            if unseen[s[j]]:
                n += 1
        out[i] = n
    return out


@nb.njit(cache=True)
def _count_drop(off, data, row_of, blocked, w, h, radius, occlusion, near, cells, count):
    """For each cell ``q`` of ``cells`` (no longer wanted): one less in ``count[c]`` for every cell
    ``c`` that sees ``q``, i.e. every ``c`` in ``q``'s sight (sight is symmetric). Rows from the CSR
    table where ``q`` has one (``row_of``), else computed."""
    for i in range(len(cells)):
        q = cells[i]
        r = row_of[q] if len(row_of) > q else -1
        if r >= 0:
            for j in range(off[r], off[r + 1]):
                count[data[j]] -= 1
        else:
            s = sight_cells(blocked, w, h, q, radius, occlusion, near)
            for j in range(len(s)):
                count[s[j]] -= 1


@nb.njit(cache=True)
def _dilate(mask, w, h, r):
    """bool[C]: cells within Chebyshev distance ``r`` of a ``mask`` cell (two running-count passes)."""
    rows = np.zeros(w * h, dtype=np.bool_)
    for y in range(h):
        run = 0  # mask cells in [x - r, x + r] of this row
        for x in range(min(r, w - 1) + 1):
            run += mask[y * w + x]
        for x in range(w):
            rows[y * w + x] = run > 0
            if x + r + 1 < w:
                run += mask[y * w + x + r + 1]
            if x - r >= 0:
                run -= mask[y * w + x - r]
    out = np.zeros(w * h, dtype=np.bool_)
    for x in range(w):
        run = 0
        for y in range(min(r, h - 1) + 1):
            run += rows[y * w + x]
        for y in range(h):
            out[y * w + x] = run > 0
            if y + r + 1 < h:
                run += rows[(y + r + 1) * w + x]
            if y - r >= 0:
                run -= rows[(y - r) * w + x]
    return out


@nb.njit(cache=True)
def _observable(blocked, stand, w, h, radius, occlusion, near):
    """bool[C]: cells seen from at least one ``stand`` cell (``observable_cells``), without a sight
    table. Within ``near`` of a stand cell a cell is always seen (and without occlusion within
    ``radius``). Otherwise a line of sight reaches a cell through one of its 8 neighbours (the cell
    next to it on the line), so a cell whose neighbours are all blocked is seen from nowhere else,
    and only cells next to an unblocked cell no stand cell is near (a pocket the robot cannot
    enter) are looked up, from the stand cells within ``radius``."""
    if not occlusion:
        return _dilate(stand, w, h, radius)
    out = _dilate(stand, w, h, min(near, radius))
    for q in range(w * h):
        if out[q]:
            continue
        qx = q % w
        qy = q // w
        open_nb = False
        for y in range(max(0, qy - 1), min(h - 1, qy + 1) + 1):
            for x in range(max(0, qx - 1), min(w - 1, qx + 1) + 1):
                if (x != qx or y != qy) and not blocked[y * w + x]:
                    open_nb = True
        if not open_nb:
            continue
        found = False
        for y in range(max(0, qy - radius), min(h - 1, qy + radius) + 1):
            for x in range(max(0, qx - radius), min(w - 1, qx + radius) + 1):
                if stand[y * w + x] and (line_clear(blocked, w, x, y, qx, qy) or line_clear(blocked, w, qx, qy, x, y)):
                    found = True
                    break
            if found:
                break
        out[q] = found
    return out


class SightTable:
    """The cells seen from each cell of one static map, precomputed where that fits ``max_bytes``.

    Rows exist for the cells the robot can stand on (``static_free``) and the start; ``cells(p)``
    answers for any cell. Memory: 4 bytes per (cell, seen cell) pair, at most
    ``(2 radius + 1)^2`` per cell; over ``max_bytes`` rows are computed on demand, and the last
    ones asked for are kept while they take at most ``LAZY_BYTES``."""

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
        self._lazy: OrderedDict[int, np.ndarray] = OrderedDict()
        self._lazy_bytes = 0
        self.stand_mask = stand
        if self.precomputed:
            r = self.eff_radius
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
            hit = sight_cells(self.blocked, self.w, self.h, np.int64(p), np.int64(self.eff_radius), self.occlusion,
                              self.near)
            while self._lazy and self._lazy_bytes + hit.nbytes > LAZY_BYTES:
                self._lazy_bytes -= self._lazy.popitem(last=False)[1].nbytes  # the oldest row
            self._lazy[int(p)] = hit
            self._lazy_bytes += hit.nbytes
        return hit

    @property
    def eff_radius(self) -> int:
        """The radius that matters on this floor (a larger one sees no more)."""
        return min(self.radius, max(self.w, self.h))

    def gain(self, cells: np.ndarray, unseen: np.ndarray) -> np.ndarray:
        """int64[len(cells)]: unseen cells each of ``cells`` would see."""
        cells = np.asarray(cells, dtype=np.int64)
        if self.precomputed:
            out = _gain(self.off, self.data, self.row_of, unseen, cells)
            for i in np.flatnonzero(self.row_of[cells] < 0):  # cells nobody stands on (obstacles, receptacles)
                out[i] = int(unseen[self.cells(int(cells[i]))].sum())
            return out
        return _gain_direct(self.blocked, self.w, self.h, cells, self.eff_radius, self.occlusion, self.near,
                            np.asarray(unseen, dtype=np.bool_))


def observable_cells(static_free: np.ndarray, width: int, height: int, start: int, table: SightTable) -> np.ndarray:
    """bool[C]: cells seen from at least one cell enterable on the map without objects.

    "Enterable" is read as reachable from the start on the object-free map: a cell the robot can
    never stand on adds nothing it could ever see (the episode would otherwise never end).
    Computed without the table's rows (``_observable``): memory O(cells), whatever the radius."""
    from tidyplan.model.paths import reachable_mask

    reach = reachable_mask(np.asarray(static_free, dtype=np.bool_), width, height, int(start))
    return _observable(table.blocked, reach, np.int64(width), np.int64(height), np.int64(table.eff_radius),
                       table.occlusion, np.int64(table.near))


_MAP_SIGHT: dict = {}


def map_sight(static_free: np.ndarray, width: int, height: int, start: int, observe: Observe,
              reach: int = 1) -> tuple[SightTable, np.ndarray]:
    """(``SightTable``, ``observable_cells``) of one static map, kept for the last map asked: the
    judge and the controller of an episode share them, and so do the episodes of one map's random
    layouts (sight depends only on the map). Shared: a caller must not write to them."""
    free = np.asarray(static_free, dtype=np.bool_)
    key = (int(width), int(height), int(start), observe, int(reach), SIGHT_TABLE_BYTES, free.tobytes())
    hit = _MAP_SIGHT.get(key)
    if hit is None:
        _MAP_SIGHT.clear()
        table = SightTable(free, width, height, start, observe, reach=reach)
        hit = _MAP_SIGHT[key] = (table, observable_cells(free, width, height, start, table))
    return hit


class SightCounts:
    """Per cell the robot can stand on, how many cells of the wanted set its sight holds, kept as
    cells leave the set (``drop``: only the cells that see a dropped cell change; sight is
    symmetric, so those are the dropped cell's own sight). ``count[c] > 0`` is ``c`` seeing a
    wanted cell; ``table.gain`` computes the same from scratch. int32 per cell."""

    def __init__(self, table: SightTable, wanted: np.ndarray):
        t = self.table = table
        self.count = np.zeros(t.w * t.h, dtype=np.int32)
        self.count[t.stand] = t.gain(t.stand, wanted).astype(np.int32)

    def drop(self, cells: np.ndarray) -> None:
        """The cells ``cells`` (each wanted until now) are wanted no more."""
        t = self.table
        cells = np.asarray(cells, dtype=np.int64)
        if not len(cells):
            return
        if t.precomputed:
            _count_drop(t.off, t.data, t.row_of, t.blocked, t.w, t.h, t.eff_radius, t.occlusion, t.near, cells,
                        self.count)
        else:
            _count_drop(np.zeros(1, np.int64), np.zeros(0, np.int32), np.full(0, -1, np.int64), t.blocked, t.w, t.h,
                        t.eff_radius, t.occlusion, t.near, cells, self.count)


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
        self.order = np.zeros(n_cells, dtype=np.int64)  # order[:n_seen]: the cells in the order first seen
        self.n_seen = 0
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
        self.order[self.n_seen:self.n_seen + len(new)] = new
        self.n_seen += len(new)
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


__all__ = ["Observe", "SightTable", "SightCounts", "Knowledge", "KnownObject", "sight_cells", "line_clear",
           "observable_cells", "map_sight", "SIGHT_TABLE_BYTES", "LAZY_BYTES"]
