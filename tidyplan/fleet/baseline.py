"""The fleet baseline (SPEC 9's ``greedy`` for fleets: TidyBot's rule, per robot).

Whenever a robot is idle (the lowest index first at equal times) it claims the unclaimed object on
the floor that it reaches soonest, by SPEC 6's tie rules (travel seconds rounded to 1e-9, then the
lowest object index; the reaching cell with the least travel, then smallest x, then y; a place
object only when its receptacle can be reached once it is lifted), and goes to pick it. While its
basket has a free slot it keeps claiming; when it is full, or nothing it can reach is left to
claim, it delivers everything it carries, nearest receptacle first (at each receptacle every
carried object of it, lowest index first), and is then idle with an empty basket. A robot with nothing to do waits for the next
instant another robot's pick ends or decides again (the floor may open), and stops when nothing
is left to claim (a wait that nothing follows is dropped).

"Current obstacles" are the objects still on the floor at the decision's instant (an object
leaves it when the pick that lifts it ends); they only ever leave, so a leg planned around them
stays legal. Each leg is the single-robot shortest drive (``tidyplan.model.legs.plan_leg``, one
full distance field per decision, the same fields and paths as tests/reference_greedy.py), so a
fleet of one robot with capacity 1 makes section 6's decisions, action for action.

Collisions: under ``collisions: ignore`` robots pass through each other. Under ``avoid`` legs
must wait around the cells earlier legs reserve (SIPP), which is not built yet: a fleet of two or
more robots under ``avoid`` is refused (``PlannerRefusedError``); one robot has no one to avoid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from tidyplan.errors import PlannerRefusedError, TidyplanError
from tidyplan.fleet.plan import FleetPlan, Place, Wait
from tidyplan.fleet.world import FleetWorld
from tidyplan.model.actions import pick
from tidyplan.model.legs import plan_leg
from tidyplan.model.paths import FieldCache, nearest_reach_cells


@dataclass
class _Fields:
    """What ``plan_leg`` needs of an MDP: a robot's view of the floor and the shared fields."""

    world: object
    fields: FieldCache


def _key(t: float) -> int:
    return round(t * 1e9)


class _Robot:
    def __init__(self, r: int, fw: FleetWorld, fields: FieldCache):
        self.r = r
        self.view = _Fields(fw.robot_world(r), fields)
        self.s = float(fw.s_per_cell[r])
        self.capacity = int(fw.capacity[r])
        self.cell = int(fw.starts[r])
        self.t = 0.0
        self.carried: list[int] = []
        self.actions: list = []
        self.stopped = False
        self.delivering = False  # once it starts delivering, it delivers everything it carries


def fleet_baseline(fw: FleetWorld, who: str = "greedy") -> FleetPlan:
    """SPEC 9's fleet baseline on ``fw``: one action list per robot (judge it with
    ``tidyplan.fleet.judge``). Raises ``PlannerRefusedError`` for two or more robots under
    ``collisions: avoid`` (the path layer is not built yet) and ``TidyplanError`` when objects are
    left that no robot can ever reach."""
    if fw.n_robots > 1 and fw.collisions == "avoid":
        raise PlannerRefusedError(f"{who}: collisions: avoid with {fw.n_robots} robots needs legs that wait around "
                                  f"each other's reservations, which is not built yet; use collisions: ignore")
    world = fw.world
    n = fw.n_objects
    fields = FieldCache(world)
    robots = [_Robot(r, fw, fields) for r in range(fw.n_robots)]
    lifted_at = np.full(n, math.inf)  # when the pick that lifts an object ends
    claimed = np.zeros(n, dtype=bool)
    done = 0
    while True:
        active = [rb for rb in robots if not rb.stopped]
        if not active or (done == n and not any(rb.carried for rb in robots)):
            break
        rb = min(active, key=lambda b: (_key(b.t), b.r))
        now = _key(rb.t)
        on_floor = np.array([not (math.isfinite(t) and _key(t) <= now) for t in lifted_at], dtype=bool)
        if (not rb.delivering and len(rb.carried) < rb.capacity
                and _claim(rb, fw, on_floor & ~claimed, on_floor, claimed, lifted_at)):
            i = rb.actions[-1] - 9
            done += bool(world.obj_toss[i])
            continue
        if rb.carried:
            rb.delivering = True
            done += _deliver(rb, fw, on_floor)
            rb.delivering = bool(rb.carried)
            continue
        if not (on_floor & ~claimed).any():
            rb.stopped = True  # nothing left to claim: this robot's part is done
            continue
        # the next instant the floor may open: a pick ending, or another robot's next decision
        later = [t for t in lifted_at if math.isfinite(t) and _key(t) > now]
        later += [b.t for b in active if _key(b.t) > now]
        if not later:
            raise TidyplanError(f"{who}: no robot can reach the objects left; the scenario is infeasible")
        nxt = min(later)
        rb.actions.append(Wait(nxt - rb.t))
        rb.t = nxt
    for rb in robots:  # a wait that nothing follows only delays the robot's finish (t_sum)
        while rb.actions and isinstance(rb.actions[-1], Wait):
            rb.actions.pop()
    return FleetPlan(tuple(tuple(rb.actions) for rb in robots))


