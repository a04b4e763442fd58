"""The cheap cost model of ``mcts`` at scale: the ordering module's static port model, and rollouts on it.

On large floors the exact job tables (one or two Dijkstras per done mask and job) are far too
costly, so the tree search prices jobs on ``tidyplan.search.port_model``'s port model instead:
driving distances between the *ports* (approach cells) of items on the static floor (objects do
not block). A job order's cost there is a layered shortest path over ports: a vector of arrival
costs at the exit ports of the last job, pushed through each next job
(``tidyplan.search.surrogate.push``). Every entry is a lower bound of the real leg, within about
0.5 % of the exact cost on good orders; the committed order is evaluated exactly at the end.

Costs here are in cells of travel, global (from the plan's start), so every return of the tree is
the model cost of a complete plan. Completions (rollouts) from a node (last job ``last``, exit
vector ``vin``, done flags ``done``), each writing the jobs it does to ``out``:

* ``nn_complete`` (rollout ``"greedy"``): nearest neighbour, i.e. the job with the least *detour*
  next (its exit cost minus the least carry leg it owes anyway); candidates are the undone jobs
  among ``near[last]``, all undone jobs when none is left there;
* ``quick_insertion_complete`` (rollout ``"ordering"``): cheapest insertion, farthest job first,
  priced on the scalar distances ``D`` between jobs and then costed on the port model;
* ``insertion_complete``: the same insertion priced exactly on the port model (a hundred times
  slower at 150 jobs); ``construct_complete`` = the better of it and nearest neighbour, which is
  the ordering module's construction and the planner's first incumbent;
* ``random_complete`` (rollout ``"random"``): a uniformly random order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from tidyplan.search.lns import neighbours
from tidyplan.search.port_model import StaticModel, build_static
from tidyplan.search.construct import insertion_from, nearest_from
from tidyplan.search.surrogate import push
from tidyplan.model.rng import rng_next

INF = np.inf


@dataclass
class PortModel:
    """The static port model of one world plus what the MCTS rollouts need.

    ``args`` = (obj_np, rec_np, SO, RO, OO, toss, rec) as the ordering kernels take them; ``R`` =
    (near, cmin, D), what the completions add: ``near`` int64[n, k] the nearest jobs after each job,
    ``cmin`` f8[n] the least carry leg of each job (0 for a toss), ``D`` f8[n, n] the least model
    distance from any exit port of job i to any port of object j. ``hand``: f8[n] handling seconds."""

    sm: StaticModel
    near: np.ndarray
    cmin: np.ndarray
    D: np.ndarray
    hand: np.ndarray
    s_per_cell: float

    @classmethod
    def build(cls, world, comp: np.ndarray, k_near: int = 12, k_rollout: int = 10) -> "PortModel":
        sm = build_static(world, comp, k_near)
        n = world.n_objects
        near = neighbours(sm, k_rollout) if n > 1 else np.full((n, 1), -1, dtype=np.int64)
        cmin = np.zeros(n)
        D = np.zeros((n, n))
        for j in range(n):
            if not sm.toss[j]:
                cmin[j] = float(sm.RO[sm.rec[j], j].min())
            D[j] = (sm.OO[j] if sm.toss[j] else sm.RO[sm.rec[j]]).min(axis=(1, 2))
        hand = np.where(world.obj_toss, world.t_toss, 2.0 * world.t_pick).astype(np.float64)
        return cls(sm, near, cmin, D, hand, float(world.s_per_cell))

    @property
    def args(self) -> tuple:
        return self.sm.arrays

    @property
    def R(self) -> tuple:
        return (self.near, self.cmin, self.D)

    @property
    def P(self) -> int:
        return int(self.sm.SO.shape[1])

    def start_vector(self) -> np.ndarray:
        """Exit vector of the start (``last = -1``): cost 0 in slot 0."""
        v = np.full(self.P, INF)
        v[0] = 0.0
        return v

    def cell_ports(self, cells: np.ndarray, start: int) -> tuple[np.ndarray, np.ndarray]:
        """For each cell, a job whose exit port it is and the port index: (job, port), (-1, 0) for the
        start, (-2, 0) where the cell is no exit port (then no port-model value is known there)."""
        sm = self.sm
        pj = np.full(len(cells), -2, dtype=np.int64)
        pp = np.zeros(len(cells), dtype=np.int64)
        where: dict[int, tuple[int, int]] = {}
        for j in range(len(sm.obj_np)):
            ports = sm.obj_ports[j, : sm.obj_np[j]] if sm.toss[j] else sm.rec_ports[sm.rec[j], : sm.rec_np[sm.rec[j]]]
            for a, c in enumerate(ports):
                where.setdefault(int(c), (j, a))
        for k, c in enumerate(cells):
            if int(c) == int(start):
                pj[k], pp[k] = -1, 0
            elif int(c) in where:
                pj[k], pp[k] = where[int(c)]
        return pj, pp


# ----------------------------------------------------------------------------- jitted completions
@nb.njit(cache=True)
def chain_cost(last, vin, order, n_o, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Model cost (cells, global) of doing ``order[:n_o]`` after (last, vin)."""
    P = SO.shape[1]
    v = vin.copy()
    e = np.empty(P)
    x = np.empty(P)
    for s in range(n_o):
        push(last, v, order[s], e, x, obj_np, rec_np, SO, RO, OO, toss, rec)
        v[:] = x
        last = order[s]
    return np.min(v)


