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

Collisions: under ``collisions: ignore`` robots pass through each other. Under ``avoid`` (two or
more robots) each leg is the earliest arrival around the other robots' plans so far, waiting
where needed (``tidyplan.fleet.sipp``); a robot's plan so far ends with it parked on its last
cell, so later legs go around it. A robot that cannot act at its instant lets the others deciding
at that instant go first. Where a robot would wait for good (robots parked in its only way, or
robots waiting on each other), ``tidyplan.fleet.repair`` repairs: the parked robots in its way
drive to a wait spot off it, and failing that the plan is made again with the robots re-ranked.
Only what neither repairs is a deadlock, refused (``Deadlock``, a ``PlannerRefusedError``) rather
than returned as a plan the judge rejects.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from tidyplan.errors import TidyplanError
from tidyplan.fleet.judge import clock_after, schedule
from tidyplan.fleet.plan import FleetPlan, Place, Wait
from tidyplan.fleet.repair import Deadlock, path_cells, wait_spot_leg, with_reprioritisation
from tidyplan.fleet.clock import RobotClock
from tidyplan.fleet.sipp import FOREVER, earliest_leg, key as ns
from tidyplan.fleet.world import FleetWorld
from tidyplan.model.actions import pick
from tidyplan.model.legs import plan_leg
from tidyplan.model.paths import FieldCache, nearest_reach_cells


@dataclass
class _Fields:
    """What ``plan_leg`` needs of an MDP: a robot's view of the floor and the shared fields."""

    world: object
    fields: FieldCache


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
        self.others: Optional[list] = None  # every robot, when legs must go around the others
        self.blocked = False  # could not act at its instant; waits for another robot deciding then
        self.queue: Optional[list] = None  # with ``orders``: the objects still to pick, in order
        self.trip_ends: set = set()  # with ``orders``: deliver once this many of its objects are picked
        self.picked = 0
        self.script: Optional[list] = None  # with ``Run(scripts=...)``: its jobs still to do, in order
        self.finish = 0.0  # when its last action that is not a wait ends
        self.timed: Optional[_Timed] = None  # its actions as last scheduled (``_timed``)


def fleet_baseline(fw: FleetWorld, who: str = "greedy", orders: Optional[Sequence[Sequence[Sequence[int]]]] = None,
                   ranking: Optional[Sequence[int]] = None) -> FleetPlan:
    """SPEC 9's fleet baseline on ``fw``: one action list per robot (judge it with
    ``tidyplan.fleet.judge``). Under ``collisions: avoid`` a robot that would wait for good is
    repaired (``tidyplan.fleet.repair``: parked robots make way, then the robots are re-ranked);
    raises ``Deadlock`` (a ``PlannerRefusedError``) when neither repairs it, and ``TidyplanError``
    when objects are left that no robot can ever reach.

    ``orders`` (the fleet ``ordering`` planner's hook): per robot its trips, each a list of object
    indices (at most its capacity); the robot then claims only the next object of its own list,
    delivers after each trip (nearest receptacle first), and waits while its next object is out of
    reach; legs, waits and collisions are the baseline's. ``ranking``: the robots in the order they
    decide at equal instants (default: by index, SPEC 9's rule), with no re-ranking."""
    if ranking is not None:
        return _plan(fw, who, orders, tuple(ranking))
    if fw.n_robots > 1 and fw.collisions == "avoid":
        return with_reprioritisation(lambda rank: _plan(fw, who, orders, rank), fw.n_robots)
    return _plan(fw, who, orders, None)


def _plan(fw: FleetWorld, who: str, orders, ranking: Optional[tuple]) -> FleetPlan:
    """The baseline's plan with the robots deciding at equal instants in ``ranking`` order."""
    run = Run(fw, who, orders=orders, ranking=ranking)
    run.advance()
    return run.plan()


