"""Exact optimum for few jobs: dynamic programming over (done set, robot cell).

A Held-Karp DP over (done set, last job) with one end cell per job is not exact here: where the
robot stands after a job (which of the cells reaching the item) changes the next leg, and with
a single end cell per job the DP would only give a heuristic. The exact state is (done set S,
robot cell u) with u any cell reaching the last item handled: the future cost depends on nothing
else, since the floor is fixed by S. This is value iteration restricted to the cells where a job can
end, computed forward over the sets in increasing order:

* for each set S one multi-source Dijkstra from every end cell u (initial cost V[S, u]) under
  the floor of S gives the arrival cost at the cells reaching every remaining object;
* a toss of object l ends where it was picked: V[S+l, u] for u reaching l;
* a place object l is carried from there: one more Dijkstra (l's cell now open) to the cells
  reaching its receptacle gives V[S+l, u] for those.

The minimum of V[all, .] is the optimum over every plan (any plan is an order plus approach cells),
so the result is proven optimal. Work grows as 2^n times a few grid sweeps: ``estimate_seconds``
says up front whether it fits a budget.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from tidyplan.search.bounds.ports import port_sets
from tidyplan.search.evaluate import OrderEvaluator
from tidyplan.model.paths import make_work, reset
from tidyplan.search.order_kernels import leg, ports_of

MAX_DP_OBJECTS = 16  # 2^16 sets x cells of V, last and pred: about 130 MB
SETTLE_S = 1.2e-7  # seconds per settled cell, measured on the dev machine (conservative)


def estimate_seconds(world, comp_cells: int) -> float:
    """Rough wall time of the DP: 2^n sets, each a sweep plus half its place objects' carry legs."""
    n = world.n_objects
    n_place = n - int(world.obj_toss.sum())
    return (2.0 ** n) * comp_cells * (1.0 + 0.5 * n_place) * SETTLE_S


@nb.njit(cache=True)
def _dp(static_free, comp, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, start, ucell, uidx):
    n = len(obj_cell)
    U = len(ucell)
    C = w * h
    nS = np.int64(1) << n
    V = np.full((nS, U), np.inf)
    last = np.full((nS, U), -1, dtype=np.int8)
    pred = np.full((nS, U), -2, dtype=np.int32)  # U index of the cell before, -1 = start
    dist, settled, is_port, parent, lastb, touched, buckets = make_work(C)
    maxp = (2 * reach + 1) * (2 * reach + 1)
    src_c = np.empty(max(U, 1) + 1, dtype=np.int64)
    src_v = np.empty(max(U, 1) + 1, dtype=np.float64)
    allp = np.empty(maxp * n, dtype=np.int64)
    allv = np.empty(maxp * n, dtype=np.float64)
    root = np.empty(maxp * n, dtype=np.int64)
    p_off = np.zeros(n + 1, dtype=np.int64)
    rports = np.empty(maxp, dtype=np.int64)
    rvals = np.empty(maxp, dtype=np.float64)
    e_c = np.empty(maxp, dtype=np.int64)
    e_v = np.empty(maxp, dtype=np.float64)
    e_root = np.empty(maxp, dtype=np.int64)
    free = np.empty(C, dtype=np.bool_)
    tmp = np.empty(maxp, dtype=np.int64)
    for S in range(nS):
        # sources: the robot's possible cells with done set S
        ns = 0
        if S == 0:
            src_c[0] = start
            src_v[0] = 0.0
            ns = 1
        else:
            for u in range(U):
                if V[S, u] < np.inf:
                    src_c[ns] = ucell[u]
                    src_v[ns] = V[S, u]
                    ns += 1
        if ns == 0 or S == nS - 1:
            continue
        free[:] = static_free
        for i in range(n):
            if not (S >> i) & 1:
                free[obj_cell[i]] = False
        # one sweep to the cells reaching every remaining object
        npt = 0
        for l in range(n):
            p_off[l] = npt
            if not (S >> l) & 1:
                k = ports_of(free, comp, w, h, reach, obj_cell[l], tmp)
                for i in range(k):
                    allp[npt] = tmp[i]
                    npt += 1
        p_off[n] = npt
        nt = leg(free, w, h, src_c, src_v, ns, allp, npt, allv, dist, settled, is_port, parent, lastb, touched,
                 buckets)
        for i in range(npt):  # which source cell each port's shortest path starts from
            c = allp[i]
            if allv[i] < np.inf:
                while parent[c] >= 0:
                    c = parent[c]
            root[i] = c
        reset(dist, settled, parent, lastb, touched, nt)
        for l in range(n):
            if (S >> l) & 1:
                continue
            S2 = S | (np.int64(1) << l)
            ne = 0
            for i in range(p_off[l], p_off[l + 1]):
                if allv[i] < np.inf:
                    e_c[ne] = allp[i]
                    e_v[ne] = allv[i]
                    e_root[ne] = root[i]
                    ne += 1
            if ne == 0:
                continue
            if obj_toss[l]:
                for i in range(ne):
                    u = uidx[e_c[i]]
                    if e_v[i] < V[S2, u]:
                        V[S2, u] = e_v[i]
                        last[S2, u] = l
                        pred[S2, u] = -1 if S == 0 else uidx[e_root[i]]
                continue
            free[obj_cell[l]] = True
            k = ports_of(free, comp, w, h, reach, rec_cell[obj_rec[l]], rports)
            nt = leg(free, w, h, e_c, e_v, ne, rports, k, rvals, dist, settled, is_port, parent, lastb, touched,
                     buckets)
            for i in range(k):
                if rvals[i] < V[S2, uidx[rports[i]]]:
                    c = rports[i]
                    while parent[c] >= 0:
                        c = parent[c]
                    r = -1
                    for q in range(ne):
                        if e_c[q] == c:
                            r = e_root[q]
                    u = uidx[rports[i]]
                    V[S2, u] = rvals[i]
                    last[S2, u] = l
                    pred[S2, u] = -1 if S == 0 else uidx[r]
            reset(dist, settled, parent, lastb, touched, nt)
            free[obj_cell[l]] = False
    return V[nS - 1], last, pred


def solve_exact(world, evaluator: OrderEvaluator | None = None) -> tuple[float, list[int]]:
    """(optimal travel in cells, an optimal order) by the (set, cell) DP; n <= MAX_DP_OBJECTS."""
    n = world.n_objects
    if n > MAX_DP_OBJECTS:
        raise ValueError(f"the exact DP takes at most {MAX_DP_OBJECTS} objects, this instance has {n}")
    ev = evaluator or OrderEvaluator(world)
    w, h, r = world.width, world.height, world.reach
    op, rp = port_sets(world, ev.comp)  # a job ends on a port of the item it handled last
    ucell = np.array(sorted({c for ports in op + rp for c in ports}), dtype=np.int64)
    uidx = np.full(world.n_cells, -1, dtype=np.int64)
    uidx[ucell] = np.arange(len(ucell))
    vfinal, last, pred = _dp(world.static_free, ev.comp, world.obj_cell, world.obj_toss, world.obj_rec,
                             world.rec_cell, np.int64(w), np.int64(h), np.int64(r), np.int64(world.start), ucell, uidx)
    u = int(np.argmin(vfinal))
    best = float(vfinal[u])
    if not math.isfinite(best):
        raise ValueError("the exact DP found no complete plan: the instance is infeasible")
    order: list[int] = []
    S = (1 << n) - 1
    while S:
        l = int(last[S, u])
        order.append(l)
        u = int(pred[S, u])
        S &= ~(1 << l)
    order.reverse()
    return best, order
