"""The fleet judge: the one event-driven simulator of SPEC section 9.

Written from the SPEC alone (it calls neither the MDP's kernels nor any planner code, nor the
single-robot simulator), so a bug in a planner or the rule book cannot hide itself. Each robot
runs its action list back to back from time 0; the judge

1. schedules every action (its start and end time, the cells it occupies) from the plan alone:
   times are open loop, and a move's cells follow from its direction;
2. replays every start in time order (equal instants: the lower robot index first), after the
   ends at or before that instant (intervals are half-open: an object leaves the floor, and its
   cell becomes enterable, at the instant its pick ends). Each start is checked against the
   state of the floor: the move's cells, the object's claim (on the floor, no other robot's pick
   of it started), the basket's capacity, the reach;
3. under ``collisions: avoid``, checks every pair of occupancy intervals of two robots on one
   cell (vertex, swap, and the two cells beside a diagonal move);

and reports the first violation (earliest time; then the robot and step that ran into it) as a
``FleetPlanError`` naming the robot, its step, the time and the cells. Times are compared after
rounding to 1e-9 s (SPEC 6's rule), so that equal sums tie exactly. A robot's time after ``k``
actions is computed as ``simulate`` computes ``t_total`` (travel + handling, plus its waits), so a
fleet of one robot with capacity 1 agrees with ``tidyplan.model.simulate`` to the last digit.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from tidyplan.errors import FleetPlanError
from tidyplan.fleet.clock import SQRT2, RobotClock
from tidyplan.fleet.clock import key as _key
from tidyplan.fleet.plan import Action, FleetPlan, Place, Wait, action_label
from tidyplan.fleet.world import FleetWorld

# N NE E SE S SW W NW (SPEC 2: N is (0, +1), E is (+1, 0))
_DX = (0, 1, 1, 1, 0, -1, -1, -1)
_DY = (1, 1, 0, -1, -1, -1, 0, 1)
_FOREVER = 1 << 62
#: kinds of actions in a schedule
MOVE, DIAG, TOSS, PICK, PLACE, WAIT, BAD = "move", "diagonal", "toss", "pick", "place", "wait", "bad"


@dataclass(frozen=True)
class Step:
    """One scheduled action of a robot: its times, the cell before and after, what it is."""

    robot: int
    index: int
    action: Action
    kind: str
    t0: float
    t1: float
    cell: int          # the robot's cell when the action starts
    target: int        # its cell when the action ends (a move's target; -1 off the grid)
    beside: tuple = ()  # a diagonal move's two cells beside it

    @property
    def label(self) -> str:
        return action_label(self.action)


@dataclass(frozen=True)
class RobotReport:
    """What one robot did: when it finished its last action, its travel, waits and handling, and
    how many objects it completed."""

    finish: float
    t_travel: float
    t_handling: float
    t_wait: float
    path_length_m: float
    objects: int
    n_actions: int


@dataclass(frozen=True)
class FleetResult:
    """A judged fleet plan. ``t_total`` is the ``objective`` (makespan or t_sum). Invalid plans
    (``strict=False``) carry the ``violation`` and NaN figures."""

    makespan: float
    t_sum: float
    t_total: float
    objective: str
    robots: tuple[RobotReport, ...]
    valid: bool = True
    violation: Optional[FleetPlanError] = None
    schedule: tuple = field(default=(), repr=False, compare=False)  # per robot: tuple of Step

    @property
    def reason(self) -> str:
        return str(self.violation) if self.violation is not None else ""


def schedule(fw: FleetWorld, plan: FleetPlan) -> tuple[tuple[Step, ...], ...]:
    """Every robot's actions with their times and cells, from the plan alone. A list stops after an
    action whose effect cannot be known (a move off the grid, a pick of an object that does not
    exist): the replay refuses that action at its start."""
    w, h = fw.world.width, fw.world.height
    toss = fw.world.obj_toss
    n = fw.n_objects
    out = []
    for r, acts in enumerate(plan.robots):
        clock = RobotClock(float(fw.s_per_cell[r]), fw.world.t_toss, fw.world.t_pick)
        cell = int(fw.starts[r])
        steps = []
        for k, a in enumerate(acts):
            t0 = clock.now
            target, beside, kind = cell, (), WAIT
            if isinstance(a, Wait):
                clock.wait += a.seconds
            elif isinstance(a, Place) or a == 8:
                kind = PLACE
                clock.handled += 1
            elif 0 <= a < 8:
                x, y = cell % w + _DX[a], cell // w + _DY[a]
                if not (0 <= x < w and 0 <= y < h):
                    steps.append(Step(r, k, a, BAD, t0, t0, cell, -1))
                    break
                target = y * w + x
                if a % 2:
                    kind = DIAG
                    beside = (cell // w * w + x, y * w + cell % w)
                    clock.diag += 1
                else:
                    kind = MOVE
                    clock.orth += 1
            else:
                i = a - 9
                if i >= n:
                    steps.append(Step(r, k, a, BAD, t0, t0, cell, cell))
                    break
                if toss[i]:
                    kind = TOSS
                    clock.toss += 1
                else:
                    kind = PICK
                    clock.handled += 1
            steps.append(Step(r, k, a, kind, t0, clock.now, cell, target, beside))
            cell = target
        out.append(tuple(steps))
    return tuple(out)


def clock_after(fw: FleetWorld, r: int, steps: tuple) -> RobotClock:
    """Robot ``r``'s clock after its scheduled ``steps`` (its counts and waits, in plan order)."""
    clock = RobotClock(float(fw.s_per_cell[r]), fw.world.t_toss, fw.world.t_pick)
    for st in steps:
        if st.kind == WAIT:
            clock.wait += st.action.seconds
        elif st.kind == MOVE:
            clock.orth += 1
        elif st.kind == DIAG:
            clock.diag += 1
        elif st.kind == TOSS:
            clock.toss += 1
        else:
            clock.handled += 1
    return clock


