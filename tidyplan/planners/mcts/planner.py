"""``mcts``: UCT over jobs (macro actions), exact on small floors, on a static port model at scale.

Job mode searches over *jobs* (toss object i / place object i): the robot drives to a cell reaching the
object, picks it and, for a place object, carries it to its receptacle. ``plan`` is receding-horizon: at
each decision it searches, commits a root job, advances and keeps the chosen subtree (bounded reuse).
Two cost models (``model``):

* ``"exact"`` (small instances): job costs from reverse distance fields cached per done mask
  (``tidyplan.planners.mcts.jobs``), a flat-array tree over (cell, done mask) states (``tidyplan.planners.mcts.tree``), and
  the committed order realised by a layered shortest path (``refine_order``);
* ``"static"`` (large floors, many objects): jobs priced on the ordering module's static port model,
  a tree over order prefixes (``tidyplan.planners.mcts.porttree``, driven by ``tidyplan.planners.mcts.scale``), and the
  committed order evaluated exactly at the end.

Primitive mode runs UCT over the 8 moves + pick/place of ``CleanupMDP.step`` (small grids only), to show
what the macro actions buy. See docs/mcts.md.

Example::

    planner = MCTSPlanner(seed=1)
    plan = planner.plan(mdp, Budget(iterations=20_000))     # iterations per decision
    action = planner.act(mdp.initial_state, Budget(iterations=2_000), mdp=mdp)   # closed loop
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, ClassVar, Optional

import numpy as np

from tidyplan.errors import PlannerRefusedError
from tidyplan.model.mdp import State
from tidyplan.planners.mcts.costs import (SAFETY, calibrate, exact_bytes, fallback_bytes, fields_cells, max_ports, port_model_cells,
                          static_bytes)
from tidyplan.planners.mcts.fallback import FallbackPlan, fallback_plan
from tidyplan.planners.mcts.jobs import JobTables, refine_order
from tidyplan.planners.mcts.policies import CALLABLE, GREEDY, ORDERING, complete, complete_into, parse_rollout
from tidyplan.planners.mcts.ports import PortModel, leaf_args
from tidyplan.planners.mcts.scale import PortSearch
from tidyplan.planners.mcts.tree import JOBS, PRIMITIVE, Tree, backup, descend, run_chunk, run_chunk_ports
from tidyplan.search.evaluate import evaluator_for
from tidyplan.model.simulate import simulate
from tidyplan.planners.base import Budget, BudgetMeter, Plan, Planner, register_planner

CHUNK = 512                     # iterations per jitted call (the seconds budget is checked between calls)
MAX_TABLE_BYTES = 1 << 29       # job tables past 512 MiB: primitive mode refuses, jobs mode stops searching
EXACT_MAX_OBJECTS = 20          # the exact model's done masks index a dense slot array of 2**n


@register_planner("mcts")
@dataclass
class MCTSPlanner(Planner):
    """Monte Carlo tree search (UCT) over job orders: exact job costs on small floors, a static port model at scale.

    Parameters:

    c: exploration constant; values are divided by the root's estimated cost to go, so ``c`` is
       relative to the plan's own time scale.
    max_depth: tree depth limit below the root (None: jobs = no limit, primitive = 40 actions).
    rollout: leaf estimate, "greedy" | "ordering" | "random" | seconds (a number) |
       ``f(mdp, state) -> seconds`` | an object with ``estimate_value(mdp, state)``; "auto" =
       "greedy" on the exact model, "ordering" on the static one.
    seed: RNG seed (random rollouts); a fixed seed gives the same plan.
    reuse_tree / reuse_max_nodes: keep the chosen child's subtree between decisions, at most that
       many nodes (breadth first).
    mode: "jobs" (macro actions) or "primitive" (moves + pick/place; small grids).
    model: "exact" (job tables per done mask), "static" (the ordering module's port model, then an
       exact evaluation of the committed order) or "auto" (exact while ``2**n * n * cells`` is at
       most ``exact_max_work`` and n <= 20, and always in primitive mode).
    refine: realise the committed job order by the exact layered shortest path (exact model).
    rerank: with ``refine``, root jobs whose model cost is within this fraction of the best are
       compared by refined seconds before committing (0 = commit by model cost alone; exact model).
    width: children per node on the static model (the jobs with the least detour).
    k_near: nearest objects per object whose port distances are exact (static model).
    max_objects: refuse instances with more objects (None: no limit).
    stochastic_iterations: open-loop iterations per job decision of ``controller`` under noise when
       the budget is the default one (an explicit ``Budget.iterations`` is used as given).
    stochastic_max_objects: past this many objects ``controller`` re-plans the deterministic plan
       after each deviation (``ReplanController``) instead of sampling.
    max_memory: bytes; an instance whose model (job tables, port distances, search fields) would
       take more is refused up front with ``PlannerRefusedError``.

    Budget: ``iterations`` per decision and/or ``seconds`` for the whole ``plan``, setup included
    (split over the decisions, earlier ones getting more), or per ``act`` call / per job decision of
    ``controller``. ``plan(mdp)`` (``None``, the only default sentinel) means 20k iterations per
    decision on the exact model and ``static_budget`` (2 s in all) on the static one. With
    ``seconds`` the plan is returned by ``seconds + grace_seconds(seconds)``: a nearest-first
    fallback plan is made first and every later step runs only if its estimated cost fits;
    ``stats["budget"]["cut"]`` says what was skipped.
    """

    c: float = 1.0
    max_depth: Optional[int] = None
    rollout: Any = "auto"
    seed: int = 0
    reuse_tree: bool = True
    reuse_max_nodes: int = 200_000
    mode: str = "jobs"
    model: str = "auto"
    exact_max_work: float = 2e6
    refine: bool = True
    rerank: float = 0.02
    width: int = 8
    k_near: int = 12
    max_objects: Optional[int] = None
    stochastic_iterations: int = 300
    stochastic_max_objects: int = 10
    max_memory: float = 2e9

    iteration_means: ClassVar[str] = ("one UCT iteration (select, expand, leaf value, back-up); "
                                      "Budget.iterations is per decision")
    default_budget: ClassVar[Budget] = Budget(iterations=20_000)
    spends_budget: ClassVar[bool] = True
    static_budget: ClassVar[Budget] = Budget(seconds=2.0)

    # -- public API ------------------------------------------------------------------------------
    def plan(self, mdp, budget: Optional[Budget] = None) -> Plan:
        """Receding-horizon plan: search, commit the best root action, advance, until done.

        The nearest-first fallback (``tidyplan.planners.mcts.fallback``) is computed first; with a seconds
        budget every later step runs only when its estimated cost fits in what is left
        (``tidyplan.planners.mcts.costs``), and what was skipped is listed in ``stats["budget"]["cut"]``.
        The better of the search's plan and the fallback is returned."""
        t0 = time.perf_counter()
        world = mdp.world
        model = self.model_for(world)
        budget = self._budget(budget, model)
        meter = budget.start()
        self._check(world)
        self._check_memory(world, model)
        fb = fallback_plan(world, budget.clock)
        rate = calibrate(world, budget.clock, 0.01 * (budget.seconds or 0.0))
        if model == "static":
            rollout = parse_rollout(self._rollout_spec(model))
            search = PortSearch(self, mdp, rollout, _rng(self.seed), meter, fb, rate)
            actions, stats, cost = search.plan()
        else:
            search = _Search(self, mdp, meter, rate)
            rollout = search.rollout
            if self.mode == "jobs":
                actions, stats, cost = search.plan_jobs(fb)
            else:
                actions, stats, cost = search.plan_primitive(fb)
            stats["model"] = "exact"
        stats["fallback"] = {"t_total": fb.seconds, "order": fb.order, "used": False}
        if actions is None or fb.seconds < cost - 1e-9:
            actions, cost = fb.actions, fb.seconds
            stats["fallback"]["used"] = True
            if self.mode == "jobs":
                stats["order"] = list(fb.order)  # the order of the plan returned
        meter.tick(search.iterations)
        stats.update(search.counters(), wall_s=time.perf_counter() - t0, budget=meter.report(), t_total=cost,
                     mode=self.mode, rollout=rollout.label)
        return Plan(np.array(actions, dtype=np.int64), planner=self.name, optimal=False, stats=stats)

    def controller(self, mdp, budget: Optional[Budget] = None):
        """Closed-loop policy under the scenario's dynamics (docs/mcts.md, "Under noise").

        With noise and at most ``stochastic_max_objects`` objects: open-loop UCT over job orders
        with *sampled* job costs at each job decision (``tidyplan.planners.mcts.stochastic``). Otherwise (no
        noise: nothing to sample, and the refined deterministic plan is better; or too many objects)
        the deterministic plan, re-planned after each deviation (``ReplanController``)."""
        from tidyplan.study.closed_loop import ReplanController
        from tidyplan.planners.mcts.stochastic import OpenLoopController

        if mdp.dynamics.deterministic or mdp.world.n_objects > self.stochastic_max_objects:
            return ReplanController(self, budget)
        self._check(mdp.world)
        iterations = self.stochastic_iterations if budget is None or budget.iterations is None else int(budget.iterations)
        need = (iterations + 2) * (8 * max(mdp.world.n_objects, 1) + 40) + fallback_bytes(mdp.world)
        if need > self.max_memory:
            raise PlannerRefusedError(
                f"mcts controller: {iterations:,} open-loop iterations per decision would take about "
                f"{need / 2**20:,.0f} MiB, over max_memory={self.max_memory:.3g} bytes; lower Budget.iterations "
                "or raise max_memory")
        seconds = None if budget is None else budget.seconds
        clock = time.perf_counter if budget is None else budget.clock
        return OpenLoopController(mdp, iterations, self.c, self.seed, seconds=seconds, clock=clock)

    def model_for(self, world) -> str:
        """The cost model this planner uses on ``world``: "exact" or "static"."""
        if self.model not in ("auto", "exact", "static"):
            raise ValueError(f"model must be 'auto', 'exact' or 'static', not {self.model!r}")
        if self.model != "auto":
            return self.model
        n = world.n_objects
        small = n <= EXACT_MAX_OBJECTS and (1 << n) * n * world.n_cells <= self.exact_max_work
        return "exact" if small or self.mode == "primitive" else "static"

    def _rollout_spec(self, model: str) -> Any:
        if isinstance(self.rollout, str) and self.rollout.lower() == "auto":
            return "ordering" if model == "static" else "greedy"
        return self.rollout

    def _check(self, world) -> None:
        n = world.n_objects
        if self.max_objects is not None and n > self.max_objects:
            raise PlannerRefusedError(f"mcts: {n} objects exceed max_objects={self.max_objects}; use 'ordering' or "
                                      "'greedy', or raise max_objects")
        if self.mode not in ("jobs", "primitive"):
            raise ValueError(f"mode must be 'jobs' or 'primitive', not {self.mode!r}")
        if self.width < 1:
            raise ValueError(f"width must be at least 1, not {self.width}")
        if self.mode == "primitive" and self.model == "static":
            raise ValueError("mode='primitive' needs model='exact' (its leaves use the exact job tables)")

    def act(self, state: State, budget: Optional[Budget] = None, mdp=None) -> int:
        """Closed-loop use: the primitive action to take in ``state``. In jobs mode a job is searched
        only when the gripper is empty and the robot is off the committed job's path; the tree is kept
        between calls while the state follows it. ``mdp`` is needed on the first call (and to switch).
        Exact model only (instances with at most 20 objects)."""
        budget = self._budget(budget, "exact")
        meter = budget.start()  # a seconds budget is per call, the setup of a first call included
        pol = self.__dict__.get("_policy")
        if mdp is not None and (pol is None or pol.mdp is not mdp):
            self._check(mdp.world)
            self._check_memory(mdp.world, "exact")
            pol = _Search(self, mdp, meter, calibrate(mdp.world, budget.clock))
            self.__dict__["_policy"] = pol
        if pol is None:
            raise ValueError("act() needs mdp= on its first call")
        pol.meter = meter
        return pol.act(State(*(int(v) for v in state)), budget)

    def reset(self) -> None:
        """Forget the closed-loop tree and committed actions (the next ``act`` needs ``mdp=``)."""
        self.__dict__.pop("_policy", None)

    def _budget(self, budget: Optional[Budget], model: str = "exact") -> Budget:
        """The budget to plan with: ``budget`` itself, or for None (the only "use the default" sentinel)
        ``static_budget`` on the static model and ``default_budget`` on the exact one. An unlimited
        ``Budget()`` cannot bound an anytime search, so it gets the default too."""
        if budget is None or budget.unlimited:
            return self.static_budget if model == "static" else self.resolve_budget(None)
        return budget

    def _check_memory(self, world, model: str) -> None:
        """Refuse, before allocating anything, an instance whose model would not fit in ``max_memory``."""
        n = world.n_objects
        if model == "static":
            need, what = static_bytes(world, self.width), (
                f"port distances for {n} objects with up to {max_ports(world)} ports each")
        else:
            if n > EXACT_MAX_OBJECTS:
                return  # refused with its own message by _Search
            need, per_slot = exact_bytes(world, self.mode == "primitive")
            if self.mode == "primitive":
                need = max(need, per_slot * (1 << n))
            what = f"job tables over 2**{n} done masks, {per_slot:,} bytes per mask"
        if need > self.max_memory:
            raise PlannerRefusedError(
                f"mcts: the {model} model would take about {need / 2**20:,.0f} MiB ({what}; "
                f"{world.width}x{world.height} floor, reach {world.reach}), over max_memory={self.max_memory:.3g} "
                "bytes; use 'greedy', or raise max_memory")


