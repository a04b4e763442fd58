"""Order costs on the static port model (``static.StaticModel``), jitted for the search.

An order's cost is a layered shortest path over ports: a vector of arrival costs over the ports
where the last job ended, pushed through each job with the port-to-port matrices. ``forward`` and
``backward`` keep those vectors for every position, so inserting a job (or a block of jobs)
anywhere is priced exactly on this model in O(P^2) per position. The ``*_from`` kernels start
after a given job and exit vector (a search node) instead of at the start; ``backward_tail`` ends
before a given job and its costs-to-go, and ``join`` closes the two halves: a window of a longer
order is priced without touching the rest of it.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def _relax(vin, n_in, M, n_out, out):
    """One min-plus layer: out[c] = min over a < n_in of vin[a] + M[a, c], for c < n_out (every
    push and pull of a cost vector through a port-to-port block is one)."""
    for c in range(n_out):
        best = np.inf
        for a in range(n_in):
            v = vin[a] + M[a, c]
            if v < best:
                best = v
        out[c] = best


@nb.njit(cache=True)
def push(i, vin, j, out_e, out_x, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Arrival costs at job ``j``'s entry ports (``out_e``) and exit ports (``out_x``) given the
    exit costs ``vin`` of job ``i`` (i < 0: the start, cost vin[0])."""
    P = out_e.shape[0]
    if i < 0:
        for b in range(obj_np[j]):
            out_e[b] = vin[0] + SO[j, b]
    else:
        # the P x P block of the pair (indexing it directly, not through a helper function,
        # keeps numba from passing the 4-d arrays on every lookup: a hundredfold difference)
        M = OO[i, j] if toss[i] else RO[rec[i], j]
        _relax(vin, obj_np[i] if toss[i] else rec_np[rec[i]], M, obj_np[j], out_e)
    for b in range(obj_np[j], P):
        out_e[b] = np.inf
    if toss[j]:
        for b in range(P):
            out_x[b] = out_e[b]
    else:
        r = rec[j]
        _relax(out_e, obj_np[j], RO[r, j].T, rec_np[r], out_x)
        for q in range(rec_np[r], P):
            out_x[q] = np.inf