def _xy(fw: FleetWorld, c: int) -> list:
    return [int(c) % fw.world.width, int(c) // fw.world.width]


class _Floor:
    """The objects' state during the replay (SPEC 9: objects between robots)."""

    def __init__(self, fw: FleetWorld):
        n = fw.n_objects
        self.fw = fw
        self.on_floor = np.ones(n, dtype=bool)     # until the pick that lifts it ends
        self.claim = np.full(n, -1, dtype=np.int64)  # robot whose pick started
        self.claim_t = np.zeros(n)
        self.holder = np.full(n, -1, dtype=np.int64)  # robot carrying it
        self.done = np.zeros(n, dtype=bool)
        self.n_done = 0
        self.last_done = 0.0
        self.obj_at = {int(c): i for i, c in enumerate(fw.world.obj_cell)}
        self.carried: list[list[int]] = [[] for _ in range(fw.n_robots)]
        self.completed = np.zeros(fw.n_robots, dtype=np.int64)
        self.cell = [int(c) for c in fw.starts]

    def finish(self, st: Step) -> None:
        """The effect of a step at its end."""
        self.cell[st.robot] = st.target
        if st.kind in (TOSS, PICK):
            i = int(st.action) - 9
            self.on_floor[i] = False
            if st.kind == TOSS:
                self._complete(i, st)
            else:
                self.holder[i] = st.robot
                self.carried[st.robot].append(i)
        elif st.kind == PLACE:
            i = st.action.obj if isinstance(st.action, Place) else self.carried[st.robot][0]
            self.carried[st.robot].remove(i)
            self.holder[i] = -1
            self._complete(i, st)

    def _complete(self, i: int, st: Step) -> None:
        self.done[i] = True
        self.n_done += 1
        self.completed[st.robot] += 1
        self.last_done = max(self.last_done, st.t1)

    def problem(self, st: Step) -> Optional[tuple[str, str, tuple]]:
        """(kind, why, cells) when step ``st`` may not start now, else None; claims its object."""
        fw, world, r = self.fw, self.fw.world, st.robot
        if self.n_done == fw.n_objects:
            return ("after the end", "action after every object is done (the plan is complete before it)", ())
        if st.kind == WAIT:
            return None
        if st.kind == BAD and st.target < 0:
            return ("illegal move", "move leaves the grid", (_xy(fw, st.cell),))
        if st.kind in (MOVE, DIAG):
            for c, what in [(st.target, "enters")] + [(b, "cuts the corner at") for b in st.beside]:
                if not world.static_free[c]:
                    return ("illegal move", f"move {what} a blocked cell {_xy(fw, c)} (an obstacle or a receptacle)",
                            (_xy(fw, c),))
                i = self.obj_at.get(c)
                if i is not None and self.on_floor[i]:
                    if self.claim[i] >= 0:
                        return ("object not lifted yet", f"move {what} object {i}'s cell {_xy(fw, c)} before robot "
                                f"{self.claim[i]}'s pick of it ends (started at t={self.claim_t[i]:.6f} s)", (_xy(fw, c),))
                    return ("object on the floor", f"move {what} object {i}'s cell {_xy(fw, c)} while it is on the floor",
                            (_xy(fw, c),))
            return None
        reach = int(fw.reach[r])
        here = self.cell[r]
        if st.kind == PLACE:
            held = self.carried[r]
            if isinstance(st.action, Place):
                i = st.action.obj
                if i not in held:
                    whose = (f"robot {self.holder[i]} carries it" if i < fw.n_objects and self.holder[i] >= 0
                             else "it does not exist" if i >= fw.n_objects else "it is not carried")
                    return ("place of an object not carried", f"place({i}) of an object robot {r} does not carry "
                            f"({whose})", (_xy(fw, here),))
            elif not held:
                return ("place while empty", "place while carrying nothing", (_xy(fw, here),))
            elif len(held) > 1:
                return ("ambiguous place", f"place while carrying {len(held)} objects {held}: name one with "
                        f"place(i)", (_xy(fw, here),))
            else:
                i = held[0]
            rc = int(world.rec_cell[world.obj_rec[i]])
            if _cheb(world.width, here, rc) > reach:
                return ("receptacle not reached", f"place of object {i} while its receptacle at {_xy(fw, rc)} is not "
                        f"reached from {_xy(fw, here)} (reach {reach})", (_xy(fw, here), _xy(fw, rc)))
            return None
        i = int(st.action) - 9
        if st.kind == BAD:
            return ("no such object", f"pick of object {i}, which does not exist (objects 0..{fw.n_objects - 1})",
                    (_xy(fw, here),))
        cap = int(fw.capacity[r])
        if len(self.carried[r]) >= cap:
            return ("over capacity", f"pick of object {i} while carrying {len(self.carried[r])} object(s), its "
                    f"capacity {cap}", (_xy(fw, here),))
        oc = int(world.obj_cell[i])
        if self.done[i]:
            return ("object done", f"pick of object {i}, which is already done", (_xy(fw, oc),))
        if self.holder[i] >= 0:
            return ("object held", f"pick of object {i}, which robot {self.holder[i]} holds", (_xy(fw, oc),))
        if self.claim[i] >= 0:
            same = _key(self.claim_t[i]) == _key(st.t0)
            return ("object claimed", f"pick of object {i}, which robot {self.claim[i]} started to pick at "
                    f"t={self.claim_t[i]:.6f} s" + (" (the same instant: the lower robot index gets it)" if same else ""),
                    (_xy(fw, oc),))
        if _cheb(world.width, here, oc) > reach:
            return ("object not reached", f"pick of object {i} at {_xy(fw, oc)}, not reached from {_xy(fw, here)} "
                    f"(reach {reach})", (_xy(fw, here), _xy(fw, oc)))
        self.claim[i] = r
        self.claim_t[i] = st.t0
        return None


def _cheb(w: int, a: int, b: int) -> int:
    return max(abs(a % w - b % w), abs(a // w - b // w))


def _replay(fw: FleetWorld, steps: tuple) -> tuple[Optional[tuple], _Floor]:
    """The rules (2. above): the first refused start as (time key, robot, step, kind, why, cells)."""
    floor = _Floor(fw)
    starts = sorted((_key(st.t0), st.robot, st.index) for acts in steps for st in acts)
    ends: list = []
    for t, r, k in starts:
        while ends and ends[0][0] <= t:
            _, _, _, st_end = heapq.heappop(ends)
            floor.finish(st_end)
        st = steps[r][k]
        found = floor.problem(st)
        if found is not None:
            return (t, r, k) + found, floor
        heapq.heappush(ends, (_key(st.t1), r, k, st))
    while ends:
        floor.finish(heapq.heappop(ends)[3])
    return None, floor


def _occupancy(fw: FleetWorld, steps: tuple) -> dict:
    """Every robot's occupancy intervals, by cell: (t0 key, t1 key, robot, step, role, Step)."""
    by_cell: dict = {}
    for r, acts in enumerate(steps):
        for st in acts:
            t0, t1 = _key(st.t0), _key(st.t1)
            if st.kind == BAD or t1 <= t0:
                continue
            cells = [(st.cell, "stand" if st.target == st.cell else "from")]
            if st.target != st.cell:
                cells.append((st.target, "to"))
            cells += [(b, "beside") for b in st.beside]
            for c, role in cells:
                by_cell.setdefault(c, []).append((t0, t1, r, st.index, role, st))
        if acts and acts[-1].kind == BAD:
            continue  # an unknowable end: that start is refused by the rules
        last = acts[-1].target if acts else int(fw.starts[r])
        t_end = _key(acts[-1].t1) if acts else 0
        by_cell.setdefault(last, []).append((t_end, _FOREVER, r, len(acts), "stand", None))
    return by_cell


def _first_collision(fw: FleetWorld, steps: tuple) -> Optional[tuple]:
    """The earliest overlap of two robots' intervals on one cell (3. above), as (time key, robot,
    step, kind, why, cells): blamed on the interval that starts later (equal: the higher robot)."""
    best = None
    for c, ivs in _occupancy(fw, steps).items():
        ivs.sort(key=lambda v: (v[0], v[2]))
        active: list = []
        for iv in ivs:
            t0 = iv[0]
            active = [a for a in active if a[1] > t0]
            for other in active:
                if other[2] == iv[2]:
                    continue
                cand = (t0, iv[2], iv[3])
                if best is None or cand < best[:3]:
                    best = cand + _collision_text(fw, c, iv, other)
            active.append(iv)
    return best


def _collision_text(fw: FleetWorld, c: int, mine: tuple, other: tuple) -> tuple[str, str, tuple]:
    a, b = mine[5], other[5]
    if (a is not None and b is not None and a.kind in (MOVE, DIAG) and b.kind in (MOVE, DIAG)
            and a.cell == b.target and a.target == b.cell):
        kind = "swap"
    elif mine[4] == "beside" or other[4] == "beside":
        kind = "diagonal crossing"
    else:
        kind = "collision at a vertex"
    def what(iv: tuple) -> str:
        st = iv[5]
        if st is None:
            return f"robot {iv[2]} (standing after its last action, from t={iv[0] / 1e9:.6f} s)"
        return f"robot {iv[2]} (its step {st.index}, {st.label}, over [{st.t0:.6f}, {st.t1:.6f}) s)"
    them = what(other)
    return (kind, f"{kind}: cell {_xy(fw, c)} is occupied by {them} while {what(mine)} occupies it",
            (_xy(fw, c),))


def judge(fw: FleetWorld, plan, *, strict: bool = True, planner: str = "") -> FleetResult:
    """Replay ``plan`` (a ``FleetPlan`` or its per-robot lists) on ``fw`` under SPEC 9 and return its
    figures; the first violation raises ``FleetPlanError`` (``strict=False``: returned in
    ``violation`` with ``valid=False`` and NaN figures)."""
    try:
        if not isinstance(plan, FleetPlan):
            plan = FleetPlan(plan)
        if plan.n_robots != fw.n_robots:
            raise FleetPlanError(None, 0, "plan", f"{plan.n_robots} action list(s) for {fw.n_robots} robot(s); give one "
                                                  f"list per robot (an empty list keeps a robot on its start)",
                                 kind="malformed")
    except FleetPlanError as exc:
        if planner and "from planner" not in str(exc):
            exc = FleetPlanError(exc.robot, exc.step, exc.action, exc.reason, exc.time, exc.cells, exc.kind, planner)
        return _refuse(fw, exc, (), strict)
    steps = schedule(fw, plan)
    rule, floor = _replay(fw, steps)
    clash = _first_collision(fw, steps) if fw.collisions == "avoid" else None
    first = min((v for v in (rule, clash) if v is not None), key=lambda v: v[:3], default=None)
    if first is not None:
        t, r, k, kind, why, cells = first
        st = steps[r][k] if k < len(steps[r]) else None
        label = st.label if st is not None else "after its last action"
        time = st.t0 if st is not None else t / 1e9
        return _refuse(fw, FleetPlanError(r, k, label, why, time, cells, kind, planner), steps, strict)
    if floor.n_done < fw.n_objects:
        left = [int(i) for i in np.flatnonzero(~floor.done)]
        t_end = max((acts[-1].t1 for acts in steps if acts), default=0.0)
        exc = FleetPlanError(None, max(len(a) for a in steps) if steps else 0, "end of every robot's plan",
                             f"plans end with {len(left)} object(s) not done: {left[:10]}", t_end, (), "unfinished",
                             planner)
        return _refuse(fw, exc, steps, strict)
    return _figures(fw, plan, steps, floor)


def _refuse(fw: FleetWorld, exc: FleetPlanError, steps: tuple, strict: bool) -> FleetResult:
    if strict:
        raise exc
    nan = float("nan")
    return FleetResult(nan, nan, nan, fw.objective, (), valid=False, violation=exc, schedule=steps)


def _figures(fw: FleetWorld, plan: FleetPlan, steps: tuple, floor: _Floor) -> FleetResult:
    reports = []
    cell_m = fw.scenario.cell_m
    for r, acts in enumerate(plan.robots):
        clock = clock_after(fw, r, steps[r])
        reports.append(RobotReport(finish=clock.now, t_travel=clock.travel, t_handling=clock.handling, t_wait=clock.wait,
                                   path_length_m=(clock.orth + clock.diag * SQRT2) * cell_m,
                                   objects=int(floor.completed[r]), n_actions=len(acts)))
    makespan = float(floor.last_done)
    t_sum = float(sum(rp.finish for rp in reports))
    t_total = makespan if fw.objective == "makespan" else t_sum
    return FleetResult(makespan, t_sum, t_total, fw.objective, tuple(reports), schedule=steps)