def _claim(rb: _Robot, fw: FleetWorld, claimable: np.ndarray, on_floor: np.ndarray, claimed: np.ndarray,
           lifted_at: np.ndarray) -> bool:
    """Claim, reach and pick the nearest claimable object by SPEC 6's rules; False if none."""
    world = rb.view.world
    cand = np.flatnonzero(claimable)
    if not len(cand):
        return False
    dist, _ = rb.view.fields.get(on_floor, [rb.cell])
    ent = world.enterable(on_floor)
    ds, rcs = nearest_reach_cells(dist, ent, world.obj_cell[cand], world.width, world.height, world.reach, rb.s)
    keys = np.round(ds * rb.s, 9)
    for j in np.argsort(keys, kind="stable"):  # ascending time, ties by lowest index
        i, rc = int(cand[j]), int(rcs[j])
        if rc < 0:
            return False  # this and all later ones cannot be reached now
        if not world.obj_toss[i]:
            lifted = on_floor.copy()
            lifted[i] = False
            if plan_leg(rb.view, lifted, rc, int(world.rec_cell[world.obj_rec[i]])) is None:
                continue  # its receptacle is out of reach even once it is lifted: skip for now
        leg = plan_leg(rb.view, on_floor, rb.cell, int(world.obj_cell[i]))
        rb.actions += leg.moves
        rb.actions.append(pick(i))
        claimed[i] = True
        rb.t += _leg_seconds(leg.moves, rb.s)
        rb.t += world.t_toss if world.obj_toss[i] else world.t_pick
        lifted_at[i] = rb.t
        rb.cell = leg.end
        if not world.obj_toss[i]:
            rb.carried.append(i)
        return True
    return False


def _deliver(rb: _Robot, fw: FleetWorld, on_floor: np.ndarray) -> int:
    """Drive to the nearest receptacle of a carried object and place every carried object of it;
    returns how many were placed."""
    world = rb.view.world
    recs = sorted({int(world.obj_rec[i]) for i in rb.carried})
    dist, _ = rb.view.fields.get(on_floor, [rb.cell])
    ent = world.enterable(on_floor)
    ds, rcs = nearest_reach_cells(dist, ent, world.rec_cell[np.array(recs, dtype=np.int64)], world.width,
                                  world.height, world.reach, rb.s)
    keys = np.round(ds * rb.s, 9)
    j = int(np.argsort(keys, kind="stable")[0])
    if rcs[j] < 0:
        raise TidyplanError(f"greedy: robot {rb.r} carries objects whose receptacles it cannot reach")
    leg = plan_leg(rb.view, on_floor, rb.cell, int(world.rec_cell[recs[j]]))
    rb.actions += leg.moves
    rb.t += _leg_seconds(leg.moves, rb.s)
    rb.cell = leg.end
    here = sorted(i for i in rb.carried if int(world.obj_rec[i]) == recs[j])
    for i in here:
        rb.actions.append(Place(i) if rb.capacity > 1 else 8)
        rb.t += world.t_pick
        rb.carried.remove(i)
    return len(here)


def _leg_seconds(moves, s: float) -> float:
    diag = sum(m % 2 for m in moves)
    return s * ((len(moves) - diag) + diag * math.sqrt(2.0))
