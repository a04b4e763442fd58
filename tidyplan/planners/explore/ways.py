"""How many ways an unseen object cannot all block: vertex-disjoint paths through risky cells.

A place object, once lifted, can only be put down at its receptacle; if objects seen after the
lift close every way there, the episode is stranded (``StrandedError``). ``disjoint_ways`` counts
the ways from a cell to a set of sink cells that share no *risky* cell (one an unseen object may
lie on; other cells may be shared), up to ``need``: with ``u`` objects unseen, ``u + 1`` such ways
mean no layout of them can close all (each object closes at most one). A unit-capacity vertex
max-flow (risky cells capacity 1, the rest unbounded), augmenting paths by breadth-first search.
Ways are 4-connected: a diagonal move is legal only when both cells it cuts past are free, so
objects close every legal way exactly when they close every 4-connected one.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def disjoint_ways(free, risky, w, h, src, sink, need):
    """Up to ``need``: ways from cell ``src`` to a cell with ``sink`` set, over cells with
    ``free`` set, no two through the same ``risky`` cell (see the module docstring)."""
    if sink[src]:
        return need
    C = w * h
    fin = np.zeros(C, np.int64)  # flow through a cell (its in -> out edge)
    fmv = np.zeros(4 * C, np.int64)  # flow on the move from a cell in direction d (W, E, S, N)
    prev = np.empty(2 * C, np.int64)  # node 2c: into cell c, 2c + 1: out of it
    kind = np.empty(2 * C, np.int64)  # 0: through, 1: back through, 2 + d: move d, 6 + d: move d undone
    queue = np.empty(2 * C, np.int64)
    step = np.array([-1, 1, -w, w], dtype=np.int64)
    flow = 0
    while flow < need:
        prev[:] = -2
        head, tail = 0, 1
        queue[0] = 2 * src + 1
        prev[2 * src + 1] = -1
        end = -1
        while head < tail and end < 0:
            n = queue[head]
            head += 1
            c = n >> 1
            if n & 1 == 0:  # into c: through it (capacity 1 where risky), or undo a move into c
                if (not risky[c] or fin[c] < 1) and prev[n + 1] == -2:
                    prev[n + 1] = n
                    kind[n + 1] = 0
                    queue[tail] = n + 1
                    tail += 1
                    if sink[c]:
                        end = n + 1
                        break
                for d in range(4):
                    p = c - step[d]  # the move p -> c in direction d
                    if p < 0 or p >= C or (d < 2 and p // w != c // w):
                        continue
                    if fmv[4 * p + d] > 0 and prev[2 * p + 1] == -2:
                        prev[2 * p + 1] = n
                        kind[2 * p + 1] = 6 + d
                        queue[tail] = 2 * p + 1
                        tail += 1
            else:  # out of c: a move to a free neighbour, or back through c
                for d in range(4):
                    q = c + step[d]
                    if q < 0 or q >= C or (d < 2 and q // w != c // w) or not free[q]:
                        continue
                    if prev[2 * q] == -2:
                        prev[2 * q] = n
                        kind[2 * q] = 2 + d
                        queue[tail] = 2 * q
                        tail += 1
                if fin[c] > 0 and prev[n - 1] == -2:
                    prev[n - 1] = n
                    kind[n - 1] = 1
                    queue[tail] = n - 1
                    tail += 1
        if end < 0:
            return flow
        n = end
        while prev[n] >= 0:
            k = kind[n]
            a = prev[n]
            if k == 0:
                fin[n >> 1] += 1
            elif k == 1:
                fin[n >> 1] -= 1
            elif k < 6:
                fmv[4 * (a >> 1) + k - 2] += 1
            else:
                fmv[4 * (n >> 1) + k - 6] -= 1
            n = a
        flow += 1
    return flow


def ways_between(free: np.ndarray, risky: np.ndarray, w: int, h: int, src: int, sinks: np.ndarray, need: int) -> int:
    """Up to ``need``: ways from ``src`` to the cells ``sinks`` sharing no risky cell
    (``disjoint_ways``; ``need`` 0 or less: 0)."""
    if need <= 0:
        return 0
    sink = np.zeros(w * h, dtype=np.bool_)
    sink[np.asarray(sinks, dtype=np.int64)] = True
    return int(disjoint_ways(free, risky, np.int64(w), np.int64(h), np.int64(src), sink, np.int64(need)))


__all__ = ["disjoint_ways", "ways_between"]
