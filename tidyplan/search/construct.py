"""Starting orders on the static port model: nearest neighbour and insertion.

* ``nearest``: from where the robot stands, do next the job whose end is reached soonest (the
  port model's version of the greedy baseline, with approach cells chosen jointly).
* ``insertion``: insert the jobs one by one, farthest from the start first, each at its cheapest
  position (full cheapest insertion is O(n^3 P^2); this order-fixed variant is O(n^2 P^2) and is
  what the search's recreate step does anyway).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from tidyplan.search.surrogate import backward, block_cost_at, forward, push, tour_work


@nb.njit(cache=True)
def nearest(obj_np, rec_np, SO, RO, OO, toss, rec):
    """Nearest-neighbour order on the port model."""
    n, P = SO.shape
    done = np.zeros(n, dtype=np.bool_)
    order = np.empty(n, dtype=np.int64)
    vin = np.zeros(P)
    e = np.empty(P)
    x = np.empty(P)
    bx = np.empty(P)
    last = -1
    for k in range(n):
        best = np.inf
        bj = -1
        for j in range(n):
            if done[j]:
                continue
            push(last, vin, j, e, x, obj_np, rec_np, SO, RO, OO, toss, rec)
            v = np.min(x)
            if v < best or bj < 0:
                best = v
                bj = j
                bx[:] = x
        order[k] = bj
        done[bj] = True
        vin[:] = bx
        last = bj
    return order


@nb.njit(cache=True)
def insertion(seq, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Insert the jobs of ``seq`` in that sequence, each at its cheapest position."""
    n, P = SO.shape
    tour, F, E, B, e, x, x2 = tour_work(n, P)
    one = np.empty(1, dtype=np.int64)
    n_t = 0
    for j in seq:
        forward(tour, n_t, F, E, obj_np, rec_np, SO, RO, OO, toss, rec)
        backward(tour, n_t, B, obj_np, rec_np, SO, RO, OO, toss, rec)
        one[0] = j
        bp = 0
        bv = np.inf
        for p in range(n_t + 1):
            v = block_cost_at(p, one, 1, tour, n_t, F, B, e, x, x2, obj_np, rec_np, SO, RO, OO, toss, rec)
            if v < bv:
                bv = v
                bp = p
        for i in range(n_t - 1, bp - 1, -1):
            tour[i + 1] = tour[i]
        tour[bp] = j
        n_t += 1
    return tour


def farthest_first(sm) -> np.ndarray:
    """Jobs sorted by decreasing distance of their object from the start (ties: index)."""
    d = sm.SO.min(axis=1)
    return np.lexsort((np.arange(len(d)), -d)).astype(np.int64)