@nb.njit(cache=True)
def forward_from(last, vin, tour, n_t, F, E, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Fill F[p] (exit costs) and E[p] (entry costs) of ``tour[:n_t]`` done after job ``last`` with
    exit costs ``vin``."""
    for p in range(n_t):
        if p == 0:
            push(last, vin, tour[0], E[0], F[0], obj_np, rec_np, SO, RO, OO, toss, rec)
        else:
            push(tour[p - 1], F[p - 1], tour[p], E[p], F[p], obj_np, rec_np, SO, RO, OO, toss, rec)


@nb.njit(cache=True)
def forward(tour, n_t, F, E, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Fill F[p] (exit costs) and E[p] (entry costs) for positions 0..n_t-1; return the total."""
    forward_from(-1, np.zeros(1), tour, n_t, F, E, obj_np, rec_np, SO, RO, OO, toss, rec)
    if n_t == 0:
        return 0.0
    return np.min(F[n_t - 1])


@nb.njit(cache=True)
def pull(j, k, Bk, out, obj_np, rec_np, RO, OO, toss, rec):
    """Cost to go from each entry port of job ``j`` (its own job included) into ``out``, given that
    job ``k`` follows with entry costs-to-go ``Bk`` (k < 0: ``j`` is the last job)."""
    P = out.shape[0]
    x = np.empty(P)
    nx = obj_np[j] if toss[j] else rec_np[rec[j]]
    # x[q]: cost to go from exit port q of j
    if k < 0:
        x[:nx] = 0.0
    else:
        M = OO[j, k] if toss[j] else RO[rec[j], k]
        _relax(Bk, obj_np[k], M.T, nx, x)
    for b in range(P):
        out[b] = np.inf
    if toss[j]:
        for b in range(obj_np[j]):
            out[b] = x[b]
    else:
        _relax(x, nx, RO[rec[j], j], obj_np[j], out)


@nb.njit(cache=True)
def backward_tail(tour, n_t, B, nxt, Bn, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Fill B[p] for positions n_t-1..0 of ``tour[:n_t]`` followed by job ``nxt`` whose entry
    costs-to-go are ``Bn`` (nxt < 0: nothing follows): a window of a longer order."""
    for p in range(n_t - 1, -1, -1):
        if p == n_t - 1:
            pull(tour[p], nxt, Bn, B[p], obj_np, rec_np, RO, OO, toss, rec)
        else:
            pull(tour[p], tour[p + 1], B[p + 1], B[p], obj_np, rec_np, RO, OO, toss, rec)


@nb.njit(cache=True)
def backward(tour, n_t, B, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Fill B[p, b] = cost to go from entry port b of the job at position p (its own job included)."""
    backward_tail(tour, n_t, B, -1, B[0], obj_np, rec_np, SO, RO, OO, toss, rec)


@nb.njit(cache=True)
def join(j, x, k, Bk, obj_np, RO, OO, toss, rec):
    """Total cost of an order split after job ``j`` (exit costs ``x``) and before job ``k`` (entry
    costs-to-go ``Bk``; k < 0: ``j`` ends the order)."""
    best = np.inf
    if k < 0:
        for q in range(len(x)):
            if x[q] < best:
                best = x[q]
        return best
    M = OO[j, k] if toss[j] else RO[rec[j], k]
    for q in range(len(x)):  # ports past j's own are inf in x
        if x[q] == np.inf:
            continue
        for b in range(obj_np[k]):
            v = x[q] + M[q, b] + Bk[b]
            if v < best:
                best = v
    return best


@nb.njit(cache=True)
def tour_work(n, P):
    """The arrays a tour edit needs for ``n`` jobs and ``P`` ports: (tour, F, E, B, e, x, x2), the
    forward/entry/backward prefix tables and three port vectors."""
    return (np.empty(n, dtype=np.int64), np.empty((n + 1, P)), np.empty((n + 1, P)), np.empty((n + 1, P)),
            np.empty(P), np.empty(P), np.empty(P))


@nb.njit(cache=True)
def tour_cost(tour, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Cost of a whole order on the static port model (cells)."""
    n_t = len(tour)
    P = SO.shape[1]
    F = np.empty((max(n_t, 1), P))
    E = np.empty((max(n_t, 1), P))
    return forward(tour, n_t, F, E, obj_np, rec_np, SO, RO, OO, toss, rec)


@nb.njit(cache=True, inline="always")
def block_cost_from(last, vin, p, block, nb_, tour, n_t, F, B, e, x, x2, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Total cost when ``block[:nb_]`` is inserted before position ``p`` of ``tour[:n_t]``, the tour
    done after job ``last`` with exit costs ``vin`` (F, B: its ``forward_from`` and ``backward``)."""
    for k in range(nb_):
        j = block[k]
        if k == 0:
            if p == 0:
                push(last, vin, j, e, x, obj_np, rec_np, SO, RO, OO, toss, rec)
            else:
                push(tour[p - 1], F[p - 1], j, e, x, obj_np, rec_np, SO, RO, OO, toss, rec)
        else:
            push(block[k - 1], x2, j, e, x, obj_np, rec_np, SO, RO, OO, toss, rec)
        if k < nb_ - 1:
            x2[:] = x
    if p == n_t:
        return join(block[nb_ - 1], x, -1, x, obj_np, RO, OO, toss, rec)
    return join(block[nb_ - 1], x, tour[p], B[p], obj_np, RO, OO, toss, rec)


@nb.njit(cache=True)
def block_cost_at(p, block, nb_, tour, n_t, F, B, e, x, x2, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Total cost when ``block[:nb_]`` is inserted before position ``p`` of ``tour[:n_t]`` (done from the start)."""
    return block_cost_from(-1, np.zeros(1), p, block, nb_, tour, n_t, F, B, e, x, x2,
                           obj_np, rec_np, SO, RO, OO, toss, rec)
