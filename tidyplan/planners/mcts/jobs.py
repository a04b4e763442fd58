"""Job-level costs for the MCTS planner, computed from reverse distance fields and cached per done mask.

With capacity 1 every plan is a sequence of *jobs*: toss object ``i`` (drive to a cell reaching it,
pick) or place object ``i`` (drive to a cell reaching it, pick, drive to a cell reaching its
receptacle, place). Moves are symmetric on enterable cells (a diagonal needs the same two orthogonal
cells either way), so one multi-source Dijkstra *from the targets* gives a job's cost from every robot
cell at once:

* ``G`` = field from the receptacle's reaching cells under the floor with object ``i`` lifted;
* ``P`` = field from object ``i``'s reaching cells ``r`` with initial cost ``G[r]`` (place) or 0 (toss),
  under the floor with ``i`` still lying there.

``P[c]`` is then the least travel of the whole job from cell ``c``, with the best pick cell chosen for the
second leg, and following parent pointers ``c -> r* -> e*`` gives the pick cell and the end cell. The
tables hold, per done mask (a *slot*) and job, the job's seconds and end cell for every *candidate cell*
(cells a job can end on, plus the start; in primitive mode every cell). They fill lazily inside the
jitted search; a slot costs ``n * K`` entries, so memory grows with the masks the search visits.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from tidyplan.model.actions import PLACE, pick
from tidyplan.model.paths import dijkstra, moves_along

INF = np.inf
NO_SLOT = -1


# ----------------------------------------------------------------------------- jitted primitives
@nb.njit(cache=True)
def _enterable(static_free, obj_cell, done, lifted):
    """Enterable mask with objects not in ``done`` (and not ``lifted``; -1 = none) on the floor."""
    ent = static_free.copy()
    for j in range(len(obj_cell)):
        if ((done >> j) & 1) == 0 and j != lifted:
            ent[obj_cell[j]] = False
    return ent


@nb.njit(cache=True)
def reach_cells(target, ent, w, h, reach):
    """Enterable cells within Chebyshev ``reach`` of ``target``, ascending."""
    tx = target % w
    ty = target // w
    x0, x1 = max(0, tx - reach), min(w - 1, tx + reach)
    y0, y1 = max(0, ty - reach), min(h - 1, ty + reach)
    out = np.empty((x1 - x0 + 1) * (y1 - y0 + 1), dtype=np.int64)  # the box clipped to the grid
    k = 0
    for y in range(y0, y1 + 1):
        for x in range(x0, x1 + 1):
            c = y * w + x
            if ent[c]:
                out[k] = c
                k += 1
    return np.sort(out[:k])


@nb.njit(cache=True)
def _origins(parent):
    """``origin[c]``: the source cell that ``c``'s parent chain ends on (-1 where unreached)."""
    C = len(parent)
    origin = np.full(C, -3, dtype=np.int64)
    stack = np.empty(C, dtype=np.int64)
    for c in range(C):
        if origin[c] != -3:
            continue
        top = 0
        x = c
        while origin[x] == -3:
            p = parent[x]
            if p == -2:
                origin[x] = -1
                break
            if p == -1:
                origin[x] = x
                break
            stack[top] = x
            top += 1
            x = p
        o = origin[x]
        for t in range(top):
            origin[stack[t]] = o
    return origin


@nb.njit(cache=True)
def floor_fields(free, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, i):
    """Job ``i``'s reverse fields on the floor ``free`` (objects where they lie now):
    (distP, parentP, distG, parentG); G is empty for a toss object. Distances in cells."""
    C = w * h
    distG = np.empty(0, dtype=np.float64)
    parentG = np.empty(0, dtype=np.int64)
    srcs = reach_cells(obj_cell[i], free, w, h, reach)
    init = np.zeros(len(srcs), dtype=np.float64)
    if not obj_toss[i]:
        ent2 = free.copy()
        ent2[obj_cell[i]] = True
        rsrc = reach_cells(rec_cell[obj_rec[i]], ent2, w, h, reach)
        distG = np.empty(C, dtype=np.float64)
        parentG = np.empty(C, dtype=np.int64)
        dijkstra(ent2, w, h, rsrc, np.zeros(len(rsrc), dtype=np.float64), distG, parentG)
        for k in range(len(srcs)):
            init[k] = distG[srcs[k]]
    distP = np.empty(C, dtype=np.float64)
    parentP = np.empty(C, dtype=np.int64)
    dijkstra(free, w, h, srcs, init, distP, parentP)
    return distP, parentP, distG, parentG


