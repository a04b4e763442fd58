"""The SPEC baseline as it was before it searched partially: one full distance field per decision.

A slow reference for ``tidyplan.search.baseline`` (tests/test_greedy_exact.py, and the "old"
column of benchmarks/bench_scale.py): the loop of ``baseline_actions`` as of commit b6c6d44,
verbatim but for the ``log`` counts. Every field is a whole-floor run of ``paths.dial`` (through
the MDP's field cache) and every path is read off that field's parents, so the new baseline must
give the very same actions, moves included.
"""

import numpy as np

from tidyplan.errors import TidyplanError
from tidyplan.model.actions import PLACE, pick
from tidyplan.model.legs import plan_leg
from tidyplan.model.paths import nearest_reach_cells


def reference_baseline(mdp, on_floor=None, cell=None, who="greedy", log=None):
    """(actions, order) of the full-field baseline from ``cell`` with ``on_floor`` left. When
    ``log`` (a Counter) is given it counts the decisions where the nearest objects tied
    ("tie") and the place objects skipped for an unreachable receptacle ("skip")."""
    world = mdp.world
    on_floor = np.ones(world.n_objects, dtype=np.bool_) if on_floor is None else np.array(on_floor, dtype=np.bool_)
    cell = world.start if cell is None else int(cell)
    actions: list[int] = []
    order: list[int] = []
    while on_floor.any():
        dist, _ = mdp.fields.get(on_floor, [cell])
        ent = world.enterable(on_floor)
        floor = np.flatnonzero(on_floor)
        ds, rcs = nearest_reach_cells(dist, ent, world.obj_cell[floor], world.width, world.height, world.reach,
                                      world.s_per_cell)
        keys = np.round(ds * world.s_per_cell, 9)
        if log is not None and len(keys) > 1 and np.isfinite(keys.min()) and (keys == keys.min()).sum() > 1:
            log["tie"] += 1
        best = None
        for j in np.argsort(keys, kind="stable"):  # ascending time, ties by lowest index
            i, rc = int(floor[j]), int(rcs[j])
            if rc < 0:
                break  # this and all later ones are unreachable now
            if not world.obj_toss[i]:
                lifted = on_floor.copy()
                lifted[i] = False
                if plan_leg(mdp, lifted, rc, int(world.rec_cell[world.obj_rec[i]])) is None:
                    if log is not None:
                        log["skip"] += 1
                    continue  # its receptacle is out of reach even once it is lifted: skip for now
            best = i
            break
        if best is None:
            raise TidyplanError(f"{who}: no object can be reached; the scenario is infeasible")
        leg = plan_leg(mdp, on_floor, cell, int(world.obj_cell[best]))
        actions += leg.moves
        actions.append(pick(best))
        on_floor[best] = False
        cell = leg.end
        order.append(best)
        if not world.obj_toss[best]:
            leg = plan_leg(mdp, on_floor, cell, int(world.rec_cell[world.obj_rec[best]]))
            actions += leg.moves
            actions.append(PLACE)
            cell = leg.end
    return actions, order
