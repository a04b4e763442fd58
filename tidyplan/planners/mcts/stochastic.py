"""Open-loop UCT over jobs under stochastic dynamics (slip, grasp_fail, toss_miss), and its controller.

A tree node is a *prefix of jobs* (job i = finish object i), not a state: under noise the state after a
job is random, so the node stands for every state the prefix can lead to (open-loop MCTS, Weinstein &
Littman 2012). Each iteration descends by UCT, *samples* every job on the way with
``tidyplan.model.dynamics.sample_step`` driven by the planner's own splitmix64 stream (never the episode's),
completes the order with the nearest-object policy (also sampled), and backs up each node's sampled
cost to go. Node values are means of sampled seconds.

A sampled job follows the exact model's job fields (``tidyplan.planners.mcts.jobs``) recomputed on the current
floor: drive down the parent pointers of the pick field ``P`` (for a place object seeded with the
carry field ``G``, so the pick cell is chosen for both legs), pick, and for a place object drive down
``G`` and place. A slip lands the robot on another cell of the same field, whose parent pointers go on
from there; a failed grasp repeats the pick; a missed toss relocates the object (as the dynamics do)
and the job starts over from the new floor. With all probabilities 0 a job is exactly the exact
model's job (same end cells), so a sequence costs what ``JobTables`` says.
"""

from __future__ import annotations

import math
import time
from typing import Optional

import numba as nb
import numpy as np

from tidyplan.model.actions import PLACE, PICK0
from tidyplan.model.dynamics import sample_step
from tidyplan.errors import InvalidPlanError
from tidyplan.model.paths import DX, DY, dijkstra
from tidyplan.planners.mcts.jobs import _reach_cells, floor_fields
from tidyplan.planners.mcts.policies import rng_next

PENALTY = 1e9           # sampled cost of a job that cannot be finished (an object walled in by a miss)
STEP_CAP = 100_000      # primitive actions per sampled job before it counts as stuck


@nb.njit(cache=True)
def move_code(w, a, b):
    """The move (0..7) from cell ``a`` to the adjacent cell ``b``."""
    dx = b % w - a % w
    dy = b // w - a // w
    for d in range(8):
        if DX[d] == dx and DY[d] == dy:
            return d
    return -1


# ----------------------------------------------------------------------------- sampled jobs
@nb.njit(cache=True)
def sample_job(W, dyn, free, obj_cell, status, cell, i, rng):
    """Do job ``i`` to completion from ``cell`` with sampled outcomes; mutates the floor.
    Returns (end cell, seconds); seconds = PENALTY when the job cannot be finished."""
    static_free, obj_toss, obj_rec, rec_cell, w, h, reach, s_per_cell, t_toss, t_pick = W
    sec = 0.0
    steps = 0
    carried = -1
    while status[i] != 2:
        distP, parP, distG, parG = floor_fields(free, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, i)
        if not distP[cell] < np.inf:
            return cell, PENALTY
        while parP[cell] != -1:                       # drive to the pick cell (slips: go on from there)
            a = move_code(w, cell, parP[cell])
            cell, carried, s, dev, code = sample_step(free, obj_cell, obj_toss, obj_rec, rec_cell, status, w, h,
                                                      reach, s_per_cell, t_toss, t_pick, dyn, cell, carried, a,
                                                      rng_next(rng), rng_next(rng))
            sec += s
            steps += 1
            if steps > STEP_CAP:
                return cell, PENALTY
        oc = obj_cell[i]
        while status[i] == 0 and obj_cell[i] == oc:   # failed grasps (and misses with nowhere to land) repeat
            cell, carried, s, dev, code = sample_step(free, obj_cell, obj_toss, obj_rec, rec_cell, status, w, h,
                                                      reach, s_per_cell, t_toss, t_pick, dyn, cell, carried,
                                                      PICK0 + i, rng_next(rng), rng_next(rng))
            sec += s
            steps += 1
            if code > 0 or steps > STEP_CAP:
                return cell, PENALTY
        if status[i] == 1:                            # carrying a place object: drive down G, place
            while parG[cell] != -1:
                a = move_code(w, cell, parG[cell])
                cell, carried, s, dev, code = sample_step(free, obj_cell, obj_toss, obj_rec, rec_cell, status, w,
                                                          h, reach, s_per_cell, t_toss, t_pick, dyn, cell, carried,
                                                          a, rng_next(rng), rng_next(rng))
                sec += s
                steps += 1
                if steps > STEP_CAP:
                    return cell, PENALTY
            cell, carried, s, dev, code = sample_step(free, obj_cell, obj_toss, obj_rec, rec_cell, status, w, h,
                                                      reach, s_per_cell, t_toss, t_pick, dyn, cell, carried,
                                                      PLACE, 0.0, 0.0)
            sec += s
        # a missed toss left status 0 with the object elsewhere: the loop starts the job over
    return cell, sec


