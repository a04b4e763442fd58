"""Legs: drive from a cell to the best cell that reaches a target, under the current floor.

A leg is what a job-level planner strings together (go to object, pick; go to receptacle, place).
The distance fields come from the MDP's cache, keyed by which objects lie on the floor.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from tidyplan.model.paths import moves_along, nearest_reach_cell, path_to


@dataclass(frozen=True)
class Leg:
    """A shortest drive: its length in cells, the end cell, and the move codes."""

    cells: float
    end: int
    moves: list[int]


def plan_leg(mdp, on_floor: np.ndarray, start: int, target_cell: int) -> Optional[Leg]:
    """Shortest drive from ``start`` to the cell reaching ``target_cell`` with least travel
    (ties: smallest x, then y), with the objects in ``on_floor`` blocking; None if unreachable."""
    world = mdp.world
    dist, parent = mdp.fields.get(on_floor, [start])
    d, end = nearest_reach_cell(world, dist, int(target_cell), world.enterable(on_floor))
    if end is None:
        return None
    return Leg(d, end, moves_along(path_to(parent, end), world.width))
