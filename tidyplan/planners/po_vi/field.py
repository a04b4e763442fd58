"""The belief DP's quiet field as a numba kernel: Dijkstra through quiet cells on a tiny floor.

``BeliefDP.quiet_field`` runs once per DP state (most of the DP's time in pure Python). Floors
are at most 64 cells, so the kernel picks the next cell by a plain scan: least (distance, cell),
the order a heap of (distance, cell) pops, hence the same distances and parents as a heap.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def quiet_field_kernel(c, sight, unseen, hunting, b0, b1, b2, b3, adj_to, adj_len, adj_need, adj_n):
    """float64[C] distance (inf: not reached), int64[C] parent (-1), and the cells that first
    show an unseen candidate cell (ascending), each one's least cost and the quiet cell it is
    entered from. ``b0..b3``: cells of known objects on the floor, -1 for none (none is entered
    or cut across); ``hunting``: whether unseen objects remain (else no cell stops the field)."""
    C = adj_n.shape[0]
    dist = np.full(C, np.inf)
    parent = np.full(C, -1, np.int64)
    edge_d = np.full(C, np.inf)
    edge_q = np.full(C, -1, np.int64)
    done = np.zeros(C, np.bool_)
    block = np.zeros(C, np.bool_)
    for b in (b0, b1, b2, b3):
        if b >= 0:
            block[b] = True
    dist[c] = 0.0
    while True:
        u, d = -1, np.inf
        for v in range(C):
            if not done[v] and dist[v] < d:
                u, d = v, dist[v]
        if u < 0:
            break
        done[u] = True
        for j in range(adj_n[u]):
            v = adj_to[u, j]
            cut = False
            for k in range(3):
                n = adj_need[u, j, k]
                if n >= 0 and block[n]:
                    cut = True
            if cut:
                continue
            nd = d + adj_len[u, j]
            if hunting and (sight[v] & unseen) != 0:
                if nd < edge_d[v] - 1e-12:
                    edge_d[v] = nd
                    edge_q[v] = u
                continue
            if nd < dist[v] - 1e-12:
                dist[v] = nd
                parent[v] = u
    cells = np.flatnonzero(edge_d < np.inf)
    return dist, parent, cells, edge_d[cells], edge_q[cells]


def warm_quiet_field() -> None:
    """Compile or load ``quiet_field_kernel`` on a one-cell floor (the argument types of every
    real call): ``BeliefDP`` calls it first, so the warm-up reaches it even where the DP refuses
    its tiny floor."""
    one = np.zeros(1, np.int64)
    quiet_field_kernel(0, one, 0, True, -1, -1, -1, -1, np.full((1, 8), -1, np.int64), np.zeros((1, 8)),
                       np.full((1, 8, 3), -1, np.int64), one)
