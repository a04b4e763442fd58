"""The exact fleet reference on tiny fleets (issue 21 item 4): a proven optimum to hold the fleet
heuristics to.

What it is optimal over: every **job sequence** of every robot, the assignment included. A
robot's job sequence is its picks and places in order, any order its basket allows (pick while a
slot is free; place at a receptacle every carried object of it; stop when it carries nothing),
executed by the path layer (``tidyplan.fleet.baseline.Run``): each leg the shortest drive around
the objects still on the floor (``collisions: ignore``), or the earliest-arrival SIPP leg around
the other robots' plans so far (``avoid``: robots plan their next leg in time order, lowest index
first at equal instants, parked robots making way as in ``tidyplan.fleet.repair``), waiting where
the floor or the way is not open yet. The optimum is of the judged objective (``makespan``, or
``t_sum`` for ``objective: sum``). Under ``avoid`` it is therefore not the optimum of the full
joint space of timed paths (a robot waiting on purpose for a better slot, or yielding a cell it
could have kept, is outside it): it is the best plan any job-level planner on this path layer can
reach, which is the yardstick for ``ordering``'s assignment and sequencing.

How: a depth-first branch and bound over the event-driven tree of the path layer's execution:
the next robot to need a job chooses it (an unclaimed object, a receptacle of what it carries, or
stopping), the execution runs on to the next such choice, and a subtree is cut when an admissible
bound (every time a real plan takes is at least the static distances, objects not blocking,
robots ignored) is not below the best plan so far. Too big a tree
is refused up front with its estimated size (``sequence_count``), as ``vi`` refuses a state space
too big.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from tidyplan.errors import PlannerRefusedError, TidyplanError
from tidyplan.fleet.baseline import Run
from tidyplan.fleet.judge import FleetResult, judge
from tidyplan.fleet.plan import FleetPlan
from tidyplan.fleet.world import FleetWorld
from tidyplan.model.paths import distance_field

#: the most job sequences (``sequence_count``) the exact search takes on
MAX_SEQUENCES = 2_000_000


def sequence_count(fw: FleetWorld) -> int:
    """About how many job sequences the fleet has in all (the leaves of the exact search's tree
    before any cut; an upper bound, since it counts the places of one receptacle's objects, which
    happen together, one by one): the sum over the assignments of objects to robots
    of the product of each robot's pick/place orders its basket allows."""
    n = fw.n_objects
    toss = [bool(t) for t in fw.world.obj_toss]
    n_toss = sum(toss)

    def orders(cap: int, places: int, tosses: int) -> int:
        memo: dict = {}

        def f(left_p: int, left_t: int, held: int) -> int:
            if not left_p and not left_t and not held:
                return 1
            key = (left_p, left_t, held)
            if key not in memo:
                v = held * f(left_p, left_t, held - 1) if held else 0
                if held < cap and left_p:
                    v += left_p * f(left_p - 1, left_t, held + 1)
                if held < cap and left_t:
                    v += left_t * f(left_p, left_t - 1, held)
                memo[key] = v
            return memo[key]

        return f(places, tosses, 0)

    # ways[(p, t)]: the robots so far, having taken p place and t toss objects (which ones: binomials)
    ways = {(0, 0): 1}
    for r in range(fw.n_robots):
        cap, nxt = int(fw.capacity[r]), {}
        for (p, t), v in ways.items():
            for dp in range(n - n_toss - p + 1):
                for dt in range(n_toss - t + 1):
                    key = (p + dp, t + dt)
                    nxt[key] = nxt.get(key, 0) + v * math.comb(n - n_toss - p, dp) * math.comb(n_toss - t, dt) * \
                        orders(cap, dp, dt)
        ways = nxt
    return int(ways.get((n - n_toss, n_toss), 0))