@nb.njit(cache=True)
def job_fields(static_free, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, done, i):
    """The reverse fields of job ``i`` under done mask ``done``: (distP, parentP, distG, parentG).

    For a toss job ``distG``/``parentG`` are empty. Distances are in cells."""
    return floor_fields(_enterable(static_free, obj_cell, done, -1), obj_cell, obj_toss, obj_rec, rec_cell,
                        w, h, reach, i)


@nb.njit(cache=True)
def fill_slot_job(static_free, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, s_per_cell, t_toss,
                  t_pick, cand, cell2k, done, i, cost_row, end_row, gcost_row, gend_row):
    """Fill one (mask, job) row: job seconds and end candidate index from every candidate cell.

    ``gcost_row``/``gend_row`` (length K, or 0 to skip) receive the *place leg* alone (for a robot
    already carrying ``i``): seconds to the receptacle's reaching cell plus the place."""
    distP, parentP, distG, parentG = job_fields(static_free, obj_cell, obj_toss, obj_rec, rec_cell, w, h,
                                                reach, done, i)
    oP = _origins(parentP)
    toss = obj_toss[i]
    hand = t_toss if toss else 2.0 * t_pick
    oG = oP
    if not toss:
        oG = _origins(parentG)
    for k in range(len(cand)):
        c = cand[k]
        d = distP[c]
        if d < INF:
            cost_row[k] = d * s_per_cell + hand
            r = oP[c]
            e = r if toss else oG[r]
            end_row[k] = cell2k[e]
        else:
            cost_row[k] = INF
            end_row[k] = -1
    if len(gcost_row) > 0 and not toss:
        for k in range(len(cand)):
            c = cand[k]
            d = distG[c]
            if d < INF:
                gcost_row[k] = d * s_per_cell + t_pick
                gend_row[k] = cell2k[oG[c]]
            else:
                gcost_row[k] = INF
                gend_row[k] = -1


# ----------------------------------------------------------------------------- the table store
class JobTables:
    """Lazily filled job tables of one instance (see the module docstring for what a row holds).

    Arrays (n objects, K candidate cells, S allocated slots):
        slot_of: int64[2**n], the slot of a done mask or -1; filled: bool[S, n];
        cost: float64[S, n, K] seconds (inf = job not doable there); end: int32[S, n, K];
        gcost/gend: the same for the place leg alone (primitive mode only, else K dimension 0);
        meta: int64[1], slots in use.
    ``args`` is the tuple the jitted search takes, in order; ``grow`` reallocates when slots run out.
    """

    def __init__(self, mdp, primitive: bool = False, slots: int = 256):
        world = mdp.world
        self.world = world
        self.n = world.n_objects
        self.primitive = primitive
        C = world.n_cells
        if primitive:
            cand = np.arange(C, dtype=np.int64)
        else:
            keep = np.zeros(C, dtype=np.bool_)
            keep[world.start] = True
            targets = [int(world.obj_cell[i]) for i in range(self.n) if world.obj_toss[i]]
            targets += sorted({int(world.rec_cell[world.obj_rec[i]]) for i in range(self.n) if not world.obj_toss[i]})
            for t in targets:
                keep[world.reach_cells(t, world.static_free)] = True
            cand = np.flatnonzero(keep).astype(np.int64)
        self.cand = cand
        self.cell2k = np.full(C, -1, dtype=np.int64)
        self.cell2k[cand] = np.arange(len(cand))
        self.K = len(cand)
        self.slot_of = np.full(1 << self.n, NO_SLOT, dtype=np.int64)
        self.meta = np.zeros(1, dtype=np.int64)
        self.world_args = (world.static_free, world.obj_cell, world.obj_toss, world.obj_rec, world.rec_cell,
                           np.int64(world.width), np.int64(world.height), np.int64(world.reach),
                           float(world.s_per_cell), float(world.t_toss), float(world.t_pick))
        self._alloc(max(1, min(slots, 1 << self.n)))

    @property
    def bytes_per_slot(self) -> int:
        kg = self.K if self.primitive else 0
        return self.n * (self.K * 12 + kg * 12 + 1)

    def _alloc(self, S: int) -> None:
        n, K = self.n, self.K
        kg = K if self.primitive else 0
        new = (np.zeros((S, n), dtype=np.bool_), np.full((S, n, K), INF), np.full((S, n, K), -1, dtype=np.int32),
               np.full((S, n, kg), INF), np.full((S, n, kg), -1, dtype=np.int32))
        if hasattr(self, "filled"):
            used = int(self.meta[0])
            for dst, src in zip(new, (self.filled, self.cost, self.end, self.gcost, self.gend)):
                dst[:used] = src[:used]
        self.filled, self.cost, self.end, self.gcost, self.gend = new

    @property
    def capacity(self) -> int:
        return self.filled.shape[0]

    @property
    def used(self) -> int:
        return int(self.meta[0])

    def grow(self, slots: int) -> None:
        """Reallocate to hold ``slots`` slots (at most 2**n), keeping the filled ones."""
        slots = min(int(slots), 1 << self.n)
        if slots > self.capacity:
            self._alloc(slots)

    @property
    def args(self) -> tuple:
        return (self.slot_of, self.meta, self.filled, self.cost, self.end, self.gcost, self.gend,
                self.cand, self.cell2k) + self.world_args

    # -- realising jobs as primitive actions ----------------------------------------------------
    def job_actions(self, cell: int, done: int, i: int) -> tuple[list[int], int, float]:
        """Primitive actions of job ``i`` from ``cell`` (done mask ``done``): (actions, end cell, seconds)."""
        world = self.world
        distP, parentP, _, parentG = job_fields(*self.world_args[:8], np.int64(done), np.int64(i))
        acts, end = _drive(distP, parentP, cell, world.width, f"job {i} is not doable from cell {cell} with done mask {done}")
        acts.append(pick(i))
        if world.obj_toss[i]:
            return acts, end, float(distP[cell] * world.s_per_cell + world.t_toss)
        chain2 = _chain(parentG, end)
        acts += moves_along(chain2, world.width) + [PLACE]
        return acts, chain2[-1], float(distP[cell] * world.s_per_cell + 2 * world.t_pick)

    def place_actions(self, cell: int, done: int, i: int) -> tuple[list[int], int, float]:
        """Primitive actions that finish a carried place object ``i``: drive to its receptacle, place."""
        world = self.world
        _, _, distG, parentG = job_fields(*self.world_args[:8], np.int64(done), np.int64(i))
        acts, end = _drive(distG, parentG, cell, world.width, f"receptacle of object {i} is not reachable from cell {cell}")
        return acts + [PLACE], end, float(distG[cell] * world.s_per_cell + world.t_pick)