@nb.njit(cache=True)
def nn_complete(last, vin, done, n_left, R, obj_np, rec_np, SO, RO, OO, toss, rec, out):
    """Nearest-neighbour completion (see the module docstring): ``construct.nearest_from`` with the
    ``near`` lists and carry credits ``cmin`` of ``R``; returns the model cost (cells, global).
    ``done`` is restored on return."""
    return nearest_from(last, vin, done, n_left, R[0], R[1], obj_np, rec_np, SO, RO, OO, toss, rec, out)


@nb.njit(cache=True)
def _first_min(vals, m):
    """Index of the first least of ``vals[:m]`` (0 when none is below inf; NaN never wins)."""
    bp = 0
    bv = INF
    for p in range(m):
        if vals[p] < bv:
            bv = vals[p]
            bp = p
    return bp


@nb.njit(cache=True)
def _insert(out, n_t, p, j):
    """Insert job ``j`` at position ``p`` of ``out[:n_t]``; returns the new length."""
    for i in range(n_t - 1, p - 1, -1):
        out[i + 1] = out[i]
    out[p] = j
    return n_t + 1


@nb.njit(cache=True)
def insertion_complete(last, vin, done, n_left, obj_np, rec_np, SO, RO, OO, toss, rec, out):
    """Cheapest-insertion completion after (last, vin): the remaining jobs, farthest from the node
    first, each inserted at its cheapest position. Returns the model cost (cells, global)."""
    n, P = SO.shape
    if n_left == 0:
        return np.min(vin)
    e = np.empty(P)
    x = np.empty(P)
    seq = np.empty(n_left, dtype=np.int64)
    key = np.empty(n_left)
    m = 0
    for j in range(n):
        if not done[j]:
            push(last, vin, j, e, x, obj_np, rec_np, SO, RO, OO, toss, rec)
            seq[m] = j
            key[m] = -np.min(e)  # farthest approach first
            m += 1
    out[:n_left] = insertion_from(last, vin, seq[np.argsort(key, kind="mergesort")], obj_np, rec_np, SO, RO, OO, toss, rec)
    return chain_cost(last, vin, out, n_left, obj_np, rec_np, SO, RO, OO, toss, rec)


@nb.njit(cache=True)
def quick_insertion_complete(last, vin, done, n_left, R, obj_np, rec_np, SO, RO, OO, toss, rec, out):
    """Cheapest insertion priced on the scalar distances ``D`` (the first link on the node's exit
    vector), farthest first; the order is then costed on the port model. About a hundred times
    cheaper than ``insertion_complete`` at 150 jobs, and within about 0.5 % of its cost."""
    D = R[2]
    n, P = SO.shape
    if n_left == 0:
        return np.min(vin)
    e = np.empty(P)
    x = np.empty(P)
    d0 = np.empty(n)
    seq = np.empty(n_left, dtype=np.int64)
    key = np.empty(n_left)
    vals = np.empty(n_left + 1)
    base = np.min(vin)
    m = 0
    for j in range(n):
        if not done[j]:
            push(last, vin, j, e, x, obj_np, rec_np, SO, RO, OO, toss, rec)
            d0[j] = np.min(e) - base
            seq[m] = j
            key[m] = -d0[j]
            m += 1
    seq = seq[np.argsort(key, kind="mergesort")]
    n_t = 0
    for j in seq:
        for p in range(n_t + 1):
            into = d0[j] if p == 0 else D[out[p - 1], j]
            vals[p] = into + D[j, out[p]] - (d0[out[p]] if p == 0 else D[out[p - 1], out[p]]) if p < n_t else into
        n_t = _insert(out, n_t, _first_min(vals, n_t + 1), j)
    return chain_cost(last, vin, out, n_t, obj_np, rec_np, SO, RO, OO, toss, rec)


