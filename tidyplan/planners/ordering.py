"""``ordering``: plan by choosing the order of the jobs (capacity 1 makes every plan an order).

* Few jobs: the exact (done set, robot cell) DP of ``tidyplan.search.heldkarp``; the plan is
  proven optimal (``optimal=True``, ``stats["lower_bound"]`` = its t_total).
* Otherwise: a starting order (nearest neighbour / insertion on the static port model), then
  ruin-and-recreate LNS with simulated annealing on that model, anytime under the budget; at every
  ``checkpoint`` iterations the best order so far is evaluated exactly (chained legs on the real
  floor), and the plan is the exactly best of those. ``stats["lower_bound"]`` is a certified bound
  in two stages around the search: before it, the assignment relaxation and the port LP's cut loop
  on the bound's share of the time (so the bound's setup always fits); after the final plan, the
  rest of the loop and branch-and-bound, whose orders are evaluated exactly (the one attaining the
  bound, if found, is the plan: ``optimal`` then means the replayed plan meets the bound).

Under a seconds budget every timing decision is the budget's meter's (its clock is injectable):
a cheap fallback plan comes first on large floors (a geometric order, planned with quick legs), the
static port model is built only while it fits its share of the budget (else the search runs on
octile distances), the search keeps a reserve for the final exact evaluation and the bound's
second stage, and whatever was skipped is named in ``stats["budget"]["cut"]``. Every plan is the
backtracked plan of its order, or greedy's own plan where that is better (greedy's plan, where it
fits its share of the budget, is the floor of the search: ``stats["greedy_floor"]``); its replayed
``t_total`` equals ``stats["t_total"]``. See docs/ordering.md.

Fleets (SPEC 9): ``plan_fleet`` runs ``tidyplan.fleet.ordering`` (docs/fleets.md); ``plan`` itself
is the single-robot planner and refuses nothing new.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Optional

import numpy as np

import tidyplan.model.limits as L
import tidyplan.planners.params as P
from tidyplan.errors import PlannerRefusedError, TidyplanError
from tidyplan.search.bounds import PortLagrangian, lower_bound_cells
from tidyplan.search.bounds.octile_bound import OctileBound, octile_bound_s, row_s
from tidyplan.search.port_bound import CutLoop, certify
from tidyplan.search.construct import farthest_first, insertion, nearest
from tidyplan.search.evaluate import OrderEvaluator, evaluator_for
from tidyplan.search.heldkarp import MAX_DP_OBJECTS, estimate_seconds, solve_exact
from tidyplan.search.lns import SearchState, job_distances, neighbours, run_lns
from tidyplan.search.budgeted import exact_estimate, fallback, first_plan_only, floored, greedy_floor, memory_estimate, quick_too_slow, try_plan
from tidyplan.search.budgeted import model as build_model
from tidyplan.search.surrogate import tour_cost
from tidyplan.model.mdp import CleanupMDP
from tidyplan.planners.base import Budget, Plan, Planner, grace_seconds, register_planner

#: Seconds per job to build the port LP (graph, seed arcs, first model) before its first round:
#: measured 0.03-0.11 s for 150 jobs on the dev machine; the LP is skipped when it does not fit.
PORT_LP_SETUP_S_PER_JOB = 0.0007
#: Outside ``prove`` mode, branch-and-bound follows the LP only up to this many jobs.
EXACT_BB_MAX_JOBS = 40
#: Outside ``prove`` mode, branch-and-bound evaluates at most this many of its orders exactly: one,
#: so its MIP is solved once (each order it excludes makes the next MIP harder: on 30x30/16 floors the
#: second solve took seconds); ``prove`` goes on until the bound is met or time is up.
EXACT_BB_MAX_ORDERS = 1
#: A plan is proven optimal when its t_total is within this relative gap of the certified bound.
PROVEN_GAP = 1e-6
#: Above this many jobs ``bound="port"`` runs the port Lagrangian (``search.bounds.lagrangian``)
#: instead of the port LP: the LP holds n^2 P^2 arcs in several dense arrays and one of its rounds
#: took seconds at 300 jobs (converged after 40 s), while the Lagrangian reached 0.25% of the best
#: known static tour there in 2 s (20 iterations; dev machine, loaded).
PORT_LP_MAX_JOBS = 200


def _assignment_s(n: int) -> float:
    """Seconds the assignment bound takes (job matrix and SciPy's assignment): about 10 ms at n = 150,
    0.49 s at n = 1000 (400x400/1000, 2-core machine under load 3.5; priced with a 1.2x margin)."""
    return 6e-10 * n ** 3 + 0.01


def _lagrangian_s(n: int, P: int) -> float:
    """Seconds of the first port Lagrangian iteration (a pass over n^2 P^2 arcs and a cold assignment;
    later ones are priced by the last): at n = 1000, P = 8 measured 0.16 s for the pass and 0.8-1.9 s
    for the cold assignment on the 2-core dev machine under load 9-10 (warm ones: 0.25-0.4 s)."""
    return 4e-9 * n * n * P * P + 8e-10 * n ** 3 + 0.005


def _first_iteration_s(price: float) -> float:
    """Seconds to give the port Lagrangian so that its first iteration, priced ``price``, starts:
    the price, 2% and 20 ms more (its check reads the clock before the iteration, and on a
    stepped test clock each read costs a step)."""
    return 1.02 * price + 0.02


@dataclass
class _BoundStage:
    """What the bound's first stage leaves to its second: the assignment bound (cells), the port LP's
    cut loop, whether branch-and-bound follows, its seconds, and the seconds the search keeps for it."""

    lb: Optional[float] = None
    loop: Optional[CutLoop] = None
    lag: Optional[PortLagrangian] = None
    octile: Optional[OctileBound] = None
    exact: bool = False
    left: float = 0.0
    keep: float = 0.0
    seconds: float = 0.0  # the first stage's seconds


@register_planner("ordering")
@dataclass
class OrderingPlanner(Planner):
    """Job-ordering planner: exact DP for few jobs, LNS + simulated annealing for many.

    Parameters:
        seed: random seed of the search (the result is a function of seed and iterations).
        exact_max_s: use the exact DP when its estimated time is at most this (seconds); 0 = never.
        k_near: nearest objects per object whose port distances are computed exactly.
        epoch: iterations per annealing cycle (each cycle restarts from the best order).
        t0, t1: start and end temperature of a cycle, as fractions of the mean cost per job.
        ruin_max: most jobs removed by one ruin step.
        checkpoint: iterations between exact evaluations of the best order (0: 20 per job, at least
            200; exact evaluations are the costly part on large floors).
        lower_bound: compute ``stats["lower_bound"]``: the assignment relaxation, then
            (``bound="port"``) the port-level LP with subtour cuts (``search.port_bound``), started
            before the search, and once it converges branch-and-bound after it (up to 40 jobs
            outside ``prove``), for ``bound_share`` of the time left after the construction
            (``bound_max_s`` without a seconds budget); above 200 jobs the port Lagrangian
            (``search.bounds.lagrangian``) instead of the LP; without a static port model the
            octile bound (``search.bounds.octile_bound``), whose setup always runs.
        bound: "port" (the tight port-level bound: the LP, or the Lagrangian above 200 jobs),
            "lagrangian" (the port Lagrangian at any size) or "assignment" (the cheap job-level
            bound only).
        prove: exact mode: the search gets ``1 - prove_share`` of the budget, the port LP and
            branch-and-bound the rest; each order branch-and-bound finds is evaluated exactly and,
            unless it meets the bound, excluded, until one attains it (it is the plan, ``optimal``:
            its t_total meets the bound, 1e-6 relative) or the budget ends.
        polish_evals: at each checkpoint, at most this many exact evaluations of relocate moves
            (window ``polish_window`` positions) around the evaluated order; only where an exact
            evaluation is cheap (n x cells <= ``polish_max_work``). 0 = off.
        max_memory: bytes the planner may allocate for the exact evaluation's per-cell arrays and
            the static port model (estimated up front): over it for the floor alone the planner
            refuses; over it with the model, it searches on octile distances instead.
    """

    seed: int = P.seed()
    exact_max_s: float = P.number(1.0, 0)
    k_near: int = P.integer(12, 0, L.MAX_OBJECTS)
    epoch: int = P.integer(2000, 1)
    t0: float = P.number(0.05, 0, open_lo=True)
    t1: float = P.number(0.001, 0, open_lo=True)
    ruin_max: int = P.integer(15, 1, L.MAX_OBJECTS)
    checkpoint: int = P.integer(0, 0)
    lower_bound: bool = P.flag(True)
    polish_evals: int = P.integer(300, 0)
    polish_window: int = P.integer(6, 1, L.MAX_OBJECTS)
    polish_max_work: float = P.number(1e5, 0)
    max_memory: float = P.number(2e9, 0, open_lo=True)
    bound: str = P.choice("port", "port", "assignment", "lagrangian")
    bound_share: float = P.number(0.3, 0, 1)
    bound_max_s: float = P.number(10.0, 0)
    prove: bool = P.flag(False)
    prove_share: float = P.number(0.7, 0, 1)

    default_budget: ClassVar[Budget] = Budget(seconds=2.0)
    spends_budget: ClassVar[bool] = True
    needs_limit: ClassVar[bool] = True
    iteration_means: ClassVar[str] = "one LNS move (ruin-and-recreate, relocate or swap) priced on the port model"

    def plan(self, mdp: CleanupMDP, budget: Optional[Budget] = None) -> Plan:
        budget = self.resolve_budget(budget)
        meter = budget.start()
        world = mdp.world
        n = world.n_objects
        floor_b, model_b = memory_estimate(world)
        if floor_b > self.max_memory:
            raise PlannerRefusedError(
                f"ordering: the exact evaluation of this {world.width}x{world.height} floor needs about "
                f"{floor_b:,} bytes, over max_memory={self.max_memory:.3g}; use greedy, or raise max_memory")
        ev = evaluator_for(mdp)
        sp = world.s_per_cell
        stats: dict = {"seed": self.seed, "memory_estimate": floor_b + model_b}
        optimal = False
        lb = None
        dp_est = estimate_seconds(world, int(ev.comp.sum())) if n <= MAX_DP_OBJECTS else math.inf
        actions = None
        if n == 0:
            order, stats["method"] = [], "empty"
            lb, optimal = 0.0, True
        elif dp_est <= self.exact_max_s and dp_est <= 0.5 * meter.remaining():
            cost, order = solve_exact(world, ev)
            lb, optimal = cost, True
            stats.update(method="exact-dp", dp_estimate_s=dp_est, lower_bound_method="exact")
        else:
            if dp_est <= self.exact_max_s:
                meter.cut("exact DP (its estimate exceeds half the seconds budget)")
            order, actions, lb = self._search(mdp, ev, meter, stats)
        if actions is None:
            travel, actions = ev.plan(order)
        else:
            travel = stats.pop("_travel")
        if actions is None or not math.isfinite(travel):  # pragma: no cover - a bug, not an instance
            raise TidyplanError("ordering: the chosen order cannot be executed")
        t_total = travel * sp + world.t_handling
        if lb is not None:
            stats["lower_bound"] = lb * sp + world.t_handling
            gap = (t_total - stats["lower_bound"]) / t_total if t_total > 0 else 0.0
            if not optimal and (travel <= lb + 1e-9 or gap <= PROVEN_GAP):
                optimal = True  # met the certified bound
                stats["lower_bound_method"] = "proven optimal (" + stats.get("lower_bound_method", "") + ")"
            stats["gap_to_lower_bound"] = 0.0 if optimal else gap
        report = meter.report()  # the last clock read
        stats.update(order=[int(j) for j in order], t_total=t_total, optimal=optimal,
                     exact_evals=ev.n_evals, wall_s=report["used_s"], budget=report)
        return Plan(np.asarray(actions, dtype=np.int64), planner=self.name, optimal=optimal, stats=stats)

    def plan_fleet(self, fw, budget: Optional[Budget] = None) -> tuple:
        """A SPEC 9 fleet plan (``tidyplan.fleet.ordering``: a giant tour split among the robots,
        local search, executed by the fleet path layer; never worse than the fleet greedy) and
        its stats, under the one budget contract. Returns ``(FleetPlan, stats)``; the runner judges it."""
        from tidyplan.fleet.ordering import fleet_ordering

        meter = self.resolve_budget(budget).start()
        plan, res, stats = fleet_ordering(fw, meter, seed=self.seed, who=self.name)
        stats.update(seed=self.seed, t_total=res.t_total, budget=meter.report())
        return plan, stats

    # -- many jobs --------------------------------------------------------------------------------
    def _search(self, mdp: CleanupMDP, ev: OrderEvaluator, meter, stats: dict):
        """(order, its actions, lower bound or None) of the LNS, or greedy's plan where that is
        better; stats["_travel"] = its travel."""
        world = mdp.world
        clock = meter.clock
        timed = meter.deadline is not None
        n = world.n_objects
        # 1. on a large floor, a plan in hand first (a geometric order planned with quick legs);
        # 2. the static port model, while it fits its share of the budget (else octile distances)
        inc, rate, reserve = fallback(world, ev, meter, stats)
        if first_plan_only(meter, inc, stats):  # no time for another plan: returned at once
            stats.update(method="first plan", iterations=0, _travel=inc[0])
            return [int(j) for j in inc[1]], inc[2], self._last_bound(ev, meter, stats)
        floor = greedy_floor(mdp, meter, stats)  # 3. greedy's plan: none returned is worse
        model, ports = build_model(world, ev, meter, stats, self.k_near, reserve, rate, self.max_memory)
        sm = model if ports else None
        if sm is not None:
            stats["k_near"] = sm.k_near
        A = model.arrays
        # on the octile model the fallback's plan is already its insertion order (repaired): reused,
        # not rebuilt (an insertion of 1000 jobs took 0.6 s of a 2 s budget on 400x400/1000)
        reuse = inc is not None and not ports
        cands = [nearest(*A), np.asarray(inc[1], dtype=np.int64) if reuse else insertion(farthest_first(model), *A)]
        names = ["nearest", "insertion"]
        if inc is not None and ports:  # the fallback's order, which a smaller budget searches from
            cands.append(np.asarray(inc[1], dtype=np.int64))
            names.append("fallback")
        costs = [tour_cost(c, *A) for c in cands]
        k = int(np.argmin(costs))
        state = SearchState.start(cands[k], costs[k], self.seed)
        stats["construction"] = names[k]
        stats["surrogate_start"] = float(costs[k])
        dmin = job_distances(model)  # the LNS prices its reinsertions against it
        near = neighbours(model, 10, dmin)
        kmax = max(1, min(self.ruin_max, n // 3))
        polish = sm is not None and self.polish_evals > 0 and n * world.n_cells <= self.polish_max_work
        every = self.checkpoint if self.checkpoint > 0 else max(200, 20 * n)
        chunk = 50 if every % 50 == 0 else math.gcd(every, 50)

        def search(stop: float) -> None:
            """LNS chunks until the budget ends or only ``stop`` seconds remain (checkpoint
            evaluations and their polishing keep those seconds too)."""
            nonlocal inc, seen_best
            while n >= 2 and not meter.exhausted() and not (timed and meter.remaining() <= stop):
                it = chunk
                if meter.budget.iterations is not None:
                    it = min(it, meter.budget.iterations - meter.iterations)
                run_lns(state.cur, state.best, state.scal, state.rng, it, self.epoch, self.t0, self.t1, kmax,
                        near, *A, dmin=dmin)
                meter.tick(it)
                if exact_ok and state.iterations % every == 0 and state.best_cost < seen_best and \
                        meter.remaining() > stop + 2 * reserve:
                    seen_best = state.best_cost
                    inc, _ = self._better(ev, state.best, inc, meter, stop, polish, rate)

        # 4. the incumbent, exactly evaluated: at once on a floor without a fallback (it prices
        #    the reserve); on a large floor after a first slice of search, and only if it fits
        seen_best = state.best_cost
        t_search = clock()
        exact_ok = True
        searched = 0.0  # seconds of search before the bound's first stage
        bound = None  # the bound's first stage, once run
        if inc is None:
            t = clock()
            inc, _ = self._better(ev, state.best, None, meter, 0.0, False, 0.0)
            t_eval = max(clock() - t, 1e-6)
            rate = ev.last_work / t_eval
        else:
            exact_ok = False
            # the bound's first stage before the first slice of search (which, with the exact
            # evaluation, would otherwise leave it nothing on a large floor)
            bound = self._bound_first(sm, [int(j) for j in state.best], meter, reserve, 0.0, stats, ev=ev)
            # priced before the search from the fallback's measured speed: an exact plan is tried
            # only where it, a final one and as much search fit in the time left after the quick plan's
            # reserve; else the search runs to that reserve and its best order gets quick legs
            est = exact_estimate(stats, rate)
            stats["exact_estimate_s"] = est
            search(0.6 * meter.remaining())
            t = clock()
            searched = t - t_search
            t_eval = 0.0
            if meter.deadline - t - reserve > 3 * est:  # (t: no second clock read for the test)
                # given up once it costs 1.5x its estimate (the plan in hand is kept)
                cand, aborted = self._better(ev, state.best, inc, meter, meter.deadline - t - 1.5 * est, False, rate)
                t_eval = clock() - t
            else:
                aborted = True  # not even worth trying
            if aborted:
                meter.cut("exact evaluation (too slow for the budget on this floor): quick legs instead")
            else:
                inc, exact_ok = cand, True
                seen_best = state.best_cost
                rate = ev.last_work / max(t_eval, 1e-6)
        if exact_ok:
            reserve = 1.4 * t_eval + 0.01  # the final plan: one more evaluation, with records
        stats["exact_eval_s"] = t_eval
        # 5. the bound's first stage, before the rest of the search (so its setup always fits)
        if bound is None:
            bound = self._bound_first(sm, [int(j) for j in state.best], meter, reserve, searched, stats, ev=ev)
        search(reserve + bound.keep)
        stats["search_s"] = clock() - t_search - bound.seconds
        def final(polish_until: float) -> None:
            """The search's last best against the plan in hand (polishing until ``polish_until``)."""
            nonlocal inc, seen_best
            if state.best_cost < seen_best or not exact_ok:
                seen_best = state.best_cost
                slack = 0.5 * grace_seconds(meter.budget.seconds) if timed else 0.0
                if not exact_ok and inc is not None and quick_too_slow(meter, stats, slack):
                    meter.cut("quick-leg plan of the search's last best order (would not end by the deadline)")
                    return
                inc, aborted = self._better(ev, state.best, inc, meter, 0.0, polish,
                                            rate if exact_ok else stats.get("quick_rate", rate), quick=not exact_ok,
                                            slack=slack, polish_until=polish_until)
                if aborted and not exact_ok:  # quick legs already: the plan in hand is kept
                    meter.cut("quick-leg plan of the search's last best order (would not end by the deadline)")
                elif aborted:  # it ran to the deadline (and half the grace): no time is left for quick legs
                    meter.cut("exact evaluation of the search's last best order (would not end by the deadline): "
                              "the plan in hand")

        # 6. the final plan (polishing stops where the bound's second stage begins)
        final(bound.keep)
        # 7. the bound's second stage: the rest of the port LP, branch-and-bound; then, if that left
        #    time and proved nothing, more search and its final plan
        inc, lb = self._bound_last(bound, sm, ev, inc, meter, reserve, rate, exact_ok, stats)
        if timed and exact_ok and n >= 2 and meter.remaining() > 3 * reserve + 0.01 and \
                (lb is None or inc[0] > lb * (1 + PROVEN_GAP) + 1e-9):
            t = clock()
            search(reserve)
            final(0.0)
            stats["search_after_bound_s"] = clock() - t
        inc = floored(inc, floor, stats)
        stats["plan"] = inc[3]
        stats.update(method="lns", iterations=state.iterations, surrogate_best=state.best_cost, polish=polish)
        stats["_travel"] = inc[0]
        return [int(j) for j in inc[1]], inc[2], lb

    def _bound_share(self, sm) -> float:
        """Share of the time for search and bound (after the construction and the exact evaluations)
        that the port bound keeps."""
        if not self.lower_bound or sm is None or self.bound == "assignment":
            return 0.0
        return self.prove_share if self.prove else self.bound_share

    def _bound_first(self, sm, order: list, meter, reserve: float, searched: float, stats: dict,
                     ev: Optional[OrderEvaluator] = None) -> "_BoundStage":
        """The bound's first stage, run before the (rest of the) search: the assignment bound, then the
        port LP's cut loop on the bound's share of the time left (``searched``: seconds the search
        already had); what the LP leaves of that share is kept for branch-and-bound after the search.
        Without a static port model: the assignment bound on octile distances (``ev``'s floor)."""
        stage = _BoundStage()
        if not self.lower_bound:
            return stage
        if sm is None:
            return self._octile_bound(ev, meter, reserve, stats)
        timed = meter.deadline is not None
        clock = meter.clock
        n = len(order)
        if self._lagrangian(n):
            stage = self._lagrangian_first(sm, order, meter, reserve, searched, stats)
            if stage.lb is None and ev is not None:
                # its first iteration did not fit (1000 jobs at 10 s on 1000x1000): the octile bound,
                # whose setup always fits, keeps the run certified; the Lagrangian may still start
                # after the final plan, and the larger bound is kept
                stage.octile = self._octile_bound(ev, meter, reserve, stats).octile
                stage.lb = stage.octile.lower_bound
            return stage
        if not timed or meter.remaining() - reserve > _assignment_s(n):
            t = clock()
            stage.lb, how = lower_bound_cells(sm)
            stats.update(lower_bound_method=how, lower_bound_s=clock() - t)
            stage.seconds = stats["lower_bound_s"]
        share = self._bound_share(sm)
        if share <= 0:
            return stage
        if timed:
            avail = meter.remaining() - reserve
            secs = min(avail, share * max(0.0, avail + searched))
            if secs <= max(0.01, 1.5 * PORT_LP_SETUP_S_PER_JOB * n):
                meter.cut("port bound (no time left for its setup)")
                return stage
        else:
            secs = self.bound_max_s
        t = clock()
        stage.loop = CutLoop(sm, order, clock=clock)
        stage.loop.run(secs - (clock() - t))
        lp_s = clock() - t
        stage.seconds += lp_s
        left = secs - lp_s
        # branch-and-bound follows a converged LP after the search (prove: most of the budget); a HiGHS
        # MIP checks its time limit only now and then: on short budgets and many jobs it overran by
        # 0.3-0.6 s (bench_budgets, 100x100/60 at 2 s) and rarely closes the gap there anyway, so
        # outside exact mode it runs only on small job counts
        stage.exact = self.prove or n <= EXACT_BB_MAX_JOBS
        if stage.loop.converged and stage.exact:
            stage.left = max(0.0, left)
            if timed:  # kept from the search: the rest of the share, and one exact plan of its order
                stage.keep = stage.left + reserve
        return stage

    def _octile_bound(self, ev: Optional[OrderEvaluator], meter, reserve: float, stats: dict) -> "_BoundStage":
        """The bound's first stage without a static port model (``bounds.octile_bound``): its setup
        (the box-octile job matrix and the reduced matrix's dual bound) always runs, priced by
        ``octile_bound_s`` (tens of ms at a thousand jobs); then assignment rows on the bound's share
        of the time left before ``reserve``. The second stage finishes the rows after the final plan."""
        stage = _BoundStage()
        if ev is None:  # pragma: no cover - the search always passes its evaluator
            return stage
        clock = meter.clock
        avail = meter.remaining() - reserve if meter.deadline is not None else math.inf
        t = clock()
        stage.octile = OctileBound(ev.world, ev.comp, clock=clock)
        n = ev.world.n_objects
        if meter.deadline is not None and (n + 1) * row_s(n) > octile_bound_s(n):
            # the setup's price counts in the bound's share (an assignment priced within the
            # setup's own price, up to about 250 jobs, is part of the setup: it always runs)
            stage.octile.run(max(0.0, self.bound_share * avail - octile_bound_s(n)))
        else:
            stage.octile.run(None)
        stage.lb = stage.octile.lower_bound
        stage.seconds = clock() - t
        stats.update(lower_bound_method=stage.octile.method, lower_bound_s=stage.seconds)
        return stage

    def _last_bound(self, ev: OrderEvaluator, meter, stats: dict) -> Optional[float]:
        """The octile bound (cells) after a first plan that left no time for another, where its
        setup, priced by ``octile_bound_s``, ends within half the grace after the deadline, its
        assignment rows on the time left; else None (cut ``lower bound (no time left after the
        first plan)``)."""
        if not self.lower_bound:
            return None
        n = ev.world.n_objects
        if octile_bound_s(n) / meter.cpu_share() > meter.remaining() + 0.5 * grace_seconds(meter.budget.seconds):
            meter.cut("lower bound (no time left after the first plan)")
            return None
        ob = self._octile_bound(ev, meter, 0.0, stats).octile
        secs = 0.9 * meter.remaining()  # nothing else runs: its rows get the time left
        if not ob.asg.done and secs >= ob.row_s:
            t = meter.clock()
            ob.run(secs)
            stats["lower_bound_s"] += meter.clock() - t
            stats["lower_bound_method"] = ob.method
        return ob.lower_bound

    def _lagrangian(self, n: int) -> bool:
        """Whether the port bound is the port Lagrangian: asked for, or too many jobs for the port LP."""
        return self.bound == "lagrangian" or (self.bound == "port" and n > PORT_LP_MAX_JOBS)

    def _lagrangian_first(self, sm, order: list, meter, reserve: float, searched: float,
                          stats: dict) -> "_BoundStage":
        """The port Lagrangian's first stage, before the (rest of the) search: its first iteration is
        the assignment bound (zero potentials), and it goes on for the bound's share of the time left.
        An iteration starts only if it fits (priced by the last one, the first by ``_lagrangian_s``)."""
        stage = _BoundStage()
        timed = meter.deadline is not None
        clock = meter.clock
        n, P = sm.SO.shape
        t = clock()
        stage.lag = PortLagrangian(sm, float(tour_cost(np.asarray(order, dtype=np.int64), *sm.arrays)), clock=clock)
        stage.lag.iter_s = _lagrangian_s(n, P)
        if timed:
            # sized after the setup, with the first iteration's price and a margin as its floor: a
            # floor of the bare price, less the setup's milliseconds, never fitted it (1000 jobs at
            # 10 s on 1000x1000: 2.8 s left, priced 1.06 s, the octile bound instead)
            avail = meter.remaining() - reserve
            first = _first_iteration_s(stage.lag.iter_s)
            secs = min(avail, max(first, self._bound_share(sm) * max(0.0, avail + searched)))
        else:
            secs = max(0.0, self.bound_max_s - (clock() - t))
        res = stage.lag.run(max(0.0, secs))
        stage.seconds = clock() - t
        if res.iterations:
            stage.lb = res.lower_bound
            stats.update(lower_bound_method=res.method, lower_bound_s=stage.seconds)
        return stage

    def _lagrangian_last(self, stage: "_BoundStage", inc, meter, stats: dict) -> Optional[float]:
        """The port Lagrangian's second stage, after the final plan: more iterations on the time left
        (its Polyak target now the plan's travel, if lower); (the bound in cells, or None)."""
        lag = stage.lag
        timed = meter.deadline is not None
        clock = meter.clock
        t = clock()
        lag.set_ub(float(inc[0]))
        secs = 0.9 * meter.remaining() if timed else max(0.0, self.bound_max_s - lag.res.seconds)
        res = lag.run(secs) if secs > 0 else lag.res
        stats["port_bound"] = {"lower_bound_cells": res.lower_bound, "method": res.method, "rounds": res.iterations,
                               "cuts": 0, "columns": 0, "converged": res.converged, "seconds": res.seconds,
                               "last_stage_s": clock() - t, "static_optimum": None, "orders_evaluated": 0,
                               "history": [[float(a), float(b)] for a, b in res.history]}
        if not res.iterations:
            meter.cut("lower bound (no time for the port Lagrangian's first iteration)" if stage.octile is None
                      else "port Lagrangian (no time for its first iteration): the octile bound")
            return None
        stats["lower_bound_method"] = res.method
        return res.lower_bound

    def _bound_last(self, stage: "_BoundStage", sm, ev: OrderEvaluator, inc, meter, reserve: float, rate: float,
                    exact_ok: bool, stats: dict):
        """(plan in hand, bound in cells): the bound's second stage, after the final plan: the LP goes
        on (if it has not converged) and branch-and-bound follows on the time left. Its orders are
        evaluated exactly (when exact evaluations fit), so its bound is on the real plans and the
        order attaining it, if found, becomes the plan."""
        lb = stage.lb
        if not self.lower_bound:
            return inc, lb
        lag_lb = None
        if stage.lag is not None:
            lag_lb = self._lagrangian_last(stage, inc, meter, stats)
            if stage.octile is None or lag_lb is not None and lag_lb >= stage.octile.lower_bound:
                return inc, lag_lb
        if stage.octile is not None:  # no static port model (or no Lagrangian): the octile bound's rows
            # on the time left only (it includes what the final plan left of the time kept for
            # it): the setup's dual bound is valid as it stands, so no row runs past the deadline
            # (the old floor of a quarter of the fallback's seconds could run past it)
            ob = stage.octile
            secs = None
            if meter.deadline is not None and not ob.asg.done:
                secs = 0.9 * meter.remaining()
            if not ob.asg.done and (secs is None or secs >= ob.row_s):
                t = meter.clock()
                ob.run(secs)
                stats["lower_bound_s"] = stats.get("lower_bound_s", 0.0) + meter.clock() - t
            if not ob.asg.done:
                meter.cut("octile bound's assignment (not finished in the time left: its dual bound so far)")
            if lag_lb is not None and lag_lb >= ob.lower_bound:
                return inc, lag_lb
            stats["lower_bound_method"] = ob.method
            return inc, ob.lower_bound
        timed = meter.deadline is not None
        clock = meter.clock
        if lb is None:  # the assignment bound did not fit before the search
            if not timed or meter.remaining() > _assignment_s(len(inc[1])):
                t = clock()
                lb, how = lower_bound_cells(sm)
                stats.update(lower_bound_method=how, lower_bound_s=clock() - t)
            else:
                meter.cut("lower bound")
        if stage.loop is None:
            return inc, lb
        keep = reserve if exact_ok else 0.0  # an order from branch-and-bound gets one exact plan
        # 10% margin: a HiGHS call stops at its time limit only at its next check; the LP may use the
        # time kept for that plan (it yields no order), branch-and-bound may not
        secs = 0.9 * meter.remaining() if timed else stage.left
        order = [int(j) for j in inc[1]]

        def exact_travel(o) -> Optional[float]:
            """``o``'s exact travel (no repair), or None when it would not end with ``keep`` seconds left."""
            max_work = 0
            if timed and rate > 0:
                allowance = meter.remaining() - keep
                if allowance <= 0:
                    return None
                max_work = int(rate * allowance) + 1
            c = ev.cost(o, max_work=max_work)
            return None if c < 0 else c

        t = clock()
        res = stage.loop.res
        if secs > 0.01 and (not stage.loop.converged or stage.exact):
            res = certify(sm, order, seconds=secs, clock=clock, exact=stage.exact, loop=stage.loop,
                          exact_reserve=0.9 * keep if timed else 0.0,
                          evaluate=exact_travel if exact_ok or not timed else None, ub=float(inc[0]),
                          max_orders=None if self.prove else EXACT_BB_MAX_ORDERS)
        stats["port_bound"] = {"lower_bound_cells": res.lower_bound, "method": res.method, "rounds": res.rounds,
                               "cuts": res.cuts, "columns": res.columns, "converged": res.converged,
                               "seconds": res.seconds, "last_stage_s": clock() - t,
                               "static_optimum": res.static_optimum, "orders_evaluated": res.orders_evaluated,
                               "history": [[float(a), float(b)] for a, b in res.history]}
        if not res.converged:
            meter.cut("port bound (LP not converged in the time left)")
        if lb is None or res.lower_bound > lb:
            lb = res.lower_bound
            stats["lower_bound_method"] = res.method
        if res.order is not None and [int(j) for j in res.order] != order:
            if exact_ok or not timed:
                slack = 0.5 * grace_seconds(meter.budget.seconds) if timed else 0.0
                inc, aborted = try_plan(ev, res.order, inc, meter, 0.0, rate, slack=slack)
                stats["port_bound"]["order_tried"] = not aborted
        return inc, lb

    def _better(self, ev: OrderEvaluator, order, inc, meter, reserve: float, polish: bool, rate: float,
                quick: bool = False, slack: float = 0.0, polish_until: Optional[float] = None):
        """(the plan in hand after trying ``order``, whether its evaluation was given up).

        A plan is (travel, order, actions, how): ``order`` repaired (and polished where cheap, until
        ``polish_until`` seconds are left, default ``reserve``) replaces ``inc`` (None: no plan yet)
        if it is better. Under a seconds budget an evaluation that would not end by the deadline
        (at ``rate`` cells per second) is given up."""
        if polish:  # small floors only: evaluations are cheap there
            c, o = self._exact(ev, order, meter, reserve if polish_until is None else polish_until, polish)
            if inc is not None and c >= inc[0]:
                return inc, False
            c, a = ev.plan(o)
            return (c, np.asarray(o), a, "exact"), False
        return try_plan(ev, order, inc, meter, reserve, rate, quick, slack)

    def _exact(self, ev: OrderEvaluator, order, meter, reserve: float, polish: bool):
        """Exact cost of ``order`` (repaired), improved by first-improvement relocate moves."""
        cost, order = ev.repaired(order)
        if not polish:
            return cost, order
        timed = meter.deadline is not None
        order = [int(j) for j in order]
        n = len(order)
        evals = 0
        improved = True
        while improved and evals < self.polish_evals:
            improved = False
            for a in range(n):
                for b in range(max(0, a - self.polish_window), min(n, a + self.polish_window + 1)):
                    if b == a or evals >= self.polish_evals:
                        continue
                    if timed and meter.remaining() <= reserve:
                        meter.cut("polishing")
                        return cost, np.asarray(order, dtype=np.int64)
                    cand = order[:a] + order[a + 1:]
                    cand.insert(b, order[a])
                    evals += 1
                    c = ev.cost(cand)
                    if c < cost - 1e-9:
                        cost, order, improved = c, cand, True
        return cost, np.asarray(order, dtype=np.int64)
