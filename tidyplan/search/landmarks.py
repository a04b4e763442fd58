"""Landmark lower bounds of driving distance (ALT), for the exact evaluation's A* on large floors.

A landmark is a set of cells with its static distance field ``F`` (no object blocks). Moves are
symmetric, so ``|F(x) - F(y)|`` is at most the driving distance from ``x`` to ``y`` on the static
floor, and objects only add obstacles: for a leg to the ports ``P`` of an item,
``max(min_P F - F(x), F(x) - max_P F)`` bounds the leg from ``x`` below and changes by at most one
move's length per move, a consistent A* heuristic (``tidyplan.model.paths.dial``'s ``lm``, with
``paths.port_bound``). With the ports of a receptacle as a landmark the bound is the static length
of every leg to it; a few far cells (farthest-point selection) cover the legs to objects. The
octile bound knows no walls: behind a wall A* floods the wall's whole shadow, which is where the
legs of a large floor spent their cells.

What it does not fix: an exact leg settles *every* port of its item, and the landmark bound
cannot tell the ports of one item apart (they lie within ``reach`` of each other), so after the
first port A* still settles the near-shortest paths to the others. Quick legs (first port only)
gain the most.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from tidyplan.model.paths import dial, make_work, reset
from tidyplan.search.order_kernels import ports_of

#: Floors of at least this many cells get landmarks (below it the octile bound's A* is cheaper
#: than the fields: one whole-floor Dijkstra per landmark).
LANDMARK_CELLS = 40_000
#: Receptacles that get a landmark (the first ones), and far-cell landmarks beside them.
MAX_RECEPTACLE_LANDMARKS = 8
EXTRA_LANDMARKS = 4


def landmark_fields(static_free: np.ndarray, comp: np.ndarray, w: int, h: int, reach: int,
                    rec_cell: np.ndarray, use: bool = True) -> np.ndarray:
    """float64[C, L], C-contiguous: static distance fields (cells) from the ports of each receptacle
    (up to ``MAX_RECEPTACLE_LANDMARKS``), then from ``EXTRA_LANDMARKS`` cells of the start's component
    ``comp``, each the one farthest from the landmarks so far. Cells outside ``comp`` hold 0 (no leg
    from the component reaches them). ``use=False``: L = 0 (the same kernel, so warm-up on a tiny
    floor compiles it)."""
    rec = np.asarray(rec_cell, dtype=np.int64)[:MAX_RECEPTACLE_LANDMARKS]
    L = len(rec) + EXTRA_LANDMARKS if use else 0
    out = np.zeros((w * h, L))
    n = fill_landmarks(static_free, comp, np.int64(w), np.int64(h), np.int64(reach), rec, out)
    return out if n == L else np.ascontiguousarray(out[:, :n])


@nb.njit(cache=True)
def fill_landmarks(free, comp, w, h, reach, rec_cell, out):
    """``landmark_fields``'s work: fills columns of ``out`` (zeros), returns how many were filled
    (fewer than its width only when a receptacle cannot be reached or the component is one cell)."""
    C = w * h
    L = out.shape[1]
    if L == 0:
        return 0
    dist, settled, is_port, parent, lastb, touched, buckets = make_work(C)
    near = np.full(C, np.inf)  # distance to the nearest landmark so far
    ports = np.empty((2 * reach + 1) ** 2, dtype=np.int64)
    none = np.empty(0, dtype=np.int64)
    j = 0
    k = 0
    while j < L:
        if k < len(rec_cell):
            n_src = ports_of(free, comp, w, h, reach, rec_cell[k], ports)
            k += 1
            if n_src == 0:
                continue
            src = ports[:n_src].copy()
        else:
            far = -1
            best = 0.0
            for c in range(C):
                if comp[c] and near[c] > best:
                    best = near[c]
                    far = c
            if far < 0:
                break  # every cell of the component is a landmark already
            src = np.full(1, far, dtype=np.int64)
        nt = dial(free, w, h, src, np.zeros(len(src)), len(src), none, 0, np.empty(0), dist, settled, is_port,
                  parent, lastb, touched, buckets)
        for i in range(nt):
            c = touched[i]
            if comp[c]:
                out[c, j] = dist[c]
                near[c] = min(near[c], dist[c])
        reset(dist, settled, parent, lastb, touched, nt)
        j += 1
    return j