class _Bound:
    """Admissible bounds on what is left of a ``Run``: static distance fields (cells) from every
    cell to the cells reaching each object and each receptacle, per robot (its own reach)."""

    def __init__(self, fw: FleetWorld):
        wd = fw.world
        self.fw, self.mk = fw, fw.objective == "makespan"
        free, w, h = wd.static_free, wd.width, wd.height
        self.to_obj, self.to_rec, self.carry = [], [], []
        for r in range(fw.n_robots):
            rw = fw.robot_world(r)
            obj = [distance_field(free, w, h, rw.reach_cells(int(c), free))[0] for c in wd.obj_cell]
            rec = [distance_field(free, w, h, rw.reach_cells(int(c), free))[0] for c in wd.rec_cell]
            self.to_obj.append(obj)
            self.to_rec.append(rec)
            # from the cells reaching object i on to the cells reaching its receptacle
            self.carry.append([0.0 if wd.obj_toss[i] else
                               float(np.min(rec[int(wd.obj_rec[i])][rw.reach_cells(int(wd.obj_cell[i]), free)]))
                               for i in range(fw.n_objects)])
        self.handle = [(wd.t_toss if wd.obj_toss[i] else 2 * wd.t_pick) for i in range(fw.n_objects)]
        self.t_pick = wd.t_pick

    def of(self, run: Run) -> float:
        """A lower bound on the objective of every complete plan below ``run``'s state."""
        fw, wd = self.fw, self.fw.world
        live = [rb for rb in run.robots if not rb.stopped]
        left = [i for i in range(fw.n_objects) if not run.claimed[i]]
        carried = [(rb, i) for rb in run.robots for i in rb.carried]
        if (left or carried) and not live:
            return math.inf
        if any(rb.stopped for rb, _ in carried):
            return math.inf
        work = sum(self.handle[i] for i in left) + self.t_pick * len(carried)
        if not self.mk:  # t_sum: every robot finishes no earlier than now, and someone does the work left
            total = 0.0
            for rb in run.robots:
                f = rb.finish
                if rb.carried:
                    recs = {int(wd.obj_rec[i]) for i in rb.carried}
                    f = max(f, rb.t + rb.s * min(self.to_rec[rb.r][m][rb.cell] for m in recs))
                total += f
            return total + work
        lb = run.done_t
        for rb, i in carried:
            lb = max(lb, rb.t + rb.s * self.to_rec[rb.r][int(wd.obj_rec[i])][rb.cell] + self.t_pick)
        for i in left:
            lb = max(lb, min(rb.t + rb.s * (self.to_obj[rb.r][i][rb.cell] + self.carry[rb.r][i]) + self.handle[i]
                             for rb in live))
        if work:  # the work left is shared by some of the robots: at least the best share of it
            avail = sorted(rb.t for rb in live)
            lb = max(lb, min((sum(avail[:m]) + work) / m for m in range(1, len(avail) + 1)))
        return lb


def choices(run: Run, r: int) -> list[Optional[int]]:
    """Robot ``r``'s next jobs at its decision: objects it may pick (on the floor, unclaimed, in no
    other robot's script), receptacles of what it carries (``-1 - m``), and ``None`` (stop) when it
    carries nothing."""
    rb, wd = run.robots[r], run.fw.world
    out: list = []
    if len(rb.carried) < rb.capacity:
        taken = run.scripted()
        out += [i for i in range(run.fw.n_objects) if not run.claimed[i] and i not in taken]
    out += [-1 - m for m in sorted({int(wd.obj_rec[i]) for i in rb.carried})]
    if not rb.carried:
        out.append(None)
    return out


def fleet_exact(fw: FleetWorld, who: str = "exact", max_sequences: int = MAX_SEQUENCES
                ) -> tuple[FleetPlan, FleetResult, dict]:
    """The optimal plan of ``fw`` over every job sequence on the path layer (see the module
    docstring), its judged result and stats (``nodes``: choices expanded, ``leaves``: complete plans
    judged, ``cut``: subtrees bounded away, ``sequences``: the tree's size before any cut, ``proven``).
    Refuses (``PlannerRefusedError``) a fleet of more than ``max_sequences`` job sequences."""
    size = sequence_count(fw)
    if size > max_sequences:
        raise PlannerRefusedError(
            f"{who}: this fleet has about {size:,} job sequences ({fw.n_robots} robots, {fw.n_objects} objects), over "
            f"max_sequences={max_sequences:,}; give fewer objects, robots or a smaller basket, or use ordering")
    best_plan: Optional[FleetPlan] = None
    best: Optional[FleetResult] = None
    bound = _Bound(fw)
    stats = {"sequences": size, "nodes": 0, "leaves": 0, "cut": 0, "rejected": 0, "stuck": 0}

    def expand(run: Run) -> None:
        nonlocal best, best_plan
        try:
            r = run.advance()
        except TidyplanError:  # a deadlock no repair resolves, or objects out of every robot's reach
            stats["stuck"] += 1
            return
        if r is None:
            if run.done < fw.n_objects or any(rb.carried for rb in run.robots):
                return  # every robot stopped with work left
            plan = run.plan()
            stats["leaves"] += 1
            res = judge(fw, plan, planner=who, strict=False)
            if not res.valid:  # a gap of the path layer: not a plan, so not a candidate
                stats["rejected"] += 1
                return
            if best is None or res.t_total < best.t_total - 1e-9:
                best_plan, best = plan, res
            return
        kids = []
        for step in choices(run, r):
            kid = run.clone()
            if step is None:
                kid.stop(r)
            else:
                kid.add(r, step)
            kids.append(kid)
        stats["nodes"] += len(kids)
        lbs = [bound.of(kid) for kid in kids]
        for j in sorted(range(len(kids)), key=lambda j: lbs[j]):  # the most promising first
            if best is not None and lbs[j] >= best.t_total - 1e-9:
                stats["cut"] += 1
                continue
            expand(kids[j])

    expand(Run(fw, who, ranking=tuple(range(fw.n_robots)), open_ended=True))
    if best is None:
        raise PlannerRefusedError(f"{who}: no collision-free plan found over every job sequence; try collisions: ignore")
    stats["proven"] = True
    return best_plan, best, stats
