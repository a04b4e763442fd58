"""The fleet leaf model of ``mcts`` (SPEC 9, issue 21 item 4): UCT on the one engine
(``tidyplan.search.tree``) over the event-driven joint tree of a fleet's execution.

A node is a point of the path layer's execution (``tidyplan.fleet.baseline.Run``, open ended)
where one robot, the next to become idle, needs its next job; its edges are that robot's choices
(``tidyplan.fleet.exact.choices``: an unclaimed object, a receptacle of what it carries, or
stopping). The execution runs on to the next such decision, so the tree is the exact reference's
tree, searched by UCT instead of branch and bound. Edges cost nothing: a leaf's value is the judged
objective (``makespan`` or ``t_sum``) of its **rollout**, the rest of the execution with every
robot following the fleet greedy's rule (the nearest claimable object on the floor of that
instant while its basket has room, then its receptacles, nearest first). The execution states are
Python objects, so the driver values each leaf itself between the engine's ``descend`` and
``finish`` (as ``tidyplan.search.tree`` allows) and lists each new node's candidates, in the
rollout's order (its choice first); the jitted hooks only say which nodes are terminal.

Every rollout is a complete plan, judged; the best one seen is the result, and the fleet greedy's
own plan (SPEC 9's baseline, re-ranked where it deadlocks) is the floor. One iteration is one UCT
iteration that executes something (descent, one execution step, one rollout, its judgement, the
back-up); descents that end on a complete plan already valued are backed up too but not counted
(at most ``REVISITS`` per iteration).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional

import numba as nb
import numpy as np

from tidyplan.budget import BudgetMeter
from tidyplan.errors import PlannerRefusedError, TidyplanError
from tidyplan.fleet.baseline import Run, fleet_baseline
from tidyplan.fleet.bound import fleet_lower_bound
from tidyplan.fleet.exact import choices
from tidyplan.fleet.judge import FleetResult, judge
from tidyplan.fleet.plan import FleetPlan, Place, Wait
from tidyplan.fleet.sipp import key as ns
from tidyplan.fleet.world import FleetWorld
from tidyplan.model.paths import nearest_reach_cells
from tidyplan.search.tree import Tree, descend, finish, leaf_model, set_candidates, start


#: descents per iteration that may end on a terminal leaf already valued (a complete plan: no
#: execution, no judgement) before the iteration gives up
REVISITS = 256


class FleetModel(NamedTuple):
    """``term[v]`` is 1 where node ``v`` ends the descent (a complete or failed execution)."""

    term: np.ndarray


@nb.njit(cache=True)
def _terminal(M, T, v, d):
    return M.term[v] == 1


@nb.njit(cache=True)
def _no_candidates(M, T, v):
    """The driver lists every node's candidates when it creates it: a node reached unlisted is dead."""
    T.nexp[v] = 0
    T.norder[v] = 0


@nb.njit(cache=True)
def _zero(M, T, v, d):
    return 0.0


leaf_model(FleetModel, is_terminal=_terminal, init_node=_no_candidates, leaf_value=_zero)


def _on_floor(run: Run, now: int) -> np.ndarray:
    """The objects still on the floor at instant ``now`` (ns), as ``Run.advance`` sees them."""
    return np.array([not (math.isfinite(t) and ns(t) <= now) for t in run.lifted_at], dtype=bool)


def _delivering(rb) -> bool:
    """The robot's last job was a place (so, by the greedy's rule, it delivers all it carries)."""
    for a in reversed(rb.actions):
        if isinstance(a, Wait) or (isinstance(a, int) and a < 8):
            continue
        return isinstance(a, Place) or a == 8
    return False


def ranked_choices(run: Run, r: int) -> list[Optional[int]]:
    """Robot ``r``'s choices (``tidyplan.fleet.exact.choices``) in the fleet greedy's order of
    preference: while its basket has room and it is not delivering, the objects it reaches
    soonest on the floor of its instant (SPEC 6's ties: seconds to 1e-9, then the lowest index),
    then its receptacles, nearest first; stopping last. Objects it cannot reach now come after
    what it can, by index."""
    rb, wd = run.robots[r], run.fw.world
    opts = choices(run, r)
    objs = [s for s in opts if s is not None and s >= 0]
    recs = [s for s in opts if s is not None and s < 0]
    on_floor = _on_floor(run, ns(rb.t))
    dist, _ = rb.view.fields.get(on_floor, [rb.cell])
    ent = wd.enterable(on_floor)

    def by_time(cells: np.ndarray) -> np.ndarray:
        ds, rcs = nearest_reach_cells(dist, ent, cells, wd.width, wd.height, wd.reach, rb.s)
        return np.where(rcs >= 0, np.round(ds * rb.s, 9), np.inf)

    reachable = False
    if objs:
        k = by_time(wd.obj_cell[np.array(objs, dtype=np.int64)])
        objs = [objs[j] for j in np.lexsort((np.array(objs), k))]
        reachable = bool(np.isfinite(k).any())
    if recs:
        k = by_time(wd.rec_cell[np.array([-1 - s for s in recs], dtype=np.int64)])
        recs = [recs[j] for j in np.argsort(k, kind="stable")]
    first = recs + objs if rb.carried and (_delivering(rb) or not reachable) else objs + recs
    return first + [None] * (None in opts)


