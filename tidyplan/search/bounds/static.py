"""Static port distances: the cheap model the search runs on, and the base of the lower bound.

A *port* of an item is a cell within ``reach`` of it that the robot can ever stand on
(``ports.item_ports`` in the start's component). On the
*static floor* (walls, furniture and receptacles block; objects do not) we compute the driving
distance between ports:

* ``SO[j, b]``      start -> port b of object j (one full field);
* ``RO[r, j, q, b]`` port q of receptacle r <-> port b of object j (one full field per receptacle
  port: every carry leg and every leg leaving a receptacle);
* ``OO[i, j, a, b]`` port a of object i -> port b of object j, exact for the ``k_near`` nearest
  objects of i (a field per object port, stopped once their ports are settled) and for any port
  the stopped field happened to settle; the rest get ``max(octile, frontier)``, a lower bound.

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

from tidyplan.model.paths import make_work, octile, reset
from tidyplan.search.bounds.ports import port_sets
from tidyplan.search.order_kernels import leg

SQRT2 = float(np.sqrt(2.0))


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

    @property
    def arrays(self) -> tuple:
        """The arrays in the order the jitted search kernels take them."""
        return (self.obj_np, self.rec_np, self.SO, self.RO, self.OO, self.toss, self.rec)


@nb.njit(cache=True)
def _full_fields(free, w, h, start, obj_ports, obj_np, rec_ports, rec_np, SO, RO, s0, s1):
    """Full fields from sources ``s0 <= s < s1``: s = -1 the start (fills SO), s = r * P + q port q
    of receptacle r (fills RO[r, :, q, :])."""
    n, P = obj_ports.shape
    C = w * h
    dist, settled, is_port, parent, lastb, touched, buckets = make_work(C)
    src_c = np.empty(1, dtype=np.int64)
    src_v = np.zeros(1)
    none = np.empty(0, dtype=np.int64)
    nonev = np.empty(0)
    for s in range(s0, s1):
        if s < 0:
            src_c[0] = start
        else:
            r = s // P
            q = s % P
            if q >= rec_np[r]:
                continue
            src_c[0] = rec_ports[r, q]
        nt = leg(free, w, h, src_c, src_v, 1, none, 0, nonev, dist, settled, is_port, parent, lastb, touched, buckets)
        for j in range(n):
            for b in range(obj_np[j]):
                d = dist[obj_ports[j, b]]
                if s < 0:
                    SO[j, b] = d
                else:
                    RO[s // P, j, s % P, b] = d
        reset(dist, settled, parent, lastb, touched, nt)


@nb.njit(cache=True)
def _object_fields(free, w, h, obj_cell, obj_ports, obj_np, k_near, OO, frontier, i0, i1):
    """Stopped fields from every port of objects ``i0 <= i < i1`` to the ports of their
    ``k_near`` nearest objects (fills OO[i] and frontier[i])."""
    n, P = obj_ports.shape
    C = w * h
    dist, settled, is_port, parent, lastb, touched, buckets = make_work(C)
    src_c = np.empty(1, dtype=np.int64)
    src_v = np.zeros(1)
    kk = min(k_near, n - 1)
    key = np.empty(n)
    tports = np.empty(max(kk, 1) * P, dtype=np.int64)
    tvals = np.empty(max(kk, 1) * P)
    for i in range(i0, i1):
        for j in range(n):
            key[j] = np.inf if j == i else octile(w, obj_cell[i], obj_cell[j])
        near = np.argsort(key)[:kk]
        nport = 0
        for j in near:
            for b in range(obj_np[j]):
                tports[nport] = obj_ports[j, b]
                nport += 1
        for a in range(obj_np[i]):
            src_c[0] = obj_ports[i, a]
            nt = leg(free, w, h, src_c, src_v, 1, tports, nport, tvals, dist, settled, is_port, parent, lastb,
                     touched, buckets)
            fr = 0.0
            for t in range(nt):
                c = touched[t]
                if settled[c] and dist[c] > fr:
                    fr = dist[c]
            frontier[i, a] = fr
            for j in range(n):
                for b in range(obj_np[j]):
                    c = obj_ports[j, b]
                    if settled[c]:
                        OO[i, j, a, b] = dist[c]
            reset(dist, settled, parent, lastb, touched, nt)


@nb.njit(cache=True)
def _complete(w, obj_ports, obj_np, OO, frontier):
    """Symmetry (the static floor's moves are reversible), then lower bounds where nothing is known."""
    n = obj_ports.shape[0]
    for i in range(n):
        for a in range(obj_np[i]):
            for j in range(n):
                for b in range(obj_np[j]):
                    x = OO[i, j, a, b]
                    y = OO[j, i, b, a]
                    if y < x:
                        OO[i, j, a, b] = y
    for i in range(n):
        for a in range(obj_np[i]):
            for j in range(n):
                for b in range(obj_np[j]):
                    if OO[i, j, a, b] == np.inf:
                        OO[i, j, a, b] = max(octile(w, obj_ports[i, a], obj_ports[j, b]),
                                             max(frontier[i, a], frontier[j, b]))


def static_bytes(world, P: int) -> int:
    """Bytes of the static port model's matrices for ``P`` ports per item (OO dominates: n^2 P^2)."""
    n, m = world.n_objects, len(world.rec_cell)
    return 8 * (n * n * P * P + m * n * P * P + n * P) + 16 * (n + m) * P


def max_ports(world) -> int:
    """Most ports an item can have: the (2 reach + 1)^2 - 1 cells around it."""
    return (2 * world.reach + 1) ** 2 - 1


def build_static(world, comp: np.ndarray, k_near: int = 12, meter=None, reserve: float = 0.0,
                 share: float = 1.0, field_s: float = 0.0) -> Optional[StaticModel]:
    """Port distances on the static floor for every object, receptacle and the start.

    With a ``BudgetMeter`` the model is built in pieces, timed as it goes: after the start's and
    the first receptacle's fields its cost is predicted, and ``k_near`` is halved (for the objects
    not yet done) while the rest would not end within ``share`` of the seconds budget; it is given
    up (None) when even ``k_near = 1`` would not end ``reserve`` seconds before the deadline
    (``field_s``, a guess at one full field's seconds, lets it give up before the first field).
    A smaller ``k_near`` only turns more far pairs into lower bounds; the model stays valid and
    says what it used (``StaticModel.k_near``). Without a meter it always completes.
    """
    n, m = world.n_objects, len(world.rec_cell)
    timed = meter is not None and meter.deadline is not None
    if timed:
        limit = min(meter.deadline - reserve, meter.clock() + share * meter.budget.seconds)
        # predicted: one field per receptacle port, and per object port a field stopped at the
        # ports of its nearest objects (ports: about half the most an item can have)
        fields = 1 + m * max_ports(world) * 0.5 + n * max_ports(world) * 0.5 * _frac(1, n)
        if field_s > 0 and meter.clock() + field_s * fields > limit + 2 * share * meter.budget.seconds:
            return None
    op, rp = port_sets(world, comp)
    P = max(1, max(len(p) for p in op + rp))
    obj_ports = np.full((n, P), -1, dtype=np.int64)
    rec_ports = np.full((m, P), -1, dtype=np.int64)
    for i, p in enumerate(op):
        obj_ports[i, : len(p)] = p
    for r, p in enumerate(rp):
        rec_ports[r, : len(p)] = p
    obj_np = np.array([len(p) for p in op], dtype=np.int64)
    rec_np = np.array([len(p) for p in rp], dtype=np.int64)
    free = world.static_free & comp
    w, h = np.int64(world.width), np.int64(world.height)
    SO = np.full((n, P), np.inf)
    RO = np.full((m, n, P, P), np.inf)
    OO = np.full((n, n, P, P), np.inf)
    frontier = np.zeros((n, P))
    args = (free, w, h, np.int64(world.start), obj_ports, obj_np, rec_ports, rec_np, SO, RO)
    if not timed:
        _full_fields(*args, np.int64(-1), np.int64(m * P))
        _object_fields(free, w, h, world.obj_cell, obj_ports, obj_np, np.int64(k_near), OO, frontier, 0, n)
    else:
        k_used = _build_timed(meter, limit, meter.deadline - reserve, args, free, w, h, world.obj_cell, obj_ports,
                              obj_np, rec_np, m, P, k_near, OO, frontier)
        if k_used == 0:
            return None
        k_near = k_used
    _complete(w, obj_ports, obj_np, OO, frontier)
    return StaticModel(obj_ports, obj_np, rec_ports, rec_np, SO, RO, OO, world.obj_toss.copy(), world.obj_rec.copy(),
                       int(k_near))


def _frac(k: int, n: int) -> float:
    """Share of a full field one object port's stopped field costs with ``k`` nearest objects:
    measured 0.12-0.47 for 20-150 objects with k = 12 (about 1.6 k / n, at most half a field)."""
    return min(0.5, 1.6 * k / max(1, n))


def _build_timed(meter, soft: float, hard: float, args, free, w, h, obj_cell, obj_ports, obj_np, rec_np, m, P,
                 k_near: int, OO, frontier) -> int:
    """Fill the fields under a meter; returns the k_near used (halved while the rest would not
    end by ``soft``), or 0 when even k_near = 1 would not end by ``hard`` (then give up)."""
    n = len(obj_np)
    ports = float(obj_np.sum())
    t = meter.clock()
    _full_fields(*args, np.int64(-1), np.int64(0))  # the start's field: a first price
    t1 = max(meter.clock() - t, 1e-9)
    if meter.clock() + t1 * (float(rec_np.sum()) + ports * _frac(1, n)) > hard:
        return 0
    if m:  # the first receptacle's fields: a steadier price (one short field is a noisy clock read)
        _full_fields(*args, np.int64(0), np.int64(P))
    t_field = max((meter.clock() - t) / (1 + (int(rec_np[0]) if m else 0)), 1e-9)
    rest_rec = t_field * float(rec_np[1:].sum())
    k = k_near
    while k > 1 and meter.clock() + rest_rec + t_field * ports * _frac(k, n) > soft:
        k //= 2
    if meter.clock() + rest_rec + t_field * ports * _frac(k, n) > hard:
        return 0
    for r in range(1, m):
        _full_fields(*args, np.int64(r * P), np.int64((r + 1) * P))
        if meter.clock() + t_field * ports * _frac(1, n) > hard:
            return 0
    step = max(1, n // 16)
    k_min = k
    for i0 in range(0, n, step):
        i1 = min(n, i0 + step)
        t = meter.clock()
        _object_fields(free, w, h, obj_cell, obj_ports, obj_np, np.int64(k), OO, frontier, i0, i1)
        if i1 >= n:
            break
        per_port = (meter.clock() - t) / max(1, int(obj_np[i0:i1].sum()))  # measured, at this k
        left = float(obj_np[i1:].sum())
        while k > 1 and meter.clock() + per_port * left > soft:
            per_port *= _frac(k // 2, n) / _frac(k, n)
            k //= 2
        if meter.clock() + per_port * left > hard:
            return 0
        k_min = min(k_min, k)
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