class Run:
    """One execution of the baseline, step by step: the robots' state, the objects on the floor and
    the claims. ``scripts`` (per robot a list of steps: ``i >= 0`` picks object ``i``, ``-1 - m``
    places every carried object of receptacle ``m``) replaces the claiming rule by the given jobs;
    with ``open_ended`` a robot whose script is used up is a decision: ``advance`` returns its
    index, the caller appends a step (``add``) or stops it (``stop``), ``clone`` copies the state
    for another choice (the exact reference's tree, ``tidyplan.fleet.exact``)."""

    def __init__(self, fw: FleetWorld, who: str = "greedy", orders=None, ranking: Optional[tuple] = None,
                 scripts: Optional[Sequence[Sequence[int]]] = None, open_ended: bool = False):
        self.fw, self.who = fw, who
        n = fw.n_objects
        fields = FieldCache(fw.world)
        self.robots = [_Robot(r, fw, fields) for r in range(fw.n_robots)]
        self.avoid = fw.n_robots > 1 and fw.collisions == "avoid"
        for rb in self.robots:
            rb.others = self.robots if self.avoid else None
        if orders is not None:
            _assign(self.robots, orders, n)
        if scripts is not None or open_ended:
            for rb in self.robots:
                rb.script = list(scripts[rb.r]) if scripts is not None else []
        self.open_ended = open_ended
        self.rank = {r: q for q, r in enumerate(ranking if ranking is not None else range(fw.n_robots))}
        self.asides = 0  # robots moved out of another's way so far (bounded: no endless ping-pong)
        self.lifted_at = np.full(n, math.inf)  # when the pick that lifts an object ends
        self.claimed = np.zeros(n, dtype=bool)
        self.done = 0
        self.done_t = 0.0  # when the last object done so far was done

    def clone(self) -> "Run":
        """An independent copy of this state (the floor's fields are shared: a cache)."""
        out = copy.copy(self)
        out.robots = [copy.copy(rb) for rb in self.robots]
        for rb in out.robots:
            rb.carried, rb.actions, rb.trip_ends = list(rb.carried), list(rb.actions), set(rb.trip_ends)
            rb.queue = None if rb.queue is None else list(rb.queue)
            rb.script = None if rb.script is None else list(rb.script)
            rb.others = out.robots if self.avoid else None
        out.lifted_at, out.claimed = self.lifted_at.copy(), self.claimed.copy()
        return out

    def add(self, r: int, step: int) -> None:
        """Robot ``r``'s next job: pick object ``step`` (>= 0) or place at receptacle ``-1 - step``."""
        self.robots[r].script.append(int(step))

    def stop(self, r: int) -> None:
        """Robot ``r`` does nothing more (it parks where it is)."""
        self.robots[r].stopped = True

    def scripted(self) -> set:
        """The objects some robot's script picks next and that are not claimed yet."""
        return {i for rb in self.robots if rb.script for i in rb.script if i >= 0}

    def plan(self) -> FleetPlan:
        """The plan so far, a wait that nothing follows dropped (it only delays a finish)."""
        out = []
        for rb in self.robots:
            acts = list(rb.actions)
            while acts and isinstance(acts[-1], Wait):
                acts.pop()
            out.append(tuple(acts))
        return FleetPlan(tuple(out))

    def advance(self) -> Optional[int]:
        """Run until every object is done (None) or, ``open_ended``, until a robot needs its next
        step (its index). Raises ``Deadlock`` or ``TidyplanError`` as ``fleet_baseline`` does."""
        fw, world, robots, n = self.fw, self.fw.world, self.robots, self.fw.n_objects
        lifted_at, claimed = self.lifted_at, self.claimed
        while True:
            active = [rb for rb in robots if not rb.stopped]
            if not active or (self.done == n and not any(rb.carried for rb in robots)):
                return None
            ready = [b for b in active if not b.blocked]
            if not ready:  # every robot waits for another at its instant: nobody can move (cannot happen
                ready = active  # without a later event; the check below then says why)
            rb = min(ready, key=lambda b: (ns(b.t), self.rank[b.r]))
            now = ns(rb.t)
            on_floor = np.array([not (math.isfinite(t) and ns(t) <= now) for t in lifted_at], dtype=bool)
            if rb.script is not None:
                if not rb.script and self.open_ended and (rb.carried or (on_floor & ~claimed).any()):
                    return rb.r
                mine = np.zeros(n, dtype=bool)
                if rb.script and rb.script[0] >= 0:
                    mine[rb.script[0]] = True
                mine &= on_floor & ~claimed
                acted = self._scripted_step(rb, mine, on_floor)
                if acted:
                    continue
                if acted is None:
                    rb.stopped = True  # its script is done: it parks
                    continue
            else:
                mine = on_floor & ~claimed
                if rb.queue is not None:
                    mine = np.zeros(n, dtype=bool)
                    mine[rb.queue[:1]] = True
                    mine &= on_floor & ~claimed
                if (not rb.delivering and len(rb.carried) < rb.capacity
                        and _claim(rb, fw, mine, on_floor, claimed, lifted_at)):
                    i = rb.actions[-1] - 9
                    self._did(rb, bool(world.obj_toss[i]))
                    if rb.queue is not None:
                        rb.queue.pop(0)
                        rb.picked += 1
                        rb.delivering = rb.picked in rb.trip_ends and bool(rb.carried)
                    continue
                if rb.carried:
                    rb.delivering = True
                    placed = _deliver(rb, fw, on_floor)
                    if placed is not None:
                        self._did(rb, placed)
                        rb.delivering = bool(rb.carried)
                        continue
                elif not (rb.queue if rb.queue is not None else (on_floor & ~claimed).any()):
                    rb.stopped = True  # nothing left to claim: this robot's part is done
                    continue
            if any(b is not rb and not b.blocked and ns(b.t) == now for b in active):
                rb.blocked = True  # another robot still decides at this instant: it may open the way
                continue
            # the next instant the floor may open: a pick ending, or another robot's next decision
            later = [t for t in lifted_at if math.isfinite(t) and ns(t) > now]
            later += [b.t for b in active if ns(b.t) > now]
            if not later:
                if (self.avoid and self.asides < 4 * fw.n_robots * (n + 1)
                        and _make_way(robots, rb, fw, on_floor, mine)):
                    self.asides += 1  # a robot parked in its way drove to a wait spot: try again
                    _changed(robots)
                    continue
                if self.avoid:
                    raise Deadlock(f"{self.who}: no collision-free plan found: robot {rb.r} is blocked at "
                                   f"{list(world.xy(rb.cell))} for good by robots parked in its way (a deadlock "
                                   f"that neither moving them aside nor re-ranking the robots resolves); try "
                                   f"collisions: ignore", rb.r, list(world.xy(rb.cell)))
                raise TidyplanError(f"{self.who}: no robot can reach the objects left; the scenario is infeasible")
            nxt = min(later)
            rb.actions.append(Wait(nxt - rb.t))
            rb.t = _end_time(fw, rb)
            rb.blocked = False

    def _did(self, rb: _Robot, completed: int) -> None:
        """Robot ``rb`` acted (``completed`` objects done by it): whoever waited tries again."""
        self.done += completed
        rb.finish = rb.t
        if completed:
            self.done_t = max(self.done_t, rb.t)
        _changed(self.robots)

    def _scripted_step(self, rb: _Robot, mine: np.ndarray, on_floor: np.ndarray) -> Optional[bool]:
        """Robot ``rb``'s next scripted step now: True when done, False when it must wait, None when
        its script is used up (what it still carries is delivered nearest receptacle first)."""
        world = self.fw.world
        if not rb.script:
            if not rb.carried:
                return None
            placed = _deliver(rb, self.fw, on_floor)
        elif rb.script[0] >= 0:
            if len(rb.carried) >= rb.capacity or not _claim(rb, self.fw, mine, on_floor, self.claimed,
                                                            self.lifted_at):
                return False
            rb.script.pop(0)
            self._did(rb, bool(world.obj_toss[rb.actions[-1] - 9]))
            return True
        else:
            placed = _deliver(rb, self.fw, on_floor, rec=-1 - rb.script[0])
            if placed is not None:
                rb.script.pop(0)
        if placed is None:
            return False
        self._did(rb, placed)
        return True


