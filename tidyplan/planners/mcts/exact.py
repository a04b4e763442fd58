"""The exact path of ``mcts``: receding-horizon UCT on the exact job tables, and closed-loop control.

``ExactSearch`` is what ``MCTSPlanner`` runs with ``model="exact"``: job tables per done mask
(``jobs``), the one search tree with the exact leaf model (``tree``), the shared anytime loop
(``search.SearchDriver``), the committed order realised by the layered shortest path
(``refine_order``). ``plan_jobs`` / ``plan_primitive`` make a whole plan; ``act`` is one closed-loop
decision with the tree kept between calls (``ExactController``).
"""

from __future__ import annotations

import math
import time
from typing import Optional

import numpy as np

from tidyplan.errors import PlannerRefusedError
from tidyplan.model.mdp import State
from tidyplan.model.simulate import simulate
from tidyplan.planners.base import Budget, BudgetMeter
from tidyplan.planners.mcts.costs import SAFETY, calibrate, exact_bytes, fields_cells, port_model_cells
from tidyplan.planners.mcts.fallback import FallbackPlan, fallback_plan
from tidyplan.planners.mcts.jobs import JobTables, refine_order
from tidyplan.planners.mcts.policies import CALLABLE, GREEDY, ORDERING, complete, complete_into, parse_rollout
from tidyplan.planners.mcts.ports import PortModel, leaf_args
from tidyplan.planners.mcts.search import SearchDriver
from tidyplan.planners.mcts.tree import JOBS, PRIMITIVE, exact_model, exact_tree, root_children
from tidyplan.search.evaluate import evaluator_for
from tidyplan.search.tree import Tree, descend, finish, run, start
from tidyplan.planners.policy import ReplanController

MAX_TABLE_BYTES = 1 << 29       # job tables past 512 MiB: primitive mode refuses, jobs mode stops searching
EXACT_MAX_OBJECTS = 20          # the exact model's done masks index a dense slot array of 2**n


