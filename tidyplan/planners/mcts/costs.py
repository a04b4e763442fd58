"""What ``mcts``'s steps would cost before it runs them: seconds (to keep a seconds budget) and bytes
(to refuse up front what would not fit in ``max_memory``).

The expensive steps (the static port model, an exact order evaluation, the exact model's job rows,
a layered refinement) are single jitted calls that cannot stop half-way, so the planner decides
*before* each one whether it fits in what is left of the budget. Their work is counted in settled
cells of a shortest-path search, and ``calibrate`` measures, on the budget's clock, what one settled
cell costs on this machine under its current load: Dijkstras on a window of the floor around the
start, at least ``MIN_CELLS`` settled cells in all. Estimates are deliberately on the high side (fields over the whole free floor, square
search areas); being wrong only means a step is skipped (``BudgetMeter.cut``) that would have fit.
"""

from __future__ import annotations

import math

import numpy as np

from tidyplan.model.paths import dijkstra

WINDOW = 128          # side of the calibration window (cells)
MIN_CELLS = 16_384    # cells the calibration settles at least (about a millisecond)
SAFETY = 1.5          # estimates are multiplied by this
FIELD_BYTES = 48      # bytes per cell of one search's work arrays (dist, parent, marks, queue)


def calibrate(world, clock, target_s: float = 0.0) -> float:
    """Seconds per settled cell of a Dijkstra here and now, measured on ``clock`` (at least 1 ns).

    Runs at least ``MIN_CELLS`` cells, then goes on until ``target_s`` seconds have passed (the
    planner asks for 1% of its budget), so that on a loaded machine the measurement spans several
    scheduler time slices and gives the average slowdown, not a lucky or an unlucky millisecond."""
    w, h = world.width, world.height
    sx, sy = world.xy(world.start)
    x0, y0 = max(0, min(sx - WINDOW // 2, w - WINDOW)), max(0, min(sy - WINDOW // 2, h - WINDOW))
    x1, y1 = min(w, x0 + WINDOW), min(h, y0 + WINDOW)
    free = world.static_free.reshape(h, w)[y0:y1, x0:x1].ravel().copy()
    ww, hh = x1 - x0, y1 - y0
    free[(sy - y0) * ww + (sx - x0)] = True
    dist = np.empty(ww * hh)
    parent = np.empty(ww * hh, dtype=np.int64)
    src = np.array([(sy - y0) * ww + (sx - x0)], dtype=np.int64)
    settled = 0
    t0 = clock()
    while True:
        goal = settled + MIN_CELLS  # a round: repeated on small floors until it covers MIN_CELLS cells
        while settled < goal:
            settled += max(int(dijkstra(free, np.int64(ww), np.int64(hh), src, np.zeros(1), dist, parent)), 1)
        elapsed = clock() - t0
        if elapsed >= target_s or settled >= 1000 * MIN_CELLS:
            break
    return max(elapsed / max(settled, 1), 1e-9)


def free_cells(world) -> int:
    """Statically free cells (an upper bound of what a full field settles)."""
    return int(np.count_nonzero(world.static_free))


def max_ports(world) -> int:
    """Upper bound of the ports of one item: the cells within ``reach`` of it, clipped to the grid."""
    side = 2 * int(world.reach) + 1
    return max(1, min(side, world.width) * min(side, world.height) - 1)


def box_cells(world, d: float) -> float:
    """Cells of a search that settles everything within octile distance ``d`` (a square, clipped)."""
    side = 2.0 * (d + world.reach) + 1.0
    return min(float(world.n_cells), min(side, world.width) * min(side, world.height))


def port_model_cells(world, k_near: int) -> float:
    """Settled cells of building the static port model (``tidyplan.search.port_model``): a full field
    from the start and from every receptacle port, and per object port a field stopped once the
    ports of its ``k_near`` nearest objects are settled."""
    n, m = world.n_objects, len(world.rec_cell)
    P = max_ports(world)
    full = (1 + m * P) * free_cells(world)
    if n < 2:
        return float(full)
    xy = np.stack([world.obj_cell % world.width, world.obj_cell // world.width], axis=1).astype(np.float64)
    k = min(k_near, n - 1)
    stopped = 0.0
    for i in range(n):  # octile distance to the k-th nearest object
        d = np.abs(xy - xy[i])
        lo = d.min(axis=1)
        oct_ = d.max(axis=1) + (math.sqrt(2.0) - 1.0) * lo
        dk = float(np.partition(oct_, k)[k])
        stopped += P * box_cells(world, dk)
    return float(full + stopped)


def legs_cells(world, legs: np.ndarray) -> float:
    """Settled cells of stopped legs of the given lengths (an exact evaluation of an order)."""
    return float(sum(box_cells(world, float(d)) for d in legs))


def fields_cells(world, fields: int) -> float:
    """Settled cells of ``fields`` full distance fields."""
    return float(fields) * free_cells(world)


# ----------------------------------------------------------------------------- memory
def fallback_bytes(world) -> int:
    """The fallback plan and the exact evaluation: per-cell search arrays, a few of them."""
    return 3 * FIELD_BYTES * world.n_cells


def static_bytes(world, width: int, min_nodes: int = 1024) -> int:
    """The static port model (SO, RO, OO with the port dimension) and a minimal search tree."""
    n, m = world.n_objects, len(world.rec_cell)
    P = max_ports(world)
    model = 8 * (n * P + m * n * P * P + n * n * P * P)
    return int(model + min_nodes * node_bytes(width, P) + fallback_bytes(world) + evaluator_bytes(world))


def evaluator_bytes(world) -> int:
    """The exact order evaluation (``tidyplan.search.order_kernels.chain``, recording for the backtrack):
    its port buffers are sized by the whole reach box, ``(2 reach + 1)**2``, not clipped to the grid."""
    box = (2 * int(world.reach) + 1) ** 2
    legs = 2 * world.n_objects + 1
    return int(8 * box * (6 + 2 * legs) + 16 * world.n_cells)


def node_bytes(width: int, P: int) -> int:
    """Bytes per node of the static model's tree (``porttree.port_tree``)."""
    return 8 * 8 + 8 * width + 8 * P


def exact_bytes(world, primitive: bool, slots: int = 256) -> tuple[int, int]:
    """(bytes up front, bytes per done-mask slot) of the exact model's job tables."""
    n = world.n_objects
    if primitive:
        K = world.n_cells
    else:
        K = min(world.n_cells, 1 + (n + len(world.rec_cell)) * (max_ports(world) + 1))
    per_slot = n * (K * 12 + (K * 12 if primitive else 0) + 1)
    masks = 1 << n
    up_front = 8 * masks + min(slots, masks) * per_slot + fallback_bytes(world)
    return int(up_front), int(per_slot)