@nb.njit(cache=True)
def nearest_job(W, free, obj_cell, status, cell):
    """The undone object nearest to ``cell`` to reach (travel cells; ties: lowest index), or -1."""
    static_free, obj_toss, obj_rec, rec_cell, w, h, reach, s_per_cell, t_toss, t_pick = W
    C = w * h
    dist = np.empty(C, dtype=np.float64)
    parent = np.empty(C, dtype=np.int64)
    dijkstra(free, w, h, np.array([cell], dtype=np.int64), np.zeros(1), dist, parent)
    best = -1
    bd = np.inf
    for j in range(len(status)):
        if status[j] != 0:
            continue
        srcs = _reach_cells(obj_cell[j], free, w, h, reach)
        d = np.inf
        for k in range(len(srcs)):
            d = min(d, dist[srcs[k]])
        if d < bd:
            bd = d
            best = j
    return best


# ----------------------------------------------------------------------------- open-loop UCT
@nb.njit(cache=True)
def open_loop_search(W, dyn, free0, obj_cell0, status0, cell0, iterations, c_uct, rng, N, Wsum, Csum, children, job,
                     size0=0):
    """Run ``iterations`` open-loop UCT iterations from the root (node 0) of a tree over job prefixes.

    ``N``/``Wsum``/``Csum``/``job`` (per node) and ``children[node, object]`` are preallocated for
    one node per iteration plus the root; ``Wsum`` sums sampled seconds to go from the node's parent,
    ``Csum`` the sampled seconds of the node's own job. ``size0`` = 0 starts a fresh tree, else the
    node count a previous call returned (the search goes on: chunks of one search give the same
    tree as one call). Returns the number of nodes used."""
    n = len(status0)
    size = size0
    if size0 == 0:
        size = 1
        N[0] = 0
        Wsum[0] = 0.0
        for j in range(n):
            children[0, j] = -1
    path = np.empty(n + 1, dtype=np.int64)
    costs = np.empty(n + 1, dtype=np.float64)
    for it in range(iterations):
        free = free0.copy()
        obj_cell = obj_cell0.copy()
        status = status0.copy()
        cell = cell0
        v = 0
        depth = 0
        expanded = False
        while True:
            # first untried undone job (by index), else UCT among the children
            nxt = -1
            left = 0
            for j in range(n):
                if status[j] == 0:
                    left += 1
                    if nxt < 0 and children[v, j] < 0:
                        nxt = j
            if left == 0:
                break
            if nxt >= 0:
                u = size
                size += 1
                children[v, nxt] = u
                for j in range(n):
                    children[u, j] = -1
                N[u] = 0
                Wsum[u] = 0.0
                Csum[u] = 0.0
                job[u] = nxt
                expanded = True
            else:
                scale = Wsum[0] / N[0] if N[0] > 0 else 1.0
                if not scale > 0.0:
                    scale = 1.0
                lnN = math.log(max(N[v], 1))
                u = -1
                bs = np.inf
                for j in range(n):
                    if status[j] != 0:
                        continue
                    x = children[v, j]
                    s = (Wsum[x] / N[x]) / scale - c_uct * math.sqrt(lnN / N[x])
                    if s < bs:
                        bs = s
                        u = x
            cell, sec = sample_job(W, dyn, free, obj_cell, status, cell, job[u], rng)
            path[depth] = u
            costs[depth] = sec
            depth += 1
            v = u
            if expanded or sec >= PENALTY:
                break
        # rollout: nearest object first, sampled
        tail = 0.0
        while tail < PENALTY:
            j = nearest_job(W, free, obj_cell, status, cell)
            if j < 0:
                if np.any(status == 0):
                    tail += PENALTY
                break
            cell, sec = sample_job(W, dyn, free, obj_cell, status, cell, j, rng)
            tail += sec
        togo = tail
        for k in range(depth - 1, -1, -1):
            togo += costs[k]
            N[path[k]] += 1
            Wsum[path[k]] += togo
            Csum[path[k]] += costs[k]
        N[0] += 1
        Wsum[0] += togo
    return size