class ExactSearch(SearchDriver):
    """The exact path's runtime of one planner on one MDP: job tables, tree, leaf model, counters."""

    def __init__(self, planner, mdp, meter: Optional[BudgetMeter] = None, rate: float = 1e-8):
        planner._check(mdp.world)
        super().__init__(planner, mdp, meter if meter is not None else Budget(iterations=1).start())
        self.rate = rate
        n = self.n
        if n > EXACT_MAX_OBJECTS:
            raise PlannerRefusedError(
                f"mcts: the exact model (job tables over 2**n done masks, about {(1 << n) * 8 / 2**20:.0f} MiB "
                f"before any costs) takes at most {EXACT_MAX_OBJECTS} objects, this instance has {n}; use "
                "model='static' (mode='jobs') or 'ordering'")
        self.primitive = planner.mode == "primitive"
        self.tables = JobTables(mdp, primitive=self.primitive)
        est = self.tables.bytes_per_slot * (1 << n)
        if self.primitive and est > MAX_TABLE_BYTES:
            raise PlannerRefusedError(
                f"mcts primitive mode: tables for every done mask would take {est / 2**20:.0f} MiB "
                f"({self.world.n_cells} cells x {n} objects); use mode='jobs'")
        self.rollout = parse_rollout(planner._rollout_spec("exact"))
        pm = None
        if self.rollout.kind == ORDERING:  # leaf values from the port model (ordering construction)
            est = SAFETY * rate * port_model_cells(self.world, planner.k_near)
            if self.meter.remaining() < 2.0 * est:
                self.meter.cut(f"ordering rollout: the port model (about {est:.2g} s) does not fit; greedy leaves")
                self.rollout = parse_rollout("greedy")
            else:
                pm = PortModel.build(self.world, evaluator_for(mdp).comp, planner.k_near)
        self.S = leaf_args(pm, self.tables.cand, int(self.world.start), n)
        self.mode_code = PRIMITIVE if self.primitive else JOBS
        self.A = 9 + n if self.primitive else n
        self.full = (1 << n) - 1
        self.max_depth = planner.max_depth if planner.max_depth is not None else (40 if self.primitive else n)
        self.KA = mdp.kernel_args
        self.need_slots = (self.A + 1) * (n + 1)   # most new done masks one iteration can touch
        room = min(MAX_TABLE_BYTES, planner.max_memory - exact_bytes(self.world, self.primitive)[0])
        self.max_slots = max(1, int(room) // max(self.tables.bytes_per_slot, 1))
        n_place = int(n - self.world.obj_toss.sum())
        # seconds of one layered refinement of a whole order (a full field per handling event)
        self.refine_est = SAFETY * rate * fields_cells(self.world, n + n_place)
        # fixed cost of a decision before its search (first: the root's rows and a greedy completion)
        self.decision_est = SAFETY * rate * fields_cells(self.world, 2 * (n + n * (n + 1) // 2))
        self.tree: Optional[Tree] = None
        self.root = -1
        self.reranked = 0
        self.pending: list[tuple[State, int]] = []

    # -- states ------------------------------------------------------------------------------------
    def _key(self, s: State) -> int:
        """Node cell code of a state: candidate index (jobs) or the cell itself (primitive)."""
        return int(s.cell) if self.primitive else int(self.tables.cell2k[s.cell])

    def _state(self, v: int) -> State:
        t = self.tree
        cell = int(t.cell[v]) if self.primitive else int(self.tables.cand[t.cell[v]])
        return State(cell, int(t.done[v]), int(t.carried[v]))

    def _set_root(self, s: State) -> None:
        """Make ``s`` the root, keeping the subtree when ``s`` is a child of the current root."""
        t = self.tree
        if t is not None and self.root >= 0 and self.p.reuse_tree:
            key = (self._key(s), s.done, s.carried)
            for a in range(self.A):
                u = int(t.children[self.root, a])
                if u >= 0 and (int(t.cell[u]), int(t.done[u]), int(t.carried[u])) == key:
                    self.root = t.reuse(u, self.p.reuse_max_nodes)
                    self.reused_nodes += t.size
                    return
        self.tree = exact_tree(self.A)
        self.root = self.tree.add_root(-1, ints=(self._key(s), s.done, s.carried))
        self.nodes_created += 1

    # -- one decision ------------------------------------------------------------------------------
    def search(self, iterations: Optional[int], deadline: Optional[float], clock) -> int:
        """Grow the tree at the root until the iteration budget or the deadline; return iterations run.
        Stops early (and says so in ``self.capped``) when the job tables reach ``MAX_TABLE_BYTES``."""
        t, tab = self.tree, self.tables
        k, done, carried = int(t.cell[self.root]), int(t.done[self.root]), int(t.carried[self.root])
        if not self._room():
            return 0
        scale = complete(tab.args, k, done, carried, GREEDY, self.rng)
        scale = scale if 0.0 < scale < math.inf else 1.0
        return self.grow(iterations, deadline, clock, lambda k: self._chunk(k, scale))

    def _chunk(self, chunk: int, scale: float) -> int:
        """Up to ``chunk`` iterations (0 once the job tables are capped)."""
        t, tab = self.tree, self.tables
        t.ensure_free(chunk + 2)
        if not self._room():
            return 0
        before = t.size
        if self.rollout.kind == CALLABLE:
            did = self._chunk_callable(chunk, scale)
        else:
            did = int(run(t.T, self._model(), self.root, chunk, self.p.c, scale, self.max_depth))
        self.nodes_created += t.size - before
        return did

    def _model(self):
        """The exact leaf model on the job tables as they stand (they grow between chunks)."""
        kind, const = self.rollout.kind, self.rollout.value
        return exact_model(self.tables.args, self.KA, self.mode_code, kind, const, self.full, self.need_slots,
                           self.rng, self.S if kind == ORDERING else None)

    def _room(self) -> bool:
        """Make room in the job tables for one more iteration; False once the memory cap is hit."""
        tab = self.tables
        all_slots = 1 << self.n
        if tab.capacity - tab.used >= self.need_slots or tab.capacity >= all_slots:
            return True
        limit = self.max_slots
        if tab.capacity >= limit:
            self.capped = True
            return False
        tab.grow(min(limit, max(tab.used + self.need_slots, 2 * tab.capacity)))
        return True

    def _chunk_callable(self, chunk: int, scale: float) -> int:
        t = self.tree
        fn = self.rollout.fn
        esamp = np.zeros(self.max_depth + 1)
        for it in range(chunk):
            M = self._model()
            if not self._room() or not start(t.T, M):
                return it
            leaf, _, dead = descend(t.T, M, self.root, self.p.c, scale, self.max_depth, esamp)
            value = math.inf if dead else 0.0
            if not dead and int(t.done[leaf]) != self.full:
                value = float(fn(self.mdp, self._state(leaf)))
                self.rollout_calls += 1
            finish(t.T, M, leaf, value, self.root, esamp)
        return chunk

    def best_action(self, origin: Optional[tuple[int, int, list[int]]] = None) -> int:
        """The root action with the least cost found (then most visits, then lowest code).

        In jobs mode, with ``origin`` = (cell, done mask, jobs committed since), root actions within
        ``rerank`` of the least model cost are re-ranked by the refined seconds, from ``origin``, of
        the committed jobs + the action + the child's best continuation: the job model fixes each
        job's end cell, the refinement does not."""
        t, root = self.tree, self.root
        cands = []
        for a in t.order[root, : max(int(t.nexp[root]), 0)]:
            u = int(t.children[root, a])
            if u < 0 or t.N[u] == 0:
                continue
            cands.append((round(float(t.edge[u] + t.best[u]), 9), -int(t.N[u]), int(a), u))
        if not cands:  # unsearched root: the first action in expansion order
            if t.nexp[root] < 0 or t.norder[root] == 0:
                raise RuntimeError("mcts: no doable action at the root (infeasible instance?)")
            return int(t.order[root, 0])
        cands.sort()
        near = [c for c in cands if c[0] <= cands[0][0] * (1.0 + self.p.rerank) + 1e-9]
        if self.primitive or origin is None or self.p.rerank <= 0 or len(near) < 2:
            return cands[0][2]
        if self.meter.remaining() < self.refine_est * (len(near) + 1):
            self.meter.cut("rerank: root jobs were committed by model cost (no time to refine each)")
            return cands[0][2]
        cell0, done0, prefix = origin
        scored = []
        for model, negn, a, u in near:
            t_ref, _ = refine_order(self.world, list(prefix) + [a] + self._continuation(u), cell0, done0)
            scored.append((round(t_ref, 9), model, negn, a))
        self.reranked += 1
        return min(scored)[3]

    def _continuation(self, v: int) -> list[int]:
        """Jobs after node ``v`` on its best path in the tree, then the greedy completion."""
        t, tab = self.tree, self.tables
        out: list[int] = []
        while int(t.done[v]) != self.full:
            best = None
            for a in t.order[v, : max(int(t.nexp[v]), 0)]:
                u = int(t.children[v, a])
                if u >= 0 and t.N[u] > 0:
                    key = (float(t.edge[u] + t.best[u]), int(a))
                    if best is None or key < best[0]:
                        best = (key, u)
            if best is None:
                tail = np.empty(self.n, dtype=np.int64)
                complete_into(tab.args, int(t.cell[v]), int(t.done[v]), -1, GREEDY, self.rng, tail)
                return out + [int(j) for j in tail if j >= 0]
            v = best[1]
            out.append(int(t.action[v]))
        return out

    def _decide(self, s: State, iterations: Optional[int], deadline: Optional[float], clock,
                origin: Optional[tuple[int, int, list[int]]] = None) -> int:
        self._set_root(s)
        self.decisions += 1
        t = self.tree
        if t.nexp[self.root] < 0:  # list the root's doable actions (one iteration)
            self.search(1, None, clock)
            iterations = None if iterations is None else iterations - 1
        if t.norder[self.root] > 1 and (iterations is None or iterations > 0):
            self.search(iterations, deadline, clock)
        return self.best_action(origin)

    # -- receding horizon over jobs ---------------------------------------------------------------------
    def plan_jobs(self, fb: FallbackPlan) -> tuple[list[int], dict, float]:
        """(actions, stats, exact seconds of the actions) of the receding-horizon search over jobs."""
        world, tab, meter = self.world, self.tables, self.meter
        s = State(int(world.start), 0, -1)
        actions: list[int] = []
        order: list[int] = []
        t_model = 0.0
        root_stats = None
        reserve = self.refine_est if self.p.refine else 0.0
        finished_by = 0
        while s.done != self.full:
            left = self.n - bin(s.done).count("1")
            if meter.deadline is not None and meter.remaining() < self.decision_est + reserve:
                tail = self._fallback_from(s)
                if tail is not None:  # no time for another decision: the fallback finishes the plan
                    actions += tail.actions
                    order += tail.order
                    t_model += tail.seconds
                    finished_by = len(tail.order)
                    meter.cut(f"search: the nearest-first fallback made the last {finished_by} of {self.n} job decisions")
                    break
            t_dec = meter.clock()
            searched = self.search_s
            deadline = self.deadline(left, reserve)
            a = self._decide(s, meter.budget.iterations, deadline, meter.clock,
                             (int(world.start), 0, order) if self.p.refine else None)
            if root_stats is None:
                root_stats = [{"job": r["action"], **{k: v for k, v in r.items() if k != "action"}}
                              for r in root_children(self.tree, self.root)]
            acts, end, sec = tab.job_actions(s.cell, s.done, a)
            actions += acts
            order.append(a)
            t_model += sec
            s = State(int(end), s.done | (1 << a), -1)
            self._follow(a, s)
            if meter.deadline is not None:  # what this decision cost besides its search: the next one's estimate
                self.decision_est = SAFETY * max(0.0, meter.clock() - t_dec - (self.search_s - searched))
        stats = {"order": order, "t_model": t_model, "root": root_stats or [], "fallback_decisions": finished_by}
        cost = t_model
        if self.p.refine and order:
            if meter.deadline is not None and meter.remaining() < self.refine_est / SAFETY:
                meter.cut("refine: the committed order was not realised by the layered shortest path")
            else:
                t_ref, acts = refine_order(world, order)
                stats["t_refined"] = t_ref
                if t_ref <= t_model + 1e-9:
                    actions, cost = acts, t_ref
        return actions, stats, cost

    def _fallback_from(self, s: State) -> Optional[FallbackPlan]:
        """The nearest-first fallback from state ``s`` (None if it cannot finish from there)."""
        on = np.array([((s.done >> j) & 1) == 0 and j != s.carried for j in range(self.n)], dtype=np.bool_)
        tail = fallback_plan(self.world, self.meter.clock, on, int(s.cell), int(s.carried))
        return tail if math.isfinite(tail.seconds) else None

    def _follow(self, a: int, s: State) -> None:
        """Keep the tree pointer on the committed child so that the next ``_set_root`` can reuse it."""
        t = self.tree
        u = int(t.children[self.root, a])
        if u < 0:  # never expanded (e.g. zero budget): the next decision starts a fresh tree
            self.tree, self.root = None, -1

    # -- receding horizon over primitive actions ------------------------------------------------------
    def plan_primitive(self, fb: FallbackPlan) -> tuple[list[int], dict, float]:
        mdp, meter = self.mdp, self.meter
        s = mdp.initial_state
        actions: list[int] = []
        root_stats = None
        cap = 20 * (self.world.width + self.world.height) * (self.n + 1)
        fallback = False
        step_est = 0.0
        while not mdp.is_terminal(s):
            if len(actions) >= cap:  # a livelock guard; finish with the greedy jobs policy, and say so
                fallback = True
                actions += self._finish_greedy(s)
                break
            if meter.deadline is not None and meter.remaining() < SAFETY * (step_est + fb.elapsed_s):
                tail = self._fallback_from(s)
                if tail is not None:
                    actions += tail.actions
                    meter.cut(f"primitive search: the nearest-first fallback finished the plan after {len(actions) - len(tail.actions)} actions")
                    break
            t_step = meter.clock()
            searched = self.search_s
            deadline = self.deadline(self._steps_left(s))
            a = self._decide(s, meter.budget.iterations, deadline, meter.clock)
            if root_stats is None:
                root_stats = root_children(self.tree, self.root)
            s, _ = mdp.step(s, a)
            actions.append(a)
            self._follow(a, s)
            if meter.deadline is not None:
                step_est = max(0.0, meter.clock() - t_step - (self.search_s - searched))
        return actions, {"root": root_stats or [], "fallback_greedy": fallback}, float(simulate(self.world, actions).t_total)

    def _steps_left(self, s: State) -> int:
        """Rough count of primitive decisions still to make: the greedy completion's moves + handlings."""
        togo = complete(self.tables.args, int(s.cell), int(s.done), int(s.carried), GREEDY, self.rng)
        if not math.isfinite(togo):
            return 1
        return max(1, int(togo / self.world.s_per_cell) + 2 * self.n)

    def _finish_greedy(self, s: State) -> list[int]:
        tab = self.tables
        acts: list[int] = []
        cell, done = s.cell, s.done
        if s.carried >= 0:
            more, cell, _ = tab.place_actions(cell, done, s.carried)
            acts += more
            done |= 1 << s.carried
        while done != self.full:
            best = None
            for i in range(self.n):
                if (done >> i) & 1:
                    continue
                try:
                    more, end, sec = tab.job_actions(cell, done, i)
                except ValueError:
                    continue
                if best is None or sec < best[0]:
                    best = (sec, i, more, end)
            _, i, more, cell = best
            acts += more
            done |= 1 << i
        return acts

    # -- closed loop ---------------------------------------------------------------------------------
    def act(self, s: State, budget: Budget) -> int:
        deadline = self.meter.deadline
        if self.primitive:
            a = self._decide(s, budget.iterations, deadline, budget.clock)
            self._follow(a, self.mdp.step(s, a)[0])
            return a
        if self.pending and self.pending[0][0] == s:
            return self._pop()
        tab = self.tables
        if s.carried >= 0:
            acts, _, _ = tab.place_actions(s.cell, s.done, s.carried)
        else:
            a = self._decide(s, budget.iterations, deadline, budget.clock,
                             (s.cell, s.done, []) if self.p.refine else None)
            acts, end, _ = tab.job_actions(s.cell, s.done, a)
            self._follow(a, State(int(end), s.done | (1 << a), -1))
        self.pending = []
        x = s
        for b in acts:
            self.pending.append((x, int(b)))
            x, _ = self.mdp.step(x, b)
        return self._pop()

    def _pop(self) -> int:
        return self.pending.pop(0)[1]

    def counters(self) -> dict:
        return {**super().counters(), "reranked_decisions": self.reranked, "table_slots": self.tables.used,
                "table_capped": self.capped}


class TreeController(ReplanController):
    """The deterministic closed-loop controller of ``mcts`` (``MCTSPlanner.controller`` without noise).

    ``act(state, budget)`` with a bare ``State``: receding-horizon search on the exact model, one
    decision per call in primitive mode and per job in jobs mode (the job's actions are followed
    while the state stays on them); the search tree and the committed actions are kept between
    calls, the chosen subtree reused. ``budget`` (or the controller's) is per call, the setup of the
    first call included. ``act(view)`` with an ``EpisodeView`` (the episode runner): the whole
    refined plan, re-planned after a deviation (``ReplanController``), whose order is refined as a
    whole and so is better than per-job decisions."""

    def __init__(self, planner, mdp, budget: Optional[Budget] = None):
        super().__init__(planner, budget)
        self.mdp = mdp
        self.search: Optional[ExactSearch] = None

    def act(self, view, budget: Optional[Budget] = None) -> int:
        if not isinstance(view, State):
            return super().act(view)
        t0 = time.perf_counter()
        p = self.planner
        budget = p._budget(budget if budget is not None else self.budget, "exact")
        meter = budget.start()  # a seconds budget is per call, the setup of a first call included
        if self.search is None:
            p._check(self.mdp.world)
            p._check_memory(self.mdp.world, "exact")
            self.search = ExactSearch(p, self.mdp, meter, calibrate(self.mdp.world, budget.clock))
        self.search.meter = meter
        decisions = self.search.decisions
        try:
            return self.search.act(State(*(int(v) for v in view)), budget)
        finally:
            self.replans += self.search.decisions - decisions
            self.plan_s += time.perf_counter() - t0
