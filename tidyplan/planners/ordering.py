"""``ordering``: plan by choosing the order of the jobs (capacity 1 makes every plan an order).

* Few jobs: the exact (done set, robot cell) DP of ``tidyplan.ordering.heldkarp``; the plan is
  proven optimal (``optimal=True``, ``stats["lower_bound"]`` = its t_total).
* Otherwise: a starting order (nearest neighbour / insertion on the static port model), then
  ruin-and-recreate LNS with simulated annealing on that model, anytime under the budget; at every
  ``checkpoint`` iterations the best order so far is evaluated exactly (chained legs on the real
  floor), and the plan is the exactly best of those. ``stats["lower_bound"]`` is a certified bound
  (assignment relaxation on static distances), computed after the search if time is left.

Under a seconds budget every timing decision is the budget's meter's (its clock is injectable):
a cheap fallback plan comes first on large floors (a geometric order, planned with quick legs), the
static port model is built only while it fits its share of the budget (else the search runs on
octile distances), the search keeps a reserve for the final exact evaluation, and whatever was
skipped is named in ``stats["budget"]["cut"]``. Every plan is the backtracked plan of its order;
its replayed ``t_total`` equals ``stats["t_total"]``. See docs/ordering.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Optional

import numpy as np

from ..errors import PlannerRefusedError, TidyplanError
from ..ordering.bounds import lower_bound_cells
from ..ordering.construct import farthest_first, insertion, nearest
from ..ordering.evaluate import OrderEvaluator, evaluator_for
from ..ordering.heldkarp import MAX_DP_OBJECTS, estimate_seconds, solve_exact
from ..ordering.lns import SearchState, neighbours, run_lns
from ..ordering.static import build_static, max_ports, octile_model, static_bytes
from ..ordering.surrogate import tour_cost
from .base import Budget, Plan, Planner, register_planner

#: Bytes per floor cell the exact evaluation holds (workspace, recorded legs, the floor masks).
CELL_BYTES = 80
#: Largest share of a seconds budget the static port model may take before the search falls back
#: to the octile model (the search, not the model, is what buys plan quality).
STATIC_SHARE = 0.4
#: Floors above this many cells x jobs get a quick fallback plan before anything else.
FALLBACK_WORK = 4e6


def memory_estimate(world) -> tuple[int, int]:
    """(bytes the exact evaluation needs on this floor, bytes of the static port model)."""
    return CELL_BYTES * world.n_cells, static_bytes(world, max_ports(world))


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
        lower_bound: compute ``stats["lower_bound"]`` (the assignment relaxation; after the search,
            and under a seconds budget only if time is left).
        polish_evals: at each checkpoint, at most this many exact evaluations of relocate moves
            (window ``polish_window`` positions) around the evaluated order; only where an exact
            evaluation is cheap (n x cells <= ``polish_max_work``). 0 = off.
        max_memory: bytes the planner may allocate for the exact evaluation's per-cell arrays and
            the static port model (estimated up front): over it for the floor alone the planner
            refuses; over it with the model, it searches on octile distances instead.
    """

    seed: int = 0
    exact_max_s: float = 1.0
    k_near: int = 12
    epoch: int = 2000
    t0: float = 0.05
    t1: float = 0.001
    ruin_max: int = 15
    checkpoint: int = 0
    lower_bound: bool = True
    polish_evals: int = 300
    polish_window: int = 6
    polish_max_work: float = 1e5
    max_memory: float = 2e9

    default_budget: ClassVar[Budget] = Budget(seconds=2.0)
    spends_budget: ClassVar[bool] = True
    iteration_means: ClassVar[str] = "one LNS move (ruin-and-recreate, relocate or swap) priced on the port model"

    def plan(self, mdp, budget: Optional[Budget] = None) -> Plan:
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
            order, actions, lb = self._search(world, ev, meter, stats, model_b <= self.max_memory - floor_b)
        if actions is None:
            travel, actions = ev.plan(order)
        else:
            travel = stats.pop("_travel")
        if actions is None or not math.isfinite(travel):  # pragma: no cover - a bug, not an instance
            raise TidyplanError("ordering: the chosen order cannot be executed")
        t_total = travel * sp + world.t_handling
        if lb is not None:
            stats["lower_bound"] = lb * sp + world.t_handling
            stats["gap_to_lower_bound"] = (t_total - stats["lower_bound"]) / t_total if t_total > 0 else 0.0
            if not optimal and travel <= lb + 1e-9:
                optimal = True  # met the certified bound
        stats.update(order=[int(j) for j in order], t_total=t_total, optimal=optimal,
                     exact_evals=ev.n_evals, wall_s=meter.elapsed, budget=meter.report())
        return Plan(np.asarray(actions, dtype=np.int64), planner=self.name, optimal=optimal, stats=stats)

    # -- many jobs --------------------------------------------------------------------------------
    def _search(self, world, ev: OrderEvaluator, meter, stats: dict, model_fits: bool):
        """(order, its actions or None, lower bound or None) of the LNS; stats["_travel"] with actions."""
        clock = meter.clock
        timed = meter.deadline is not None
        n = world.n_objects
        # 1. a geometric order, free on any floor; on a large floor planned at once with quick legs
        #    (the fallback: always a valid plan in hand, whatever the rest manages)
        om = octile_model(world)
        geo = insertion(farthest_first(om), *om.arrays)
        fb = None  # (travel, order, actions) of the best plan in hand
        reserve = 0.0  # seconds kept for the final plan
        if timed and world.n_cells * n > FALLBACK_WORK:
            t = clock()
            c, o, a = ev.repaired_plan(geo, quick=True)
            fb = (c, o, a)
            reserve = 1.5 * (clock() - t)
            stats["fallback_s"] = clock() - t
        # 2. the static port model, while it fits its share of the budget (else octile distances)
        t = clock()
        sm = None
        if not model_fits:
            meter.cut("static port model (over max_memory): searched on octile distances")
        else:
            sm = build_static(world, ev.comp, self.k_near, meter if timed else None, reserve=reserve + 0.05,
                              share=STATIC_SHARE)
            if sm is None:
                meter.cut("static port model (would not fit the budget): searched on octile distances")
        stats["static_model_s"] = clock() - t
        stats["model"] = "ports" if sm is not None else "octile"
        model = sm if sm is not None else om
        A = model.arrays
        cands = [nearest(*A), insertion(farthest_first(model), *A)]
        costs = [tour_cost(c, *A) for c in cands]
        k = int(np.argmin(costs))
        state = SearchState.start(cands[k], costs[k], self.seed)
        stats["construction"] = ["nearest", "insertion"][k]
        stats["surrogate_start"] = float(costs[k])
        near = neighbours(model, 10)
        kmax = max(1, min(self.ruin_max, n // 3))
        polish = sm is not None and self.polish_evals > 0 and n * world.n_cells <= self.polish_max_work
        # 3. the incumbent, exactly evaluated (when the floor allows; it also prices the reserve:
        #    the search stops where two recorded evaluations and the bound still fit)
        lb_s = (1e-7 * n ** 3 + 0.02) if (self.lower_bound and sm is not None) else 0.0
        inc_cost, inc_order = math.inf, None
        exact_ok = fb is None or meter.remaining() > 8 * reserve + 0.1
        if exact_ok:
            t = clock()
            inc_cost, inc_order = ev.repaired(state.best)
            t_eval = clock() - t
            reserve = 2.6 * t_eval + lb_s + 0.01
            stats["exact_eval_s"] = t_eval
        else:
            meter.cut("exact evaluation (too slow for the budget on this floor): quick legs instead")
            reserve = 2 * reserve + lb_s
        seen_best = state.best_cost
        every = self.checkpoint if self.checkpoint > 0 else max(200, 20 * n)
        chunk = 50 if every % 50 == 0 else math.gcd(every, 50)
        t_search = clock()
        while n >= 2 and not meter.exhausted() and not (timed and meter.remaining() <= reserve):
            it = chunk
            if meter.budget.iterations is not None:
                it = min(it, meter.budget.iterations - meter.iterations)
            run_lns(state.cur, state.best, state.scal, state.rng, it, self.epoch, self.t0, self.t1, kmax, near, *A)
            meter.tick(it)
            if exact_ok and state.iterations % every == 0 and state.best_cost < seen_best and \
                    meter.remaining() > 2 * reserve:
                seen_best = state.best_cost
                c, o = self._exact(ev, state.best, meter, 2 * reserve, polish)
                if c < inc_cost:
                    inc_cost, inc_order = c, o
        stats["search_s"] = clock() - t_search
        # 4. the final plan: the search's last best (planned and evaluated in one pass) against
        #    the incumbent and the fallback
        actions = None
        quick = not exact_ok
        if polish and state.best_cost < seen_best:  # small floors: exact relocate moves as time allows
            c, o = self._exact(ev, state.best, meter, 1.3 * stats["exact_eval_s"] + lb_s, polish)
            if c < inc_cost:
                inc_cost, inc_order = c, o
        elif state.best_cost < seen_best or quick:
            c, o, a = ev.repaired_plan(state.best, quick=quick)
            if c < inc_cost:
                inc_cost, inc_order, actions = c, o, a
        if fb is not None and fb[0] <= inc_cost:
            inc_cost, inc_order, actions = fb
            stats["plan"] = "quick legs"
        if actions is not None:
            stats["_travel"] = inc_cost
        stats.update(method="lns", iterations=state.iterations, surrogate_best=state.best_cost, polish=polish)
        # 5. the certified lower bound, reported (the search does not need it): as time allows
        lb = None
        if self.lower_bound and sm is not None:
            t = clock()
            if not timed or meter.remaining() > lb_s + (1.3 * stats.get("exact_eval_s", 0.0) if actions is None else 0):
                lb, how = lower_bound_cells(sm)
                stats.update(lower_bound_method=how, lower_bound_s=clock() - t)
            else:
                meter.cut("lower bound")
        elif self.lower_bound:
            meter.cut("lower bound (no static port model)")
        return [int(j) for j in inc_order], actions, lb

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
