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

import time
from typing import NamedTuple, Optional

import numba as nb
import numpy as np

from tidyplan.model.actions import PLACE, PICK0
from tidyplan.model.dynamics import sample_step
from tidyplan.errors import InvalidPlanError
from tidyplan.model.paths import DX, DY, dijkstra
from tidyplan.planners.mcts.jobs import reach_cells, floor_fields
from tidyplan.model.rng import rng_next
from tidyplan.search.tree import Tree, leaf_model, run, set_candidates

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
        srcs = reach_cells(obj_cell[j], free, w, h, reach)
        d = np.inf
        for k in range(len(srcs)):
            d = min(d, dist[srcs[k]])
        if d < bd:
            bd = d
            best = j
    return best


# ----------------------------------------------------------------------------- open-loop UCT (a leaf model)
class SampledModel(NamedTuple):
    """Open-loop job prefixes under noise, as a leaf model of ``tidyplan.search.tree``: the world
    tuple ``W``, the dynamics, the decision's floor (``free0``, ``obj_cell0``, ``status0``,
    ``cell0``), its per-iteration copy (``free``, ``obj_cell``, ``status``, ``cell[0]``, ``dead[0]``:
    a job could not be finished) and the planner's RNG. Nodes carry no payload; every edge taken is
    sampled (its seconds go to the tree's ``esum``) and a leaf is valued by the sampled
    nearest-object completion."""

    W: tuple
    dyn: np.ndarray
    free0: np.ndarray
    obj_cell0: np.ndarray
    status0: np.ndarray
    cell0: int
    free: np.ndarray
    obj_cell: np.ndarray
    status: np.ndarray
    cell: np.ndarray
    dead: np.ndarray
    rng: np.ndarray


@nb.njit(cache=True)
def _begin(M, T):
    M.free[:] = M.free0
    M.obj_cell[:] = M.obj_cell0
    M.status[:] = M.status0
    M.cell[0] = M.cell0
    M.dead[0] = False
    return True


@nb.njit(cache=True)
def _terminal(M, T, v, d):
    return M.dead[0] or not np.any(M.status == 0)


@nb.njit(cache=True)
def _init_node(M, T, v):
    """The undone jobs, by index (the state is random: no lookahead to sort by)."""
    undone = np.flatnonzero(M.status == 0)
    set_candidates(T, v, undone, len(undone))


@nb.njit(cache=True, inline="always")
def _sample_edge(W, dyn, free, obj_cell, status, cells, dead, rng, a):
    """``step``: sample job ``a`` on the iteration's floor; its seconds are the edge's cost."""
    cell, sec = sample_job(W, dyn, free, obj_cell, status, cells[0], a, rng)
    cells[0] = cell
    if sec >= PENALTY:
        dead[0] = True
    return sec


# The hooks are one-line adapters passing fields straight to a kernel (why: see ``mcts/tree.py``).
@nb.njit(cache=True)
def _step(M, T, u, d):
    return _sample_edge(M.W, M.dyn, M.free, M.obj_cell, M.status, M.cell, M.dead, M.rng, T.action[u])


@nb.njit(cache=True, inline="always")
def _nearest_rollout(W, dyn, free, obj_cell, status, cell, rng):
    """``leaf_value``: nearest object first, sampled."""
    tail = 0.0
    while tail < PENALTY:
        j = nearest_job(W, free, obj_cell, status, cell)
        if j < 0:
            if np.any(status == 0):
                tail += PENALTY
            break
        cell, sec = sample_job(W, dyn, free, obj_cell, status, cell, j, rng)
        tail += sec
    return tail


@nb.njit(cache=True)
def _leaf(M, T, v, d):
    return _nearest_rollout(M.W, M.dyn, M.free, M.obj_cell, M.status, M.cell[0], M.rng)


leaf_model(SampledModel, begin=_begin, is_terminal=_terminal, init_node=_init_node, step=_step, leaf_value=_leaf)


def sampled_model(W: tuple, dyn: np.ndarray, free, obj_cell, status, cell: int, rng: np.ndarray) -> SampledModel:
    """The leaf model of one decision at the floor (``free``, ``obj_cell``, ``status``, ``cell``)."""
    return SampledModel(W, dyn, free, obj_cell, status, int(cell), free.copy(), obj_cell.copy(), status.copy(),
                        np.array([int(cell)], dtype=np.int64), np.zeros(1, dtype=np.bool_), rng)


def open_loop_search(tree: Tree, M: SampledModel, iterations: int, c_uct: float) -> int:
    """``iterations`` more open-loop UCT iterations at the tree's root (node 0), values normalised by
    the root's running mean; chunks of one search grow the same tree as one call. Returns the nodes
    in use."""
    tree.ensure_free(int(iterations) + 2)
    run(tree.T, M, 0, int(iterations), float(c_uct), 0.0, max(len(M.status0), 1))
    return tree.size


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
        self.tree = Tree(max(world.n_objects, 1), keyed=True, capacity=self.iterations + 2)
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

    def act(self, view, budget=None) -> int:
        """The next primitive action; ``budget`` (iterations and/or seconds per job decision) overrides
        the controller's for this call."""
        t0 = time.perf_counter()
        keep = (self.iterations, self.seconds, self.clock)
        if budget is not None:
            self.iterations = keep[0] if budget.iterations is None else max(1, int(budget.iterations))
            self.seconds, self.clock = budget.seconds, budget.clock
        try:
            a = self._act(view)
        finally:
            self.iterations, self.seconds, self.clock = keep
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
        M = sampled_model(self.W, self.dyn, free, obj_cell, status, cell, self.rng)
        self.tree.add_root(fresh=True)
        if self.seconds is None:
            return open_loop_search(self.tree, M, self.iterations, self.c)
        t0 = self.clock()
        deadline = t0 + self.seconds
        size, ran, chunk = 0, 0, 4
        while ran < self.iterations:
            k = min(chunk, self.iterations - ran)
            size = open_loop_search(self.tree, M, k, self.c)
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
        t = self.tree
        N = t.N
        own = t.esum[u] / N[u]
        kids = [int(x) for x in t.children[u] if x >= 0 and N[x] >= self.min_visits]
        if not kids:
            return float(t.W[u] / N[u])
        return float(own + min(self._value(x) for x in kids))

    def _best_child(self, v: int, jobs: list[int]):
        """(node, job, value) of ``v``'s child with the least ``_value`` (ties: more visits, lower job);
        only children with ``min_visits`` samples compete unless none has them."""
        t = self.tree
        kids = [(int(t.children[v, j]), j) for j in jobs if t.children[v, j] >= 0]
        kids = [(u, j) for u, j in kids if t.N[u] > 0]
        if not kids:
            return None
        enough = [(u, j) for u, j in kids if t.N[u] >= self.min_visits] or kids
        val, _, j, u = min((round(self._value(u), 9), -int(t.N[u]), j, u) for u, j in enough)
        return u, j, val

    # -- realisation
    def _realise(self, view, order: list[int]) -> list[int]:
        """Primitive actions of ``order`` from the robot's cell: the exact layered shortest path on the
        actual floor (objects moved by missed tosses included)."""
        from tidyplan.model.observation import residual_scenario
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


__all__ = ["OpenLoopController", "SampledModel", "sampled_model", "open_loop_search", "sample_job", "floor_fields", "nearest_job", "move_code"]
