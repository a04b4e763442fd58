"""Ports: the cells from which an item can be handled, on the static floor (the one definition).

A *port* of an item (object or receptacle) is a cell within Chebyshev ``reach`` of it that is
statically free (walls, furniture and receptacles block; objects do not) and is not the item's own
cell. A job can only start or end on a port, so every bound and the exact DP work over ports:
the static port model (``static``), rtdp's cost-to-go tables (``cost_to_go``) and the ordering
DP (``tidyplan.search.heldkarp``). ``comp`` (the start's static component) drops ports the robot
can never stand on; rtdp keeps them (their distances are simply infinite).
"""

from __future__ import annotations

from typing import Optional

import numpy as np


def item_ports(world, cell: int, comp: Optional[np.ndarray] = None) -> list[int]:
    """Static ports of the item on ``cell``, ascending (y, then x), within ``comp`` when given."""
    w, h, r = world.width, world.height, world.reach
    tx, ty = world.xy(int(cell))
    free = world.static_free
    out = []
    for y in range(max(0, ty - r), min(h - 1, ty + r) + 1):
        for x in range(max(0, tx - r), min(w - 1, tx + r) + 1):
            c = y * w + x
            if c != cell and free[c] and (comp is None or comp[c]):
                out.append(c)
    return out


def port_sets(world, comp: Optional[np.ndarray] = None) -> tuple[list[list[int]], list[list[int]]]:
    """(ports of each object, ports of each receptacle)."""
    return ([item_ports(world, int(c), comp) for c in world.obj_cell],
            [item_ports(world, int(c), comp) for c in world.rec_cell])
