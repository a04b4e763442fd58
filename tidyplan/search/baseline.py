"""The SPEC baseline (section 6), from any floor state: TidyBot's nearest-object strategy.

With the gripper empty, go to the object with the shortest collision-free travel time (ties: lowest
index), at the reaching cell with the least travel time (ties: smallest x, then y); pick it; a place
object is then carried to its receptacle's nearest reaching cell. Objects that cannot be reached
now (or whose receptacle cannot be reached once lifted) are skipped until they can.

The ``greedy`` planner is this from the initial state; ``rtdp`` finishes a looping policy with it
from the state where the loop starts (so rtdp needs no other planner).
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from tidyplan.errors import TidyplanError
from tidyplan.model.wavefront import pad
from tidyplan.search.baseline_kernels import STUCK, baseline_kernel

#: Memory for the receptacles' static lengths (4 bytes a cell each), which start each leg's search
#: near its true length: 64 MiB holds 16 receptacles on a 1000x1000 floor, and one is always kept.
LOWER_BYTES = 64 * 2**20
#: Most memory for the robot's kept searches (16 bytes a cell each: distances, parents, reached
#: cells, allocated as used), one per receptacle reaching cell the robot last searched from after
#: a place (least recently used dropped): 768 MiB keeps 12 on a 2000x2000 floor (the benchmark's
#: floor there uses about 20; on 1000x1000 18, 288 MiB).
KEEP_BYTES = 768 * 2**20
#: At most this many kept searches (a floor has this few reaching cells of receptacles in use).
MAX_KEEP = 32


def baseline_actions(mdp, on_floor: Optional[np.ndarray] = None, cell: Optional[int] = None,
                     who: str = "greedy", counts: Optional[dict] = None) -> tuple[list[int], list[int]]:
    """(actions, order of the objects picked) of the baseline from robot cell ``cell`` (default the
    start) with the objects of ``on_floor`` (default all) still to do and the gripper empty.
    Raises ``TidyplanError`` (prefixed ``who``) when an object left can never be reached.

    Each decision searches only as far as it must (``baseline_kernels``), with the same
    decisions and paths as one full distance field per decision. ``counts``, when given, gets
    ``resumed``: how many of the robot's searches resumed a kept one."""
    world = mdp.world
    on_floor = np.ones(world.n_objects, dtype=np.bool_) if on_floor is None else np.array(on_floor, dtype=np.bool_)
    cell = world.start if cell is None else int(cell)
    w, h = world.width, world.height
    actions, na, order, no, status, resumed = baseline_kernel(
        pad(world.enterable(on_floor), w, h), pad(world.static_free, w, h), np.int64(w), np.int64(h),
        np.int64(world.reach), float(world.s_per_cell), world.obj_cell, world.obj_toss, world.obj_rec,
        world.rec_cell, on_floor, np.int64(cell), np.int64(max(1, LOWER_BYTES // (4 * (w + 2) * (h + 2)))),
        np.int64(min(MAX_KEEP, KEEP_BYTES // (16 * (w + 2) * (h + 2)))))
    if counts is not None:
        counts["resumed"] = counts.get("resumed", 0) + int(resumed)
    if status == STUCK:
        raise TidyplanError(f"{who}: no object can be reached; the scenario is infeasible")
    return actions[:na].tolist(), order[:no].tolist()
