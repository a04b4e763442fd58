"""``mcts``: UCT over jobs (macro actions), exact on small floors, on a static port model at scale.

Job mode searches over *jobs* (toss object i / place object i): the robot drives to a cell reaching the
object, picks it and, for a place object, carries it to its receptacle. ``plan`` is receding-horizon: at
each decision it searches, commits a root job, advances and keeps the chosen subtree (bounded reuse).
Two cost models (``model``):

* ``"exact"`` (small instances): job costs from reverse distance fields cached per done mask
  (``tidyplan.planners.mcts.jobs``), the search tree over (cell, done mask) states (leaf model ``tidyplan.planners.mcts.tree``), and
  the committed order realised by a layered shortest path (``refine_order``);
* ``"static"`` (large floors, many objects): jobs priced on the ordering module's static port model,
  a tree over order prefixes (leaf model ``tidyplan.planners.mcts.porttree``, driven by ``tidyplan.planners.mcts.scale``), and the
  committed order evaluated exactly at the end.

Primitive mode runs UCT over the 8 moves + pick/place of ``CleanupMDP.step`` (small grids only), to show
what the macro actions buy. This module holds the parameters and the wiring only: the search is
``tidyplan.search.tree`` (one tree, one kernel set) with the leaf models ``tree`` (exact),
``porttree`` (static) and ``stochastic`` (noise), driven by ``exact.ExactSearch`` and
``scale.PortSearch`` (both ``search.SearchDriver``). See docs/mcts.md.

Fleets (SPEC 9): ``plan_fleet`` runs the fleet leaf model ``tidyplan.planners.mcts.fleet`` (UCT over
the event-driven joint tree, fleet-greedy rollouts; docs/fleets.md); ``plan`` itself stays the
single-robot planner.

Example::

    planner = MCTSPlanner(seed=1)
    plan = planner.plan(mdp, Budget(iterations=20_000))     # iterations per decision
    ctl = planner.controller(mdp, Budget(iterations=2_000))                # closed loop
    action = ctl.act(mdp.initial_state)
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, ClassVar, Optional

import numpy as np

import tidyplan.model.limits as L
import tidyplan.planners.params as P
from tidyplan.budget import MAX_ITERATIONS
from tidyplan.errors import PlannerRefusedError
from tidyplan.planners.base import Budget, Plan, Planner, register_planner
from tidyplan.planners.mcts.costs import calibrate, exact_bytes, fallback_bytes, max_ports, static_bytes
from tidyplan.planners.mcts.exact import EXACT_MAX_OBJECTS, ExactSearch, TreeController
from tidyplan.planners.mcts.fallback import fallback_plan
from tidyplan.planners.mcts.policies import ROLLOUT_FORMS, parse_rollout, rollout_ok
from tidyplan.planners.mcts.scale import PortSearch
from tidyplan.planners.mcts.search import planner_rng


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
    reuse_tree: keep the chosen child's subtree between decisions (the next decision starts from
       its statistics instead of an empty tree).
    reuse_max_nodes: with reuse_tree, the most nodes kept of that subtree (breadth first).
    mode: "jobs" (macro actions) or "primitive" (moves + pick/place; small grids).
    model: "exact" (job tables per done mask), "static" (the ordering module's port model, then an
       exact evaluation of the committed order) or "auto" (exact while ``2**n * n * cells`` is at
       most ``exact_max_work`` and n <= 20, and always in primitive mode).
    exact_max_work: the largest ``2**n * n * cells`` for which ``model: auto`` takes the exact model.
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
    bound_share: static model: share of a seconds budget (after the construction) kept for a
       certified lower bound, computed after the exact evaluation as in ``ordering`` (the
       assignment relaxation, then the port LP); it fills the record's lower bound, certified
       gap and bound method; 0 = no bound.
    bound_max_s: the port LP's seconds when there is no seconds budget.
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

    c: float = P.number(1.0, 0)
    max_depth: Optional[int] = P.integer(None, 1, P.MAX_DEPTH, none=True)
    rollout: Any = P.custom("auto", rollout_ok, ROLLOUT_FORMS)
    seed: int = P.seed()
    reuse_tree: bool = P.flag(True)
    reuse_max_nodes: int = P.integer(200_000, 0)
    mode: str = P.choice("jobs", "jobs", "primitive")
    model: str = P.choice("auto", "auto", "exact", "static")
    exact_max_work: float = P.number(2e6, 0)
    refine: bool = P.flag(True)
    rerank: float = P.number(0.02, 0)
    width: int = P.integer(8, 1, L.MAX_OBJECTS)
    k_near: int = P.integer(12, 0, L.MAX_OBJECTS)
    max_objects: Optional[int] = P.integer(None, 0, none=True)
    stochastic_iterations: int = P.integer(300, 1, MAX_ITERATIONS)
    stochastic_max_objects: int = P.integer(10, 0)
    max_memory: float = P.number(2e9, 0, open_lo=True)
    bound_share: float = P.number(0.3, 0, 1)
    bound_max_s: float = P.number(2.0, 0)

    iteration_means: ClassVar[str] = ("one UCT iteration (select, expand, leaf value, back-up); "
                                      "Budget.iterations is per decision (per fleet plan for fleets)")
    default_budget: ClassVar[Budget] = Budget(iterations=20_000)
    spends_budget: ClassVar[bool] = True
    needs_limit: ClassVar[bool] = True
    static_budget: ClassVar[Budget] = Budget(seconds=2.0)
    fleet_budget: ClassVar[Budget] = Budget(seconds=2.0, iterations=2_000)  # whichever ends first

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
            search = PortSearch(self, mdp, rollout, planner_rng(self.seed), meter, fb, rate)
            actions, stats, cost = search.plan()
        else:
            search = ExactSearch(self, mdp, meter, rate)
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

    def plan_fleet(self, fw, budget: Optional[Budget] = None) -> tuple:
        """A SPEC 9 fleet plan (``tidyplan.planners.mcts.fleet``: UCT over the event-driven joint
        tree where the next robot to become idle chooses its next job, fleet-greedy rollouts, never
        worse than the fleet greedy) and its stats, under the one budget contract. ``budget=None``
        means ``fleet_budget``; ``Budget.iterations`` counts UCT iterations for the whole plan.
        Returns ``(FleetPlan, stats)``; the runner judges it."""
        from tidyplan.planners.mcts.fleet import fleet_mcts

        budget = self.checked_budget(budget)
        meter = (type(self).fleet_budget if budget is None else budget).start()
        plan, res, stats = fleet_mcts(fw, meter, c=self.c, who=self.name)
        stats.update(seed=self.seed, t_total=res.t_total, budget=meter.report())
        return plan, stats

    def controller(self, mdp, budget: Optional[Budget] = None):
        """The closed-loop controller for one episode on ``mdp`` (``tidyplan.planners.policy``);
        ``budget`` is per decision (``act`` may override it per call). Docs/mcts.md, "Closed loop".

        With noise and at most ``stochastic_max_objects`` objects: open-loop UCT over job orders
        with *sampled* job costs at each job decision (``stochastic.OpenLoopController``). Otherwise
        ``exact.TreeController``: for a bare ``State`` a receding-horizon search keeping its tree
        between calls; for an episode view (no noise: nothing to sample, and the refined
        deterministic plan is better; or too many objects) the deterministic plan, re-planned after
        each deviation (it is a ``ReplanController``)."""
        from tidyplan.planners.mcts.stochastic import OpenLoopController

        if mdp is None:
            raise ValueError("mcts: controller() needs the MDP it is to act on")
        if mdp.dynamics.deterministic or mdp.world.n_objects > self.stochastic_max_objects:
            return TreeController(self, mdp, budget)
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

    def _budget(self, budget: Optional[Budget], model: str = "exact") -> Budget:
        """The budget to plan with: ``budget`` itself, or for None (the only "use the default" sentinel)
        ``static_budget`` on the static model and ``default_budget`` on the exact one. An unlimited
        ``Budget()`` cannot bound an anytime search: it is refused (``Planner.checked_budget``)."""
        budget = self.checked_budget(budget)
        if budget is None:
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
                return  # refused with its own message by ExactSearch
            need, per_slot = exact_bytes(world, self.mode == "primitive")
            if self.mode == "primitive":
                need = max(need, per_slot * (1 << n))
            what = f"job tables over 2**{n} done masks, {per_slot:,} bytes per mask"
        if need > self.max_memory:
            raise PlannerRefusedError(
                f"mcts: the {model} model would take about {need / 2**20:,.0f} MiB ({what}; "
                f"{world.width}x{world.height} floor, reach {world.reach}), over max_memory={self.max_memory:.3g} "
                "bytes; use 'greedy', or raise max_memory")