def _apply(run: Run, r: int, step: Optional[int]) -> None:
    if step is None:
        run.stop(r)
    else:
        run.add(r, step)


class FleetSearch:
    """UCT over one fleet's joint tree (see the module docstring): the tree, each node's
    execution state, the rollouts and the best judged plan so far."""

    def __init__(self, fw: FleetWorld, who: str = "mcts", c: float = 1.0):
        self.fw, self.who, self.c = fw, who, float(c)
        self.n_rec = len(fw.world.rec_cell)
        self.stop_label = fw.n_objects + self.n_rec
        self.tree = Tree(self.stop_label + 1, keyed=True, capacity=256)
        self.model = FleetModel(np.zeros(self.tree.capacity, np.int64))
        self.states: dict = {}
        self.values: dict = {}  # a terminal node's value (its execution's judged objective)
        self.solved: dict = {}  # per node, its solved children (detached from the tree)
        self.best_plan: Optional[FleetPlan] = None
        self.best: Optional[FleetResult] = None
        self.scale = 1.0  # UCT's cost scale (``fleet_mcts`` sets the floor's objective)
        self.penalty = math.inf  # the value of an execution that fails (``fleet_mcts`` sets it from the floor)
        self.max_depth = 4 * (fw.n_objects + fw.n_robots) + 8
        self.esamp = np.zeros(self.max_depth + 1)
        self.rollouts = 0
        self.failed = 0
        self.root = self.tree.add_root()
        self._node(self.root, Run(fw, who, ranking=tuple(range(fw.n_robots)), open_ended=True))

    def offer(self, plan: FleetPlan) -> Optional[float]:
        """Judge ``plan``; keep it when it is the best so far. Its objective, or None when invalid."""
        res = judge(self.fw, plan, planner=self.who, strict=False)
        if not res.valid:
            return None
        if self.best is None or res.t_total < self.best.t_total - 1e-9:
            self.best_plan, self.best = plan, res
        return res.t_total

    def _label(self, step: Optional[int]) -> int:
        return self.stop_label if step is None else (step if step >= 0 else self.fw.n_objects - 1 - step)

    def _step(self, label: int) -> Optional[int]:
        n = self.fw.n_objects
        return None if label == self.stop_label else (label if label < n else n - 1 - label)

    def _node(self, v: int, run: Run) -> Optional[float]:
        """Advance ``run`` (node ``v``'s state) to its next decision, list ``v``'s candidates and
        return the value of a terminal node (None for a decision)."""
        try:
            r = run.advance()
        except TidyplanError:  # a deadlock no repair resolves, or objects out of every robot's reach
            self.model.term[v] = 1
            self.failed += 1
            self.values[v] = None
            return None
        if r is None:
            self.model.term[v] = 1
            complete = run.done == self.fw.n_objects and not any(rb.carried for rb in run.robots)
            self.values[v] = self.offer(run.plan()) if complete else None
            return self.values[v]
        self.states[v] = (run, r)
        labels = np.array([self._label(s) for s in ranked_choices(run, r)], dtype=np.int64)
        set_candidates(self.tree.T, v, labels, len(labels))
        return None

    def rollout(self, v: int) -> Optional[float]:
        """The fleet greedy's rule from node ``v``'s decision on, judged (None: it fails)."""
        run, r = self.states[v]
        run = run.clone()
        self.rollouts += 1
        try:
            while r is not None:
                _apply(run, r, ranked_choices(run, r)[0])
                r = run.advance()
        except TidyplanError:
            self.failed += 1
            return None
        if run.done < self.fw.n_objects or any(rb.carried for rb in run.robots):
            return None
        return self.offer(run.plan())

    def iterate(self) -> bool:
        """One UCT iteration on the engine: descend, execute the new edge, roll out, back up.
        False when every descent ended on a complete plan already valued (nothing executed)."""
        tree = self.tree
        tree.ensure_free(2)
        if len(self.model.term) < tree.capacity:
            term = np.zeros(tree.capacity, np.int64)
            term[:len(self.model.term)] = self.model.term
            self.model = FleetModel(term)
        T, M = tree.T, self.model
        scale = max(self.scale, 1e-9)
        for _ in range(REVISITS):  # descents that end on a terminal leaf already valued cost no execution
            start(T, M)
            leaf, _, dead = descend(T, M, self.root, self.c, scale, self.max_depth, self.esamp)
            leaf = int(leaf)
            if not (dead or M.term[leaf] == 1):
                break
            value = None if dead else self.values.get(leaf)
            finish(T, M, leaf, self.penalty if value is None else float(value), self.root, self.esamp)
            if dead:
                M.term[leaf] = 1
                self.values[leaf] = None
            self._solved_above(leaf)
        else:
            return False
        if leaf in self.states:  # the root before its first visit, or a node cut by max_depth
            value = self.rollout(leaf)
        else:  # a fresh child: execute its edge, then roll out from its decision
            parent = int(T.parent[leaf])
            run, r = self.states[parent]
            run = run.clone()
            _apply(run, r, self._step(int(T.action[leaf])))
            value = self._node(leaf, run)
            if M.term[leaf] != 1:
                value = self.rollout(leaf)
        finish(T, M, leaf, self.penalty if value is None else float(value), self.root, self.esamp)
        if M.term[leaf] == 1:
            self._solved_above(leaf)
        return True

    def _solved_above(self, v: int) -> None:
        """Node ``v`` is solved (terminal): each ancestor whose candidates are all expanded and
        solved becomes terminal too, valued at its children's best (MCTS-Solver's rule for a
        deterministic single-agent tree). A solved child is detached from its parent's slots, so
        no descent enters a subtree searched to the end (its best plan is kept by ``offer``)."""
        T, term = self.tree.T, self.model.term
        while v != self.root:
            p = int(T.parent[v])
            for j in range(int(T.nexp[p])):  # detach it: UCT no longer selects it (the best plan is kept)
                if T.children[p, T.order[p, j]] == v:
                    T.children[p, T.order[p, j]] = -1
            self.solved.setdefault(p, []).append(v)
            if T.nexp[p] < T.norder[p] or len(self.solved[p]) < T.norder[p]:
                return
            kids = self.solved[p]
            got = [self.values[u] for u in kids if self.values.get(u) is not None]
            term[p] = 1
            self.values[p] = min(got) if got else None
            v = p

    @property
    def exhausted(self) -> bool:
        """The root is solved: the whole tree is searched."""
        return bool(self.model.term[self.root] == 1)


