"""Starting orders on the static port model: nearest neighbour and insertion.

* ``nearest``: from where the robot stands, do next the job whose end is reached soonest (the
  port model's version of the greedy baseline, with approach cells chosen jointly).
* ``insertion``: insert the jobs one by one, farthest from the start first, each at its cheapest
  position (full cheapest insertion is O(n^3 P^2); this order-fixed variant is O(n^2 P^2) and is
  what the search's recreate step does anyway).

Both are the start-of-plan cases of ``nearest_from`` and ``insertion_from``, which build from any
job and exit vector: the MCTS rollouts on the port model (``planners.mcts.ports``) run them there.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from tidyplan.search.surrogate import backward, block_cost_from, forward_from, push, tour_work


@nb.njit(cache=True)
def nearest_from(last, vin, done, n_left, near, cmin, obj_np, rec_np, SO, RO, OO, toss, rec, out):
    """Nearest-neighbour order of the ``n_left`` undone jobs after job ``last`` with exit costs ``vin``,
    written to ``out``; returns its cost. The next job is the one of least exit cost minus its credit
    ``cmin[j]``; candidates are the undone jobs among ``near[last]``, all undone jobs when none is left
    there (or ``near`` has no columns). ``done`` is restored on return."""
    n, P = SO.shape
    K = near.shape[1]
    v = vin.copy()
    e = np.empty(P)
    x = np.empty(P)
    bx = np.empty(P)
    for s in range(n_left):
        best = -1
        bkey = np.inf
        for q in range(K + n):
            if q < K:
                if last < 0:
                    continue
                j = near[last, q]
            elif q == K and best >= 0:
                break
            else:
                j = q - K
            if j < 0 or done[j]:
                continue
            push(last, v, j, e, x, obj_np, rec_np, SO, RO, OO, toss, rec)
            key = np.min(x) - cmin[j]
            if key < bkey or best < 0:
                bkey = key
                best = j
                bx[:] = x
        out[s] = best
        done[best] = True
        v[:] = bx
        last = best
    for s in range(n_left):
        done[out[s]] = False
    return np.min(v)


@nb.njit(cache=True)
def nearest(obj_np, rec_np, SO, RO, OO, toss, rec):
    """Nearest-neighbour order on the port model (every job a candidate, no credit)."""
    n, P = SO.shape
    order = np.empty(n, dtype=np.int64)
    nearest_from(-1, np.zeros(P), np.zeros(n, dtype=np.bool_), n, np.empty((n, 0), dtype=np.int64), np.zeros(n),
                 obj_np, rec_np, SO, RO, OO, toss, rec, order)
    return order


@nb.njit(cache=True)
def insertion_from(last, vin, seq, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Insert the jobs of ``seq`` in that sequence, each at its cheapest position, into a tour done
    after job ``last`` with exit costs ``vin`` (ties: the earliest position); returns the tour."""
    tour, F, E, B, e, x, x2 = tour_work(len(seq), SO.shape[1])
    one = np.empty(1, dtype=np.int64)
    n_t = 0
    for j in seq:
        forward_from(last, vin, tour, n_t, F, E, obj_np, rec_np, SO, RO, OO, toss, rec)
        backward(tour, n_t, B, obj_np, rec_np, SO, RO, OO, toss, rec)
        one[0] = j
        bp = 0
        bv = np.inf
        for p in range(n_t + 1):
            v = block_cost_from(last, vin, p, one, 1, tour, n_t, F, B, e, x, x2,
                                obj_np, rec_np, SO, RO, OO, toss, rec)
            if v < bv:
                bv = v
                bp = p
        for i in range(n_t - 1, bp - 1, -1):
            tour[i + 1] = tour[i]
        tour[bp] = j
        n_t += 1
    return tour


@nb.njit(cache=True)
def insertion(seq, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Insert the jobs of ``seq`` in that sequence, each at its cheapest position (from the start)."""
    return insertion_from(-1, np.zeros(1), seq, obj_np, rec_np, SO, RO, OO, toss, rec)


def farthest_first(sm) -> np.ndarray:
    """Jobs sorted by decreasing distance of their object from the start (ties: index)."""
    d = sm.SO.min(axis=1)
    return np.lexsort((np.arange(len(d)), -d)).astype(np.int64)