# ----------------------------------------------------------------------------- the controller
class OpenLoopController:
    """Closed-loop controller: at each job decision (gripper empty, previous job finished) run
    open-loop UCT over job orders with sampled job costs and commit the best first job.

    The committed job is driven along the exact layered shortest path of the order (first job + the
    tree's best continuation, ``refine_order``), so its pick and end cells are chosen with the next
    jobs in view. A slip re-plans the same order from where the robot ended (while carrying: the
    carry field to the receptacle); a failed grasp or a missed toss re-decides the job.
    Deterministic for a planner seed and an episode seed: the planning stream is the planner's own
    (splitmix64, seeded once per controller), never the episode's."""

    def __init__(self, mdp, iterations: int, c: float, seed: int, min_visits: int = 4,
                 seconds: Optional[float] = None, clock=time.perf_counter):
        world = mdp.world
        self.world = world
        self.iterations = max(1, int(iterations))
        self.seconds = seconds      # per job decision (None: the iterations alone)
        self.clock = clock
        self.cut_decisions = 0      # decisions that stopped at ``seconds`` before ``iterations``
        self.c = float(c)
        self.min_visits = int(min_visits)
        self.dyn = mdp.dynamics.as_array()
        self.W = (world.static_free, world.obj_toss, world.obj_rec, world.rec_cell, int(world.width),
                  int(world.height), int(world.reach), float(world.s_per_cell), float(world.t_toss),
                  float(world.t_pick))
        self.rng = np.array([(int(seed) * 0x9E3779B97F4A7C15 + 7) % (1 << 64)], dtype=np.uint64)
        n, cap = world.n_objects, self.iterations + 2
        self._N = np.zeros(cap, dtype=np.int64)
        self._Wsum = np.zeros(cap, dtype=np.float64)
        self._Csum = np.zeros(cap, dtype=np.float64)
        self._children = np.full((cap, max(n, 1)), -1, dtype=np.int64)
        self._job = np.full(cap, -1, dtype=np.int64)
        self.job = -1               # the committed job (object index); -1 = decide at the next act
        self.order: list[int] = []  # committed job + continuation
        self.queue: list[int] = []  # primitive actions of the realised order
        self._last = -1
        self.replans = 0            # job decisions
        self.realisations = 0       # refine_order calls (decisions + slips)
        self.plan_s = 0.0
        self.decisions: list[dict] = []

    # -- controller protocol
    def notify(self, deviated: bool) -> None:
        if deviated:
            self.queue.clear()
            if self._last >= PICK0:   # failed grasp or missed toss: re-decide the job
                self.job = -1

    def act(self, view) -> int:
        t0 = time.perf_counter()
        try:
            a = self._act(view)
        finally:
            self.plan_s += time.perf_counter() - t0
        self._last = a
        return a

    def _act(self, view) -> int:
        if view.carried >= 0:
            if self.queue:
                return self.queue.pop(0)
            return self._carry_action(view)
        if self.job < 0 or view.status[self.job] != 0:
            free = self._floor(view)
            self.queue.clear()
            self.job, self.order = self.decide(free, view.obj_cell, view.status, view.cell)
        if not self.queue:
            self.queue = self._realise(view, [j for j in self.order if view.status[j] == 0])
        return self.queue.pop(0)

    # -- decisions
    def decide(self, free, obj_cell, status, cell) -> tuple[int, list[int]]:
        """Open-loop UCT at this state: (first job, order) with the least mean sampled cost."""
        self.replans += 1
        left = [int(j) for j in np.flatnonzero(status == 0)]
        if len(left) == 1:
            return left[0], left
        size = self._search(free, obj_cell.astype(np.int64), status.astype(np.int8), int(cell))
        u, j, mean = self._best_child(0, left)
        order = [j]
        rest = [x for x in left if x != j]
        while rest:
            nxt = self._best_child(u, rest)
            if nxt is None:
                break
            u, x, _ = nxt
            order.append(x)
            rest.remove(x)
        self.decisions.append({"left": len(left), "nodes": int(size), "job": j, "mean_s": mean})
        return j, order + rest

    def _search(self, free, obj_cell, status, cell) -> int:
        """``iterations`` open-loop iterations, in chunks that stop at the seconds budget if any."""
        args = (self.W, self.dyn, free, obj_cell, status, cell)
        tail = (self.c, self.rng, self._N, self._Wsum, self._Csum, self._children, self._job)
        if self.seconds is None:
            return open_loop_search(*args, self.iterations, *tail, 0)
        t0 = self.clock()
        deadline = t0 + self.seconds
        size, ran, chunk = 0, 0, 4
        while ran < self.iterations:
            k = min(chunk, self.iterations - ran)
            size = open_loop_search(*args, k, *tail, size)
            ran += k
            now = self.clock()
            if now >= deadline:
                if ran < self.iterations:
                    self.cut_decisions += 1
                break
            chunk = int(max(1, min(1024, 0.25 * (deadline - now) / (max(now - t0, 1e-9) / ran))))
        return size

    def _value(self, u: int) -> float:
        """Mean sampled seconds from ``u``'s parent along ``u``'s best continuation: the node's own
        job's mean plus its best child's value (children with at least ``min_visits`` samples; without
        any, the mean of what followed the node). A plain mean would average in every exploratory
        continuation below ``u``."""
        N = self._N
        own = self._Csum[u] / N[u]
        kids = [int(x) for x in self._children[u] if x >= 0 and N[x] >= self.min_visits]
        if not kids:
            return float(self._Wsum[u] / N[u])
        return float(own + min(self._value(x) for x in kids))

    def _best_child(self, v: int, jobs: list[int]):
        """(node, job, value) of ``v``'s child with the least ``_value`` (ties: more visits, lower job);
        only children with ``min_visits`` samples compete unless none has them."""
        kids = [(int(self._children[v, j]), j) for j in jobs if self._children[v, j] >= 0]
        kids = [(u, j) for u, j in kids if self._N[u] > 0]
        if not kids:
            return None
        enough = [(u, j) for u, j in kids if self._N[u] >= self.min_visits] or kids
        val, _, j, u = min((round(self._value(u), 9), -int(self._N[u]), j, u) for u, j in enough)
        return u, j, val

    # -- realisation
    def _realise(self, view, order: list[int]) -> list[int]:
        """Primitive actions of ``order`` from the robot's cell: the exact layered shortest path on the
        actual floor (objects moved by missed tosses included)."""
        from tidyplan.study.closed_loop import residual_scenario
        from tidyplan.model.world import World
        from tidyplan.planners.mcts.jobs import refine_order

        self.realisations += 1
        if view.objects_moved:
            res, keep = residual_scenario(view)
            back = {o: r for r, o in enumerate(keep)}
            try:
                _, acts = refine_order(World.from_scenario(res), [back[j] for j in order], int(view.cell), 0)
            except ValueError as exc:
                raise InvalidPlanError(0, "-", str(exc), "mcts") from exc
            return [a if a < PICK0 else PICK0 + keep[a - PICK0] for a in acts]
        done = 0
        for i in np.flatnonzero(view.status == 2):
            done |= 1 << int(i)
        try:
            return refine_order(self.world, order, int(view.cell), done)[1]
        except ValueError as exc:
            raise InvalidPlanError(0, "-", str(exc), "mcts") from exc

    def _carry_action(self, view) -> int:
        """While carrying after a slip: one step down the carry field to the receptacle, or place."""
        w = self.world
        i = int(view.carried)
        free = self._floor(view)
        _, _, distG, parG = floor_fields(free, view.obj_cell.astype(np.int64), w.obj_toss, w.obj_rec, w.rec_cell,
                                         w.width, w.height, w.reach, i)
        cell = int(view.cell)
        if not distG[cell] < np.inf:
            raise InvalidPlanError(0, "place", "the carried object's receptacle cannot be reached", "mcts")
        p = int(parG[cell])
        return PLACE if p == -1 else int(move_code(w.width, cell, p))

    def _floor(self, view) -> np.ndarray:
        free = self.world.static_free.copy()
        free[view.obj_cell[view.status == 0]] = False
        return free


__all__ = ["OpenLoopController", "open_loop_search", "sample_job", "floor_fields", "nearest_job", "move_code"]
