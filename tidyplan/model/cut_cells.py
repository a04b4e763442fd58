"""Cut cells of a floor: cells whose removal disconnects the free floor (SPEC section 9).

A random fleet start is never drawn on one, so that no robot begins by parking in the only way
between two parts of the floor. Connectivity is by legal moves, which is 4-connectivity: a
diagonal move is legal only when both orthogonal cells beside it are enterable, so it never joins
cells that orthogonal moves do not. The test is local first (a short search around the cell
usually rejoins its neighbours) and falls back to labelling the whole floor (scipy.ndimage).
"""

from __future__ import annotations

from collections import deque

import numpy as np

#: Cells the local search may visit before the whole floor is labelled instead.
LOCAL_LIMIT = 256


def _neighbours(c: int, w: int, h: int):
    x, y = c % w, c // w
    if x > 0:
        yield c - 1
    if x < w - 1:
        yield c + 1
    if y > 0:
        yield c - w
    if y < h - 1:
        yield c + w


def is_cut_cell(floor: np.ndarray, w: int, h: int, cell: int) -> bool:
    """Whether removing ``cell`` from the enterable cells ``floor`` (bool[W*H], row order)
    disconnects two of its enterable neighbours (its articulation-point test)."""
    nbrs = [n for n in _neighbours(cell, w, h) if floor[n]]
    if len(nbrs) <= 1:
        return False
    targets = set(nbrs[1:])
    seen = {cell, nbrs[0]}
    queue = deque([nbrs[0]])
    while queue and targets and len(seen) <= LOCAL_LIMIT:
        v = queue.popleft()
        for n in _neighbours(v, w, h):
            if floor[n] and n not in seen:
                seen.add(n)
                targets.discard(n)
                queue.append(n)
    if not targets:
        return False
    if not queue:
        return True  # the first neighbour's side is closed off without the others
    from scipy.ndimage import label

    rest = floor.reshape(h, w).copy()
    rest[cell // w, cell % w] = False
    labels, _ = label(rest)
    flat = labels.ravel()
    return len({int(flat[n]) for n in nbrs}) > 1