def _rng(seed: int) -> np.ndarray:
    """The planner's splitmix64 state for a seed."""
    return np.array([(int(seed) * 0x9E3779B97F4A7C15 + 1) % (1 << 64)], dtype=np.uint64)


class _Search:
    """Runtime of one planner on one MDP: job tables, tree, RNG, counters (the policy, in MCTS.jl terms)."""

    def __init__(self, planner: MCTSPlanner, mdp, meter: Optional[BudgetMeter] = None, rate: float = 1e-8):
        planner._check(mdp.world)
        self.p = planner
        self.meter = meter if meter is not None else Budget(iterations=1).start()
        self.rate = rate
        self.mdp = mdp
        self.world = mdp.world
        n = self.world.n_objects
        self.n = n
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
        self.rng = _rng(planner.seed)
        self.KA = mdp.kernel_args
        self.need_slots = (self.A + 1) * (n + 1)   # most new done masks one iteration can touch
        room = min(MAX_TABLE_BYTES, planner.max_memory - exact_bytes(self.world, self.primitive)[0])
        self.max_slots = max(1, int(room) // max(self.tables.bytes_per_slot, 1))
        n_place = int(n - self.world.obj_toss.sum())
        # seconds of one layered refinement of a whole order (a full field per handling event)
        self.refine_est = SAFETY * rate * fields_cells(self.world, n + n_place)
        # fixed cost of a decision before its search (first: the root's rows and a greedy completion)
        self.decision_est = SAFETY * rate * fields_cells(self.world, 2 * (n + n * (n + 1) // 2))
        self.search_s = 0.0
        self.capped = False
        self.tree: Optional[Tree] = None
        self.root = -1
        self.iterations = 0
        self.nodes_created = 0
        self.decisions = 0
        self.reused_nodes = 0
        self.rollout_calls = 0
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
        self.tree = Tree(self.A, 1024)
        self.root = self.tree.add_root(self._key(s), s.done, s.carried)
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
        kind, const = self.rollout.kind, self.rollout.value
        ran = 0
        t_start = clock() if deadline is not None else 0.0
        chunk0 = CHUNK if deadline is None else 4
        while iterations is None or ran < iterations:
            if deadline is not None:
                now = clock()
                if now >= deadline:
                    break
                if ran:  # size the next chunk to about a quarter of the time left
                    per = max(now - t_start, 1e-9) / ran
                    chunk0 = int(min(CHUNK, max(1, 0.25 * (deadline - now) / per)))
            chunk = chunk0 if iterations is None else min(chunk0, iterations - ran)
            t.ensure_free(chunk + 2)
            if not self._room():
                break
            before = t.size
            if kind == CALLABLE:
                did = self._chunk_callable(chunk, scale)
            elif kind == ORDERING:
                did = int(run_chunk_ports(t.T, tab.args, self.KA, self.S, self.root, self.mode_code, chunk, self.p.c,
                                          scale, self.max_depth, self.rng, self.full, self.need_slots))
            else:
                did = int(run_chunk(t.T, tab.args, self.KA, self.root, self.mode_code, chunk, self.p.c, scale,
                                    self.max_depth, kind, const, self.rng, self.full, self.need_slots))
            self.nodes_created += t.size - before
            ran += did
        if deadline is not None:
            self.search_s += clock() - t_start
        self.iterations += ran
        return ran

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
        t, tab = self.tree, self.tables
        fn = self.rollout.fn
        for it in range(chunk):
            if not self._room():
                return it
            leaf, value, needs = descend(t.T, tab.args, self.KA, self.root, self.mode_code, self.p.c, scale,
                                         self.max_depth, CALLABLE, 0.0, self.rng, self.full)
            if needs:
                value = float(fn(self.mdp, self._state(leaf)))
                self.rollout_calls += 1
            backup(t.T, leaf, value, self.root)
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
            deadline = self._deadline(left, reserve)
            a = self._decide(s, meter.budget.iterations, deadline, meter.clock,
                             (int(world.start), 0, order) if self.p.refine else None)
            if root_stats is None:
                root_stats = [{"job": r["action"], **{k: v for k, v in r.items() if k != "action"}}
                              for r in self.tree.root_children(self.root)]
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

    def _deadline(self, left: int, reserve: float = 0.0) -> Optional[float]:
        """Seconds budget split over the decisions still to make: this one gets 2/(left+1) of what is
        left after ``reserve`` (what the steps after the search need)."""
        meter = self.meter
        if meter.deadline is None:
            return None
        now = meter.clock()
        rest = meter.deadline - reserve - now
        return now + max(0.0, rest) * 2.0 / (left + 1)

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
            deadline = self._deadline(self._steps_left(s))
            a = self._decide(s, meter.budget.iterations, deadline, meter.clock)
            if root_stats is None:
                root_stats = self.tree.root_children(self.root)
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
        return {"iterations": self.iterations, "nodes": self.nodes_created, "decisions": self.decisions,
                "reused_nodes": self.reused_nodes, "rollout_calls": self.rollout_calls,
                "reranked_decisions": self.reranked,
                "table_slots": self.tables.used, "table_capped": self.capped}