@nb.njit(cache=True)
def construct_complete(last, vin, done, n_left, R, obj_np, rec_np, SO, RO, OO, toss, rec, out):
    """The ordering module's construction: the better of nearest neighbour and (port-model) cheapest
    insertion (ties: nearest neighbour)."""
    c1 = nn_complete(last, vin, done, n_left, R, obj_np, rec_np, SO, RO, OO, toss, rec, out)
    tmp = np.empty(max(n_left, 1), dtype=np.int64)
    c2 = insertion_complete(last, vin, done, n_left, obj_np, rec_np, SO, RO, OO, toss, rec, tmp)
    if c2 < c1:
        out[:n_left] = tmp[:n_left]
        return c2
    return c1


@nb.njit(cache=True)
def random_complete(last, vin, done, n_left, rng, obj_np, rec_np, SO, RO, OO, toss, rec, out):
    """A uniformly random order of the remaining jobs (the planner's splitmix64 ``rng``)."""
    n = len(done)
    m = 0
    for j in range(n):
        if not done[j]:
            out[m] = j
            m += 1
    for k in range(m - 1, 0, -1):
        q = min(int(rng_next(rng) * (k + 1)), k)
        out[k], out[q] = out[q], out[k]
    return chain_cost(last, vin, out, m, obj_np, rec_np, SO, RO, OO, toss, rec)


# kinds of completion on the port model (the planner's rollout names)
NEAREST, ORDER, RAND = 0, 1, 2


@nb.njit(cache=True)
def port_complete(kind, last, vin, done, n_left, rng, R, obj_np, rec_np, SO, RO, OO, toss, rec, out):
    """Dispatch on ``kind``: NEAREST (``"greedy"``), ORDER (``"ordering"``: quick insertion), RAND."""
    if kind == ORDER:
        return quick_insertion_complete(last, vin, done, n_left, R, obj_np, rec_np, SO, RO, OO, toss, rec, out)
    if kind == RAND:
        return random_complete(last, vin, done, n_left, rng, obj_np, rec_np, SO, RO, OO, toss, rec, out)
    return nn_complete(last, vin, done, n_left, R, obj_np, rec_np, SO, RO, OO, toss, rec, out)


# ----------------------------------------------------------------------------- leaf values for the exact model
def leaf_args(pm: "PortModel | None", cells: np.ndarray, start: int, n: int) -> tuple:
    """The tuple ``port_value`` takes: (job, port) of every candidate cell of the exact model's tables,
    the rollout arrays and the model arrays. ``pm=None`` gives an empty tuple of the same types (for
    the other rollouts: the jitted search then compiles once)."""
    if pm is None:
        e1, e2 = np.zeros(0, np.int64), np.zeros((0, 1), np.int64)
        f1, f2, f4 = np.zeros(0), np.zeros((0, 1)), np.zeros((0, 0, 1, 1))
        return (e1, e1, (e2, f1, f2), f1, 1.0, e1, e1, f2, f4, f4, np.zeros(0, np.bool_), e1)
    pj, pp = pm.cell_ports(cells, start)
    return (pj, pp, pm.R, pm.hand, pm.s_per_cell) + tuple(pm.args)


@nb.njit(cache=True)
def port_value(S, k, done_mask):
    """Seconds to finish from candidate cell ``k`` with done mask ``done_mask`` by the ``"ordering"``
    completion on the port model (``quick_insertion_complete``); -1 when cell ``k`` is no exit port."""
    pj, pp, R, hand, sp, obj_np, rec_np, SO, RO, OO, toss, rec = S
    i = pj[k]
    if i == -2:
        return -1.0
    n, P = SO.shape
    vin = np.full(P, INF)
    vin[pp[k]] = 0.0
    done = np.zeros(n, dtype=np.bool_)
    left = 0
    h = 0.0
    for j in range(n):
        done[j] = ((done_mask >> j) & 1) == 1
        if not done[j]:
            left += 1
            h += hand[j]
    out = np.empty(max(left, 1), dtype=np.int64)
    return quick_insertion_complete(i, vin, done, left, R, obj_np, rec_np, SO, RO, OO, toss, rec, out) * sp + h
