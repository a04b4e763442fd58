"""Static port distances: the cheap model the search runs on, and the base of the lower bound.

A *port* of an item is a cell within ``reach`` of it that the robot can ever stand on
(``ports.item_ports`` in the start's component). On the
*static floor* (walls, furniture and receptacles block; objects do not) we compute the driving
distance between ports:

* ``SO[j, b]``      start -> port b of object j (one full field);
* ``RO[r, j, q, b]`` port q of receptacle r <-> port b of object j (one full field per receptacle
  port: every carry leg and every leg leaving a receptacle), exact;
* ``OO[i, j, a, b]`` port a of object i -> port b of object j, exact (``OO_exact``) for the ports of
  the ``k_near`` nearest objects of i: at once where one of the two octile paths is free (then the
  distance is the octile distance), else from a field from a stopped once they are settled or
  ``DETOUR`` times their octile distance away; also exact for any other port that field settled.
  The rest get ``max(octile, frontier)``, a lower bound (``frontier``: the stopped field's radius).

No field per object port on an open floor and no all-pairs work beyond writing the n^2 P^2
entries once: 1000 objects on 1000x1000 cost the receptacles' fields and about a second more.
Every entry is a lower bound on the same leg on the real floor (objects only add blocking and
remove ports), so the matrices give a certified lower bound, and because they keep the port
(approach cell) dimension, an order's cost on them is a layered shortest path that chooses the
approach cells jointly, exactly like the exact evaluation, only without object blocking.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numba as nb
import numpy as np

from tidyplan.model.paths import clear_field, grid_field, octile, octile_path_free, padded
from tidyplan.search.bounds.ports import port_sets

SQRT2 = float(np.sqrt(2.0))
#: A near pair whose octile path is blocked is computed exactly only up to this many times its
#: octile distance (a pair that far round a wall is no near neighbour; it keeps a lower bound).
DETOUR = 1.5


@dataclass(frozen=True)
class StaticModel:
    """Port distances on the static floor (cells). Shapes: n objects, m receptacles, P ports max.

    Attributes:
        obj_ports: int64[n, P] (-1 padded), obj_np: int64[n]; rec_ports: int64[m, P], rec_np: int64[m].
        SO: f8[n, P]; RO: f8[m, n, P, P]; OO: f8[n, n, P, P] (inf on padding; the P x P block of
        one pair is contiguous, which the search's memory traffic needs).
        toss: bool[n]; rec: int64[n] (receptacle of each object).
    """

    obj_ports: np.ndarray
    obj_np: np.ndarray
    rec_ports: np.ndarray
    rec_np: np.ndarray
    SO: np.ndarray
    RO: np.ndarray
    OO: np.ndarray
    toss: np.ndarray
    rec: np.ndarray
    k_near: int = 0  # the k_near it was built with (smaller than asked when a budget forced it)
    #: bool[n, n, P, P]: OO entries that are exact static distances (the rest are lower bounds;
    #: padding False); None on the octile model
    OO_exact: Optional[np.ndarray] = None

    @property
    def exact_share(self) -> float:
        """Share of the OO entries between real ports (padding left out) that are exact."""
        if self.OO_exact is None:
            return 0.0
        real = float(self.obj_np.sum()) ** 2
        return float(self.OO_exact.sum()) / real if real else 1.0

    @property
    def arrays(self) -> tuple:
        """The arrays in the order the jitted search kernels take them."""
        return (self.obj_np, self.rec_np, self.SO, self.RO, self.OO, self.toss, self.rec)


@nb.njit(cache=True, inline="always")
def _pad(c, w, W):
    """Cell ``c`` of a ``w`` wide grid on the padded grid (``paths.padded``, rows ``W`` wide)."""
    return (c // w + 1) * W + c % w + 1


@nb.njit(cache=True)
def _full_fields(fp, W, w, start, obj_ports, obj_np, rec_ports, rec_np, SO, RO, work, s0, s1):
    """Full fields (``paths.grid_field`` on the padded mask ``fp``) from sources ``s0 <= s < s1``:
    s = -1 the start (fills SO), s = r * P + q port q of receptacle r (fills RO[r, :, q, :])."""
    n, P = obj_ports.shape
    dist, lastb, buckets, settled, touched, target = work
    for s in range(s0, s1):
        if s < 0:
            c = start
        else:
            r = s // P
            q = s % P
            if q >= rec_np[r]:
                continue
            c = rec_ports[r, q]
        nt, _ = grid_field(fp, W, _pad(c, w, W), target, 0, np.inf, dist, lastb, buckets, settled, touched)
        for j in range(n):
            for b in range(obj_np[j]):
                d = dist[_pad(obj_ports[j, b], w, W)]
                if s < 0:
                    SO[j, b] = d
                else:
                    RO[s // P, j, s % P, b] = d
        clear_field(dist, lastb, settled, touched, nt)


@nb.njit(cache=True)
def _near_rows(free, fp, W, w, reach, obj_cell, obj_ports, obj_pp, obj_np, k_near, detour, OO, EX, frontier, work,
               i0, i1):
    """The exact entries of rows ``i0 <= i < i1``: from each port a of object i to the ports of its
    ``k_near`` nearest objects (octile distance between the objects' cells). A pair whose octile
    path is free (``paths.octile_path_free``) is exact at once; for the others one field from a,
    stopped once they are settled or past ``detour`` times the farthest one's octile distance
    (a pair that far round a wall is no near neighbour: a bound is enough), gives those it
    settled and every other port it settled. Writes those entries of OO[i] with EX[i] True, and
    ``frontier[i, a]``: a distance every port the field did not settle is at least (0 without a
    field). ``obj_pp``: the ports on the padded grid. Returns the cells the fields touched."""
    n, P = obj_ports.shape
    slack = 2.0 * reach * SQRT2  # octile(port a, port b) >= octile(cell i, cell j) - slack
    dist, lastb, buckets, settled, touched, target = work
    kk = min(k_near, n - 1)
    key = np.empty(n)
    tports = np.empty(max(kk, 1) * P, dtype=np.int64)
    cells = 0
    for i in range(i0, i1):
        for j in range(n):
            key[j] = np.inf if j == i else octile(w, obj_cell[i], obj_cell[j])
        by_key = np.argsort(key)
        near = by_key[:kk]
        for a in range(obj_np[i]):
            pa = obj_ports[i, a]
            nport = 0
            far = 0.0
            for j in near:
                for b in range(obj_np[j]):
                    pb = obj_ports[j, b]
                    if octile_path_free(free, w, pa, pb):
                        OO[i, j, a, b] = octile(w, pa, pb)
                        EX[i, j, a, b] = True
                    else:
                        c = obj_pp[j, b]
                        if not target[c]:
                            target[c] = True
                            tports[nport] = c
                            nport += 1
                            far = max(far, octile(w, pa, pb))
            if nport == 0:
                continue
            nt, fr = grid_field(fp, W, _pad(pa, w, W), target, nport, detour * far + 2.0, dist, lastb, buckets,
                                settled, touched)
            cells += nt
            for t in range(nport):
                target[tports[t]] = False
            frontier[i, a] = fr
            reach_d = fr + 1.0 + slack  # every settled cell is nearer than fr + 1
            for t in range(n + 1):
                j = i if t == 0 else by_key[t - 1]  # its own ports first (key[i] is inf: last)
                if t > 0 and (j == i or key[j] > reach_d):
                    break  # this object's ports, and the farther ones', are beyond every settled cell
                for b in range(obj_np[j]):
                    c = obj_pp[j, b]
                    if settled[c]:
                        OO[i, j, a, b] = dist[c]
                        EX[i, j, a, b] = True
            clear_field(dist, lastb, settled, touched, nt)
    return cells


@nb.njit(cache=True)
def _fill_rows(px, py, obj_np, OO, EX, frontier, i0, i1):
    """The rest of rows ``i0 <= i < i1``: a lower bound ``max(octile, frontier[i, a])`` where EX is
    False, inf on the padding (ports an item does not have). ``px``/``py``: the ports' x and y."""
    n, P = px.shape
    for i in range(i0, i1):
        for j in range(n):
            for a in range(P):
                if a >= obj_np[i]:
                    for b in range(P):
                        OO[i, j, a, b] = np.inf
                    continue
                xa = px[i, a]
                ya = py[i, a]
                fa = frontier[i, a]
                for b in range(P):
                    if b >= obj_np[j]:
                        OO[i, j, a, b] = np.inf
                    elif not EX[i, j, a, b]:
                        dx = abs(xa - px[j, b])
                        dy = abs(ya - py[j, b])
                        lo = min(dx, dy)
                        v = (max(dx, dy) - lo) + lo * 1.4142135623730951
                        OO[i, j, a, b] = v if v > fa else fa


@nb.njit(cache=True)
def _symmetrize(OO, EX):
    """OO[i, j, a, b] and OO[j, i, b, a] are the same leg backwards (the static floor's moves are
    reversible): both get the larger of the two lower bounds, which is the exact value where
    either is exact (an exact value is at least every lower bound)."""
    n, _, P, _ = OO.shape
    for i in range(n):
        for j in range(i, n):
            for a in range(P):
                for b in range(P):
                    x = OO[i, j, a, b]
                    y = OO[j, i, b, a]
                    e = EX[i, j, a, b] or EX[j, i, b, a]
                    v = x if x >= y else y
                    OO[i, j, a, b] = v
                    OO[j, i, b, a] = v
                    EX[i, j, a, b] = e
                    EX[j, i, b, a] = e


def static_bytes(world, P: int) -> int:
    """Bytes of the static port model's arrays for ``P`` ports per item (OO and its exactness
    flags dominate: 9 n^2 P^2), with the fields' workspace (about 60 bytes a cell)."""
    n, m = world.n_objects, len(world.rec_cell)
    return 9 * n * n * P * P + 8 * (m * n * P * P + 2 * n * P) + 16 * (n + m) * P + 60 * world.n_cells


def max_ports(world) -> int:
    """Most ports an item can have: the (2 reach + 1)^2 - 1 cells around it."""
    return (2 * world.reach + 1) ** 2 - 1


class _Parts:
    """The arrays of one build and the calls that fill them (a build in pieces, timed or not)."""

    def __init__(self, world, comp: np.ndarray):
        n, m = world.n_objects, len(world.rec_cell)
        op, rp = port_sets(world, comp)
        P = max(1, max(len(p) for p in op + rp))
        self.obj_ports = np.full((n, P), -1, dtype=np.int64)
        self.rec_ports = np.full((m, P), -1, dtype=np.int64)
        for i, p in enumerate(op):
            self.obj_ports[i, : len(p)] = p
        for r, p in enumerate(rp):
            self.rec_ports[r, : len(p)] = p
        self.obj_np = np.array([len(p) for p in op], dtype=np.int64)
        self.rec_np = np.array([len(p) for p in rp], dtype=np.int64)
        self.n, self.m, self.P = n, m, P
        self.world = world
        self.free = world.static_free & comp
        self.w, self.h = np.int64(world.width), np.int64(world.height)
        self.fp, W = padded(self.free, world.width, world.height)
        self.W = np.int64(W)
        op = np.maximum(self.obj_ports, 0)  # the padding's coordinates are never read
        self.px, self.py = op % world.width, op // world.width
        self.obj_pp = (self.py + 1) * W + self.px + 1
        self.SO = np.full((n, P), np.inf)
        self.RO = np.full((m, n, P, P), np.inf)
        self.OO = np.empty((n, n, P, P))  # every entry is written once: exact (near) or a bound (fill)
        self.EX = np.zeros((n, n, P, P), dtype=np.bool_)
        self.frontier = np.zeros((n, P))
        self.cells = 0
        C = len(self.fp)
        self._work = (np.full(C, np.inf), np.full(C, -1, dtype=np.int64), np.empty((3, C), dtype=np.int32),
                      np.zeros(C, dtype=np.bool_), np.empty(C, dtype=np.int64), np.zeros(C, dtype=np.bool_))

    def fields(self, s0: int, s1: int) -> None:
        """Full fields of sources ``s0 <= s < s1`` (-1: the start; r * P + q: port q of receptacle r)."""
        _full_fields(self.fp, self.W, self.w, np.int64(self.world.start), self.obj_ports, self.obj_np,
                     self.rec_ports, self.rec_np, self.SO, self.RO, self._work, np.int64(s0), np.int64(s1))

    def near(self, k: int, i0: int, i1: int) -> None:
        """Exact entries of rows ``i0 <= i < i1`` for their ``k`` nearest objects."""
        self.cells += _near_rows(self.free, self.fp, self.W, self.w, np.int64(self.world.reach),
                                 self.world.obj_cell, self.obj_ports, self.obj_pp, self.obj_np, np.int64(k),
                                 DETOUR, self.OO, self.EX, self.frontier, self._work, i0, i1)

    def fill(self, i0: int, i1: int) -> None:
        """Lower bounds for the rest of rows ``i0 <= i < i1``."""
        _fill_rows(self.px, self.py, self.obj_np, self.OO, self.EX, self.frontier, i0, i1)

    def model(self, k: int) -> StaticModel:
        """The finished model (after symmetry), built with ``k`` nearest objects."""
        self._work = None
        _symmetrize(self.OO, self.EX)
        w = self.world
        return StaticModel(self.obj_ports, self.obj_np, self.rec_ports, self.rec_np, self.SO, self.RO, self.OO,
                           w.obj_toss.copy(), w.obj_rec.copy(), int(k), self.EX)


def build_static(world, comp: np.ndarray, k_near: int = 12, meter=None, reserve: float = 0.0,
                 share: float = 1.0, field_s: float = 0.0) -> Optional[StaticModel]:
    """Port distances on the static floor for every object, receptacle and the start.

    With a ``BudgetMeter`` the model is built in pieces, timed as it goes (``_build_timed``):
    ``k_near`` shrinks (for the objects not yet done) while the rest would not end within
    ``share`` of the seconds budget, down to 1; the model is given up (None) only when even that
    would not end ``reserve`` seconds before the deadline (``field_s``, a guess at one full
    field's seconds, lets it give up before the first field). A smaller ``k_near`` only turns
    more near pairs into lower bounds; the model stays valid and says what it used
    (``StaticModel.k_near``, ``StaticModel.exact_share``). Without a meter it always completes.
    """
    n, m = world.n_objects, len(world.rec_cell)
    timed = meter is not None and meter.deadline is not None
    if timed:
        limit = min(meter.deadline - reserve, meter.clock() + share * meter.budget.seconds)
        # predicted: one field per receptacle port (ports: about half the most an item can have)
        fields = 1 + m * max_ports(world) * 0.5
        if field_s > 0 and meter.clock() + field_s * fields > limit + 2 * share * meter.budget.seconds:
            return None
    parts = _Parts(world, comp)
    if not timed:
        parts.fields(-1, m * parts.P)
        parts.near(k_near, 0, n)
        parts.fill(0, n)
        return parts.model(k_near)
    k_used = _build_timed(meter, limit, meter.deadline - reserve, parts, k_near)
    return None if k_used is None else parts.model(k_used)


def _build_timed(meter, soft: float, hard: float, parts: _Parts, k_near: int) -> Optional[int]:
    """Fill ``parts`` under a meter; returns the k_near used (halved while the rest would not end
    by ``soft``, at least 1 unless 0 was asked), or None when even k_near = 1 would not end by
    ``hard`` (then give up).

    Priced as it goes: the start's field prices the receptacles' fields; each chunk of rows is
    timed in its two parts, the near entries (about proportional to k_near) and the fill (the
    same for every k_near; the symmetry pass at the end costs about as much)."""
    n, m, P = parts.n, parts.m, parts.P
    clock = meter.clock
    t = clock()
    parts.fields(-1, 0)  # the start's field: a first price
    t_field = max(clock() - t, 1e-9)
    if clock() + t_field * float(parts.rec_np.sum()) > hard:
        return None
    for r in range(m):
        parts.fields(r * P, (r + 1) * P)
        if clock() + t_field * float(parts.rec_np[r + 1:].sum()) > hard:
            return None
    step = max(1, n // 16)
    k, k_min = k_near, k_near
    for i0 in range(0, n, step):
        i1 = min(n, i0 + step)
        t = clock()
        parts.near(k, i0, i1)
        t_near = (clock() - t) / (i1 - i0)  # per object, at this k
        t = clock()
        parts.fill(i0, i1)
        t_fill = (clock() - t) / (i1 - i0)
        k_min = min(k_min, k)
        left, k_meas = n - i1, k

        def rest(kk: int) -> float:  # the rows left at kk (near entries scale with it), then symmetry
            return left * (t_near * kk / max(k_meas, 1) + t_fill) + n * t_fill

        while k > 1 and clock() + rest(k) > soft:
            k //= 2
        if clock() + rest(k) > hard:
            return None
    return k_min


def octile_model(world) -> StaticModel:
    """The free fallback model: one port per item (the item's own cell; a receptacle's nearest
    reaching cell is not known without a field) and octile distances between them.

    Exact on an open floor up to the last step to a reaching cell, blind to furniture; no field
    is computed, so it costs nothing on any floor. Not a lower bound (the search only ranks orders
    with it; every order is then evaluated on the real floor).
    """
    n, m, w = world.n_objects, len(world.rec_cell), world.width
    oc = np.asarray(world.obj_cell, dtype=np.int64)
    rc = np.asarray(world.rec_cell, dtype=np.int64)

    def octile(a, b):
        dx = np.abs(a[:, None] % w - b[None, :] % w)
        dy = np.abs(a[:, None] // w - b[None, :] // w)
        lo = np.minimum(dx, dy)
        return (np.maximum(dx, dy) - lo) + lo * SQRT2

    SO = octile(np.array([world.start]), oc).reshape(n, 1)
    RO = octile(rc, oc).reshape(m, n, 1, 1)
    OO = octile(oc, oc).reshape(n, n, 1, 1)
    ones = np.ones(n, dtype=np.int64)
    return StaticModel(oc.reshape(n, 1), ones, rc.reshape(m, 1), np.ones(m, dtype=np.int64), SO, RO, OO,
                       world.obj_toss.copy(), world.obj_rec.copy(), 0)
