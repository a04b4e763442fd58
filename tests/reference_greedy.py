"""The SPEC baseline as it was before it searched partially: one full distance field per decision.

A slow reference for ``tidyplan.search.baseline`` (tests/test_greedy_exact.py): the same loop,
with every field a whole-floor run of ``paths.dial`` (``distance_field``) and every path read off
that field's parents, so the new baseline must give the very same actions (moves included).
"""

import numpy as np

from tidyplan.errors import TidyplanError
from tidyplan.model.actions import PLACE, pick
from tidyplan.model.paths import distance_field, moves_along, nearest_reach_cell, nearest_reach_cells, path_to


def _leg(world, fields, on_floor, start, target_cell):
    """(cells, end, moves) of the shortest drive to the best cell reaching ``target_cell``, or None."""
    key = (on_floor.tobytes(), int(start))
    if key not in fields:
        fields[key] = distance_field(world.enterable(on_floor), world.width, world.height, [start])
    dist, parent = fields[key]
    d, end = nearest_reach_cell(world, dist, int(target_cell), world.enterable(on_floor))
    if end is None:
        return None
    return d, end, moves_along(path_to(parent, end), world.width)


def reference_baseline(world, on_floor=None, cell=None, who="greedy", log=None):
    """(actions, order) of the full-field baseline from ``cell`` with ``on_floor`` left. When
    ``log`` (a Counter) is given it counts the decisions where the nearest objects tied
    ("tie") and the place objects skipped for an unreachable receptacle ("skip")."""
    on_floor = np.ones(world.n_objects, dtype=np.bool_) if on_floor is None else np.array(on_floor, dtype=np.bool_)
    cell = world.start if cell is None else int(cell)
    fields = {}
    actions, order = [], []
    while on_floor.any():
        key = (on_floor.tobytes(), int(cell))
        if key not in fields:
            fields[key] = distance_field(world.enterable(on_floor), world.width, world.height, [cell])
        dist = fields[key][0]
        ent = world.enterable(on_floor)
        floor = np.flatnonzero(on_floor)
        ds, rcs = nearest_reach_cells(dist, ent, world.obj_cell[floor], world.width, world.height, world.reach,
                                      world.s_per_cell)
        keys = np.round(ds * world.s_per_cell, 9)
        if log is not None and len(keys) > 1 and np.isfinite(keys.min()) and (keys == keys.min()).sum() > 1:
            log["tie"] += 1
        best = None
        for j in np.argsort(keys, kind="stable"):
            i, rc = int(floor[j]), int(rcs[j])
            if rc < 0:
                break
            if not world.obj_toss[i]:
                lifted = on_floor.copy()
                lifted[i] = False
                if _leg(world, fields, lifted, rc, int(world.rec_cell[world.obj_rec[i]])) is None:
                    if log is not None:
                        log["skip"] += 1
                    continue
            best = i
            break
        if best is None:
            raise TidyplanError(f"{who}: no object can be reached; the scenario is infeasible")
        _, end, moves = _leg(world, fields, on_floor, cell, int(world.obj_cell[best]))
        actions += moves
        actions.append(pick(best))
        on_floor[best] = False
        cell = end
        order.append(best)
        if not world.obj_toss[best]:
            _, end, moves = _leg(world, fields, on_floor, cell, int(world.rec_cell[world.obj_rec[best]]))
            actions += moves
            actions.append(PLACE)
            cell = end
    return actions, order
