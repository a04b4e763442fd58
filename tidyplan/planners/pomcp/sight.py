"""What one step adds to the sight: per stand cell and move direction, the cells seen from the
neighbour but not from the cell (CSR over ``row * 8 + move code``).

The union of the sights along a path is the first cell's sight plus, per step, what the step
adds, so pomcp's simulation marks a macro's whole path sight (``path_k = 1``) at the cost of the
few cells each step adds (about ``2 radius + 1``) instead of a full sight per cell.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from tidyplan.model.paths import DX, DY

#: Move code (``tidyplan.model.paths.DX/DY``) of the step (dx, dy), at ``(dy + 1) * 3 + dx + 1`` (-1: none).
DIR_OF = np.full(9, -1, dtype=np.int64)
for _d in range(8):
    DIR_OF[(DY[_d] + 1) * 3 + DX[_d] + 1] = _d


@nb.njit(cache=True, inline="always")
def step_dir(w, p, q):
    """Move code of the step ``p -> q`` between adjacent cells."""
    return DIR_OF[(q // w - p // w + 1) * 3 + q % w - p % w + 1]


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
            x = px + DX[d]
            y = py + DY[d]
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


__all__ = ["DIR_OF", "step_dir", "step_gains"]