def fleet_mcts(fw: FleetWorld, meter: BudgetMeter, c: float = 1.0, who: str = "mcts"
               ) -> tuple[FleetPlan, FleetResult, dict]:
    """The fleet ``mcts`` plan of ``fw`` (see the module docstring), its judged result and stats.
    The fleet greedy's plan is planned and judged first (the floor); with a seconds budget the
    search stops while one more iteration (the longest so far) still fits, and is skipped (noted in
    ``meter.cut``) when the floor used the budget. Raises the floor's error when neither the floor
    nor any rollout gives a valid plan."""
    clock = meter.clock
    t = clock()
    floor_error: Optional[Exception] = None
    try:
        floor_plan = fleet_baseline(fw, who=who)
    except (PlannerRefusedError, TidyplanError) as exc:
        floor_error, floor_plan = exc, None
    greedy_s = clock() - t
    search = FleetSearch(fw, who, c)
    stats: dict = {"chosen": "greedy", "greedy_t_total": None}
    if floor_plan is not None:
        got = search.offer(floor_plan)
        if got is None:
            floor_error = judge(fw, floor_plan, planner=who, strict=False).violation
        stats["greedy_t_total"] = got
    top = search.best.t_total if search.best is not None else None
    lb = fleet_lower_bound(fw, quick=True).for_objective(fw.objective)
    # values are judged objectives, normalised by the floor's (as the single-robot tree divides by
    # the root's estimated cost to go)
    search.scale = top if top is not None and top > 0 else max(lb, 1.0)
    search.penalty = (top if top is not None else max(lb, 1.0)) + search.scale  # a failed execution
    it_s = greedy_s  # one iteration's seconds, about (its rollout is an execution like greedy's)
    if fw.n_objects and (meter.exhausted() or meter.remaining() < 1.3 * greedy_s):
        meter.cut("the search (the greedy floor used the budget)")
    else:
        while not meter.exhausted() and fw.n_objects:
            if meter.deadline is not None and meter.remaining() < 1.2 * it_s + 0.01:
                meter.cut("the rest of the search (one more iteration would not fit)")
                break
            t = clock()
            executed = search.iterate()
            it_s = max(it_s, clock() - t) if meter.deadline is not None else it_s
            meter.tick()
            if search.exhausted:
                stats["searched_whole_tree"] = True
                break
    if search.best is None:
        if floor_error is not None:
            raise floor_error
        raise PlannerRefusedError(f"{who}: no valid fleet plan found; try collisions: ignore")
    if search.best_plan is not floor_plan:
        stats["chosen"] = "search"
    stats.update(iterations=meter.iterations, nodes=search.tree.size, rollouts=search.rollouts,
                 failed_executions=search.failed)
    return search.best_plan, search.best, stats
