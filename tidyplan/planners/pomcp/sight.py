"""What one step adds to the sight: per stand cell and move direction, the cells seen from the
neighbour but not from the cell (CSR over ``row * 8 + direction``).

The union of the sights along a path is the first cell's sight plus, per step, what the step
adds, so pomcp's simulation marks a macro's whole path sight (``path_k = 1``) at the cost of the
few cells each step adds (about ``2 radius + 1``) instead of a full sight per cell.
"""

from __future__ import annotations

import numba as nb
import numpy as np

#: The eight move directions (dx, dy), in one fixed order.
STEP_DX = np.array([1, 1, 0, -1, -1, -1, 0, 1], dtype=np.int64)
STEP_DY = np.array([0, 1, 1, 1, 0, -1, -1, -1], dtype=np.int64)


@nb.njit(cache=True, inline="always")
def step_dir(w, p, q):
    """Direction index of the move ``p -> q`` between adjacent cells."""
    dx = q % w - p % w
    dy = q // w - p // w
    for d in range(8):
        if STEP_DX[d] == dx and STEP_DY[d] == dy:
            return d
    return -1


@nb.njit(cache=True)
def step_gains(off, data, row_of, w, h):
    """(offsets int64[R*8+1], cells int32): sight(q) minus sight(p) for every sight-table row ``p``
    and each neighbour ``q`` with a row (empty where ``q`` has none). Rows are ascending cells."""
    R = len(off) - 1
    cells = np.empty(R, dtype=np.int64)
    for c in range(len(row_of)):
        if row_of[c] >= 0:
            cells[row_of[c]] = c
    doff = np.zeros(R * 8 + 1, dtype=np.int64)
    cap = max(16, len(data))
    out = np.empty(cap, dtype=np.int32)
    k = 0
    for r in range(R):
        p = cells[r]
        px = p % w
        py = p // w
        for d in range(8):
            x = px + STEP_DX[d]
            y = py + STEP_DY[d]
            if 0 <= x < w and 0 <= y < h and row_of[y * w + x] >= 0:
                rq = row_of[y * w + x]
                i = off[r]
                for j in range(off[rq], off[rq + 1]):
                    c = data[j]
                    while i < off[r + 1] and data[i] < c:
                        i += 1
                    if i < off[r + 1] and data[i] == c:
                        continue
                    if k >= len(out):
                        grown = np.empty(2 * len(out), dtype=np.int32)
                        grown[:k] = out[:k]
                        out = grown
                    out[k] = c
                    k += 1
            doff[r * 8 + d + 1] = k
    return doff, out[:k]


__all__ = ["STEP_DX", "STEP_DY", "step_dir", "step_gains"]