def _assign(robots: list, orders, n: int) -> None:
    """Give each robot its trips (``fleet_baseline``'s ``orders``); every object exactly once."""
    if len(orders) != len(robots):
        raise TidyplanError(f"fleet orders: {len(orders)} robot list(s) for {len(robots)} robot(s)")
    seen: list = []
    for rb, trips in zip(robots, orders):
        rb.queue, k = [], 0
        for trip in trips:
            if not 0 < len(trip) <= rb.capacity:
                raise TidyplanError(f"fleet orders: robot {rb.r}: a trip of {len(trip)} object(s) for a basket "
                                    f"of {rb.capacity}")
            rb.queue += [int(i) for i in trip]
            k += len(trip)
            rb.trip_ends.add(k)
        seen += rb.queue
    if sorted(seen) != list(range(n)):
        raise TidyplanError("fleet orders: every object must be in exactly one robot's trips")


def _changed(robots: list) -> None:
    """A robot acted: whoever waited for it at an instant tries again."""
    for b in robots:
        b.blocked = False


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
        leg = _drive(rb, fw, on_floor, int(world.obj_cell[i]))
        if leg is None:
            continue  # no collision-free leg there now: the next object
        rb.actions += leg[0]
        rb.actions.append(pick(i))
        claimed[i] = True
        rb.t = _end_time(fw, rb)
        lifted_at[i] = rb.t
        rb.cell = leg[1]
        if not world.obj_toss[i]:
            rb.carried.append(i)
        return True
    return False


