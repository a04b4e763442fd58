"""The assignment solver of the bound library: the Hungarian method, resumable a chunk of rows at a time.

Shortest augmenting paths with row and column potentials (u, v) on a dense square matrix (inf: no
arc, priced ``big``). After any number of rows, (u, v) is dual feasible, so the *dual value*

    sum_j v_j + sum_i min over finite W[i, j] of (W[i, j] - v_j)

is a lower bound on every assignment over the finite arcs, for *any* v (LP duality): a bound never
rests on the solver's exactness or on its finishing, and rises as rows are added (after the last
row it is the assignment's value). The port Lagrangian warm-starts it from the last iteration's
column potentials (``lagrangian.warm_assignment``); the octile bound (``octile_bound``) runs it in
chunks under the budget's clock.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def init_rows(W, big, u, vv):
    """Row potentials u[1:] that make (u, vv) feasible for the column potentials vv[1:] (1-based)."""
    n = W.shape[0]
    for i in range(n):
        m = np.inf
        for j in range(n):
            c = W[i, j] if W[i, j] < np.inf else big
            if c - vv[j + 1] < m:
                m = c - vv[j + 1]
        u[i + 1] = m


@nb.njit(cache=True)
def assign_rows(W, big, u, vv, p, way, minv, used, i0, i1):
    """Add rows i0..i1-1 (1-based) to the assignment: one shortest augmenting path each, keeping
    (u, vv) feasible and the matched arcs tight. ``p[j]``: the row on column j (0: none)."""
    n = W.shape[0]
    for i in range(i0, i1):
        p[0] = i
        j0 = 0
        minv[:] = np.inf
        used[:] = False
        while True:
            used[j0] = True
            i0_ = p[j0]
            delta = np.inf
            j1 = 0
            for j in range(1, n + 1):
                if not used[j]:
                    c = W[i0_ - 1, j - 1]
                    if c == np.inf:
                        c = big
                    cur = c - u[i0_] - vv[j]
                    if cur < minv[j]:
                        minv[j] = cur
                        way[j] = j0
                    if minv[j] < delta:
                        delta = minv[j]
                        j1 = j
            for j in range(n + 1):
                if used[j]:
                    u[p[j]] += delta
                    vv[j] -= delta
                else:
                    minv[j] -= delta
            j0 = j1
            if p[j0] == 0:
                break
        while True:
            j1 = way[j0]
            p[j0] = p[j1]
            j0 = j1
            if j0 == 0:
                break


@nb.njit(cache=True)
def dual_value(W, v):
    """sum_j v_j + sum_i min over finite W[i, j] of (W[i, j] - v_j): a lower bound on every
    assignment of ``W`` over its finite arcs, for any ``v`` (-inf if a row has no finite arc)."""
    n = W.shape[0]
    total = 0.0
    for j in range(n):
        total += v[j]
    for i in range(n):
        m = np.inf
        for j in range(n):
            if W[i, j] < np.inf and W[i, j] - v[j] < m:
                m = W[i, j] - v[j]
        if m == np.inf:
            return -np.inf
        total += m
    return total


class ChunkedAssignment:
    """The Hungarian method on ``W`` (square; inf: no arc), resumable: ``run`` adds rows until all are
    assigned or its time is up; ``bound`` is the dual value of the potentials so far (module doc).
    It starts from the column minima (the dual of the reduced matrix), so even no row gives a bound."""

    def __init__(self, W: np.ndarray):
        self.W = W
        n = W.shape[0]
        self.n = n
        fin = np.isfinite(W)
        self.big = 1.0 + 4.0 * float(np.abs(W[fin]).sum()) if fin.any() else 1.0
        self.u = np.zeros(n + 1)
        self.vv = np.zeros(n + 1)
        colmin = np.where(fin, W, np.inf).min(axis=0) if n else np.zeros(0)
        self.vv[1:] = np.where(np.isfinite(colmin), colmin, 0.0)
        init_rows(W, self.big, self.u, self.vv)
        self.p = np.zeros(n + 1, dtype=np.int64)
        self.way = np.zeros(n + 1, dtype=np.int64)
        self.minv = np.empty(n + 1)
        self.used = np.zeros(n + 1, dtype=np.bool_)
        self.rows_done = 0

    @property
    def done(self) -> bool:
        return self.rows_done >= self.n

    def bound(self) -> float:
        """The dual value of the column potentials so far: a lower bound on every finite assignment."""
        return float(dual_value(self.W, self.vv[1:]))

    def run(self, rows: int) -> None:
        """Add the next ``rows`` rows (at most the ones left)."""
        i0 = self.rows_done + 1
        i1 = min(self.n, self.rows_done + max(0, rows)) + 1
        if i1 > i0:
            assign_rows(self.W, self.big, self.u, self.vv, self.p, self.way, self.minv, self.used, i0, i1)
            self.rows_done = i1 - 1