def _drive(dist: np.ndarray, parent: np.ndarray, cell: int, w: int, why: str) -> tuple[list[int], int]:
    """Moves from ``cell`` to the source of the field (``dist``, ``parent``) and the cell reached;
    ``ValueError(why)`` when ``cell`` cannot reach it."""
    if not np.isfinite(dist[cell]):
        raise ValueError(why)
    chain = _chain(parent, cell)
    return moves_along(chain, w), chain[-1]


def _chain(parent: np.ndarray, c: int) -> list[int]:
    """Cells from ``c`` along parent pointers to the field's source (both included)."""
    out = [int(c)]
    while parent[out[-1]] >= 0:
        out.append(int(parent[out[-1]]))
    return out


# ----------------------------------------------------------------------------- lazy lookups (jitted)
@nb.njit(cache=True)
def slot_for(slot_of, meta, filled, done):
    """The slot of mask ``done``, claiming a fresh one if needed; -1 when the store is full."""
    s = slot_of[done]
    if s >= 0:
        return s
    if meta[0] >= filled.shape[0]:
        return -1
    s = meta[0]
    meta[0] += 1
    slot_of[done] = s
    return s


@nb.njit(cache=True)
def job_row(slot_of, meta, filled, cost, end, gcost, gend, cand, cell2k, static_free, obj_cell, obj_toss,
            obj_rec, rec_cell, w, h, reach, s_per_cell, t_toss, t_pick, done, i):
    """The slot holding job ``i`` under mask ``done``, filling it on first use; -1 if the store is full."""
    s = slot_for(slot_of, meta, filled, done)
    if s < 0:
        return -1
    if not filled[s, i]:
        fill_slot_job(static_free, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, s_per_cell, t_toss,
                      t_pick, cand, cell2k, done, i, cost[s, i], end[s, i], gcost[s, i], gend[s, i])
        filled[s, i] = True
    return s


# ----------------------------------------------------------------------------- order refinement
def refine_order(world, order, start: int | None = None, done: int = 0) -> tuple[float, list[int]]:
    """The fastest realisation of a fixed job order: (seconds, primitive actions).

    The project's one order evaluator (``tidyplan.search.evaluate.OrderEvaluator``, a layered
    shortest path choosing the approach cells jointly) from robot cell ``start`` with the objects
    of ``done`` gone. Exact for the order, so it is never slower than the job-by-job realisation
    the search commits. Raises ``ValueError`` when the order cannot be done.
    """
    from tidyplan.search.evaluate import evaluator_of_world

    ev = evaluator_of_world(world)
    on_floor = np.array([((done >> j) & 1) == 0 for j in range(world.n_objects)], dtype=np.bool_)
    travel, actions = ev.plan(order, on_floor=on_floor, start=start)
    if actions is None:
        raise ValueError(f"order {list(order)} is not doable: a target cannot be reached in its turn")
    return travel * world.s_per_cell + ev.handling(order), actions