def _deliver(rb: _Robot, fw: FleetWorld, on_floor: np.ndarray, rec: Optional[int] = None) -> Optional[int]:
    """Drive to the nearest receptacle of a carried object (or to ``rec``) and place every carried
    object of it; returns how many were placed (None: no collision-free leg there now)."""
    world = rb.view.world
    recs = sorted({int(world.obj_rec[i]) for i in rb.carried}) if rec is None else [int(rec)]
    dist, _ = rb.view.fields.get(on_floor, [rb.cell])
    ent = world.enterable(on_floor)
    ds, rcs = nearest_reach_cells(dist, ent, world.rec_cell[np.array(recs, dtype=np.int64)], world.width,
                                  world.height, world.reach, rb.s)
    keys = np.round(ds * rb.s, 9)
    j = int(np.argsort(keys, kind="stable")[0])
    if rcs[j] < 0:
        raise TidyplanError(f"greedy: robot {rb.r} carries objects whose receptacles it cannot reach")
    leg = _drive(rb, fw, on_floor, int(world.rec_cell[recs[j]]))
    if leg is None:
        return None
    rb.actions += leg[0]
    rb.cell = leg[1]
    here = sorted(i for i in rb.carried if int(world.obj_rec[i]) == recs[j])
    for i in here:
        rb.actions.append(Place(i) if rb.capacity > 1 else 8)
        rb.carried.remove(i)
    rb.t = _end_time(fw, rb)
    return len(here)


def _drive(rb: _Robot, fw: FleetWorld, on_floor: np.ndarray, target_cell: int) -> Optional[tuple[list, int]]:
    """(actions, end cell) of the leg to the best cell reaching ``target_cell``: the single-robot
    shortest drive, or under ``avoid`` with other robots the earliest arrival around their
    reservations (``tidyplan.fleet.sipp``, waits included); None when there is none now."""
    if rb.others is None:
        leg = plan_leg(rb.view, on_floor, rb.cell, target_cell)
        return (leg.moves, leg.end) if leg is not None else None
    world = rb.view.world
    ent = world.enterable(on_floor)
    goals = {int(c) for c in world.reach_cells(target_cell, ent)}
    clock = _clock(fw, rb)
    found = earliest_leg(ent, world.width, world.height, rb.cell, clock, goals, _reserved(fw, rb))
    if found is None:
        return None
    steps, end, _ = found
    return [Wait(v) if kind == "wait" else v for kind, v in steps], end


def _make_way(robots: list, rb: _Robot, fw: FleetWorld, on_floor: np.ndarray, mine: np.ndarray) -> bool:
    """Robot ``rb`` would wait for good: drive one robot parked on its shortest drive (robots
    ignored) to a wait spot off that drive, from ``rb``'s instant on. False when no such robot can
    move out of the way."""
    world = rb.view.world
    target = _next_target(rb, on_floor, mine)
    leg = plan_leg(rb.view, on_floor, rb.cell, target) if target is not None else None
    if leg is None:
        return False
    ent = world.enterable(on_floor)
    want = path_cells(ent, world.width, rb.cell, leg.moves)
    now = ns(rb.t)
    for b in sorted((b for b in robots if b is not rb and b.cell in want), key=lambda b: b.r):
        not_at = want | {o.cell for o in robots if o is not b}
        clock = _clock(fw, b)
        found = wait_spot_leg(ent, world.width, world.height, b.cell, clock, not_at, _reserved(fw, b), now)
        if found is None:
            continue
        steps, b.cell, _ = found
        b.actions += [Wait(v) if kind == "wait" else v for kind, v in steps]
        b.t = b.finish = _end_time(fw, b)
        return True
    return False


def _next_target(rb: _Robot, on_floor: np.ndarray, mine: np.ndarray) -> Optional[int]:
    """The cell robot ``rb`` drives to next with the other robots ignored: the receptacle it
    delivers to, or the nearest object it may claim (SPEC 6's order); None when there is none."""
    world = rb.view.world
    carried = rb.carried if rb.delivering or len(rb.carried) >= rb.capacity or rb.script == [] else []
    cells = (world.rec_cell[np.array(sorted({int(world.obj_rec[i]) for i in carried}), dtype=np.int64)] if carried
             else world.obj_cell[np.flatnonzero(mine)])
    if rb.script and rb.script[0] < 0:  # its next scripted step places at that receptacle
        cells = world.rec_cell[np.array([-1 - rb.script[0]], dtype=np.int64)]
    if not len(cells):
        return None
    dist, _ = rb.view.fields.get(on_floor, [rb.cell])
    ds, rcs = nearest_reach_cells(dist, world.enterable(on_floor), cells, world.width, world.height, world.reach,
                                  rb.s)
    j = int(np.argsort(np.round(ds * rb.s, 9), kind="stable")[0])
    return int(cells[j]) if rcs[j] >= 0 else None


@dataclass(frozen=True)
class _Timed:
    """A robot's actions scheduled as the judge schedules them, with what legs around it need:
    its clock after them and the ns intervals it occupies each cell (cells, k0, k1 arrays), its
    last cell and when it parks there. Valid while its action list is ``actions`` of length ``n``
    (actions are only ever appended), so each leg schedules only the robots that acted since."""

    actions: list
    n: int
    steps: tuple
    clock: RobotClock
    occupied: tuple
    last: int
    parked_from: int


def _timed(fw: FleetWorld, rb: _Robot) -> _Timed:
    """Robot ``rb``'s actions so far scheduled (cached on it until it acts again)."""
    got = rb.timed
    if got is not None and got.actions is rb.actions and got.n == len(rb.actions):
        return got
    plan = FleetPlan(tuple(tuple(rb.actions) if q == rb.r else () for q in range(fw.n_robots)))
    steps = schedule(fw, plan)[rb.r]
    cells, k0, k1 = [], [], []
    for st in steps:
        a, z = ns(st.t0), ns(st.t1)
        if z > a:
            for c in {st.cell, st.target, *st.beside}:
                cells.append(c)
                k0.append(a)
                k1.append(z)
    occupied = tuple(np.array(v, dtype=np.int64) for v in (cells, k0, k1))
    last = steps[-1].target if steps else int(fw.starts[rb.r])
    rb.timed = _Timed(rb.actions, len(rb.actions), steps, clock_after(fw, rb.r, steps), occupied, last,
                      ns(steps[-1].t1) if steps else 0)
    return rb.timed


def _clock(fw: FleetWorld, rb: _Robot) -> RobotClock:
    """Robot ``rb``'s clock after its actions so far (a copy: legs may advance it)."""
    return copy.copy(_timed(fw, rb).clock)


def _reserved(fw: FleetWorld, rb: _Robot) -> tuple:
    """Every other robot's occupancy so far as ``reservation_arrays`` (cells, k0, k1 in ns); each
    parked for good on its last cell from the end of its actions (whoever plans later goes around
    it)."""
    parts = []
    for b in rb.others:
        if b is not rb:
            got = _timed(fw, b)
            parts.append(got.occupied)
            parts.append(tuple(np.array([v], dtype=np.int64) for v in (got.last, got.parked_from, FOREVER)))
    return tuple(np.concatenate([p[q] for p in parts]) if parts else np.zeros(0, dtype=np.int64)
                 for q in range(3))


def _own_schedule(fw: FleetWorld, rb: _Robot) -> tuple:
    """Robot ``rb``'s actions so far, scheduled as the judge schedules them."""
    return _timed(fw, rb).steps


def _end_time(fw: FleetWorld, rb: _Robot) -> float:
    """When robot ``rb``'s actions so far end, timed as the judge times them."""
    steps = _own_schedule(fw, rb)
    return steps[-1].t1 if steps else 0.0
