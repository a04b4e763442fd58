"""The budgeted frame the order planners share: a plan in hand first, a model that fits, a final
exact plan that cannot overrun.

A seconds budget covers everything ``plan`` does, and the costly calls (a static model, an exact
evaluation on a large floor, an external solver) cannot be interrupted. So every decision is made
on the budget's meter (its clock is injectable) from what was measured on this floor:

* ``fallback``: on a large floor, a geometric order (octile insertion) planned at once with quick
  legs, which also measures how fast this floor's legs are (cells touched per second of the
  meter's clock, so a test's fake clock drives the sizing too); the order and the landmark fields
  are made before the legs are timed (``stats["fallback_s"]`` is the legs' seconds, what a later
  quick plan repeats; ``stats["first_plan_s"]`` the whole first plan);
* ``model``: the static port model if it fits its share of the budget (and ``max_memory``), with
  ``k_near`` shrunk rather than the model dropped (``static.build_static`` times its pieces),
  else octile distances (``static.octile_model``), the cut named in ``stats["budget"]``; either
  model's far object-to-object legs raised by the landmark fields (``landmark_legs``, walls the
  model did not see: ``search.tighten``);
* ``greedy_floor``: the SPEC baseline's own plan (``search.baseline``), where it fits its share of
  the time left (sized from the fallback's measured seconds): the floor no plan returned is worse
  than (``floored``);
* ``try_plan``: the exact plan of an order if it beats the plan in hand, given up (the plan in hand
  kept) once it has touched as many cells as the time left allows at the measured speed.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from tidyplan.budget import grace_seconds
from tidyplan.errors import TidyplanError
from tidyplan.model.paths import SQRT2
from tidyplan.search.baseline import baseline_actions
from tidyplan.search.construct import farthest_first, insertion
from tidyplan.search.evaluate import OrderEvaluator
from tidyplan.search.bounds.static import StaticModel, build_static, max_ports, octile_model, static_bytes
from tidyplan.search.tighten import tighten, tighten_s

#: Bytes per floor cell the exact evaluation holds (workspace, recorded legs, the floor masks).
CELL_BYTES = 80
#: Largest share of a seconds budget the static port model may take before the search falls back
#: to the octile model (the search, not the model, is what buys plan quality).
STATIC_SHARE = 0.4
#: Floors above this many cells x jobs get a quick fallback plan before anything else; under a
#: budget shorter than ``FALLBACK_FULL_S`` the threshold shrinks in proportion (a first exact
#: evaluation takes about 0.08 s at 4e6, more than a 0.05 s budget allows).
FALLBACK_WORK = 4e6
FALLBACK_FULL_S = 0.4
#: The exact evaluation touches cells more slowly than the quick legs it is sized by (more cells
#: per leg, a larger working set): the share of the measured speed a bound counts on.
EXACT_SPEED = 0.5
#: Cells an exact plan of an order touches per cell of its quick-leg plan (measured 1.36-1.41 on
#: 400x400/1000 and 1000x1000/1000, with a margin).
EXACT_WORK = 1.5
#: Seconds kept for a final quick-leg plan per second the fallback's took: its order's legs touch
#: about as many cells, and the margin covers a shared machine's swings in speed.
QUICK_MARGIN = 1.5

#: Greedy's seconds per second of the quick fallback plan on the same floor (measured 1.0-2.2 on
#: the issue's floors, 300x300/300 to 1000x1000/40, loaded 2-core machine), with a margin.
GREEDY_PER_QUICK = 2.5
#: Greedy's CPU seconds per cell x job, the floor of its price (since the quick legs got landmark
#: bounds greedy no longer scales with them: 0.89 s against a 0.18 s quick plan on 400x400/1000;
#: measured 5.2e-9 there, 6.2e-9 on 1000x1000/1000, 5.4e-9 on 500x500/500, loaded 2-core machine),
#: with a margin; in wall seconds it is divided by the meter's ``cpu_share``.
GREEDY_CPU_S_PER_WORK = 9e-9
#: Without a fallback (a small floor): greedy's seconds per cell x job (measured 2e-8 on
#: 300x300/300 on the loaded machine; greedy grows slower than that, so smaller floors are safe).
GREEDY_S_PER_WORK = 3e-8
#: Largest share of the time left that greedy's plan may take.
GREEDY_SHARE = 0.5

#: A plan in hand: (travel cells, order, primitive actions, how it was planned).
PlanInHand = tuple


def travel_cells(actions) -> float:
    """Cells of travel of a plan's moves, as the simulator sums them (straight 1, diagonal sqrt 2)."""
    a = np.asarray(actions, dtype=np.int64)
    moves = a[a < 8]
    diag = int(np.count_nonzero(moves % 2 == 1))
    return float((len(moves) - diag) + diag * SQRT2)


def greedy_floor(mdp, meter, stats: dict) -> Optional[PlanInHand]:
    """Greedy's plan (the SPEC baseline from the start) as a plan in hand, or None where it would
    not fit ``GREEDY_SHARE`` of the time left: estimated from the fallback's seconds on this floor
    (``stats["fallback_s"]``) and at least its cells x jobs at the machine's CPU share, else from
    the floor's cells x jobs. ``stats["greedy_floor"]`` says
    what it cost and its t_total (``floored`` adds whether it was returned)."""
    world = mdp.world
    if world.n_objects == 0:
        return None
    if meter.deadline is not None:  # one clock read before (a fake clock's step is a cost too)
        t_quick = stats.get("fallback_s", 0.0)
        work = world.n_cells * world.n_objects
        est = max(GREEDY_PER_QUICK * t_quick, GREEDY_CPU_S_PER_WORK * work / meter.cpu_share()) if t_quick > 0 \
            else GREEDY_S_PER_WORK * work
        left = meter.remaining()
        if est > GREEDY_SHARE * left:
            meter.cut("greedy's plan as the floor (would not fit its share of the budget)")
            return None
        t = meter.deadline - left
    else:
        t = meter.clock()
    try:
        actions, order = baseline_actions(mdp)
    except TidyplanError:  # pragma: no cover - an infeasible floor: the planner itself says so later
        return None
    travel = travel_cells(actions)
    stats["greedy_floor"] = {"t_total": travel * world.s_per_cell + world.t_handling, "s": meter.clock() - t}
    return travel, np.asarray(order, dtype=np.int64), actions, "greedy"


def floored(plan: PlanInHand, floor: Optional[PlanInHand], stats: dict) -> PlanInHand:
    """``plan``, or greedy's plan ``floor`` where that is better (``stats["greedy_floor"]["won"]``)."""
    if floor is None:
        return plan
    won = floor[0] < plan[0] - 1e-9
    stats["greedy_floor"]["won"] = won
    return floor if won else plan


def memory_estimate(world) -> tuple[int, int]:
    """(bytes the exact evaluation needs on this floor, bytes of the static port model)."""
    return CELL_BYTES * world.n_cells, static_bytes(world, max_ports(world))


def fallback(world, ev: OrderEvaluator, meter, stats: dict) -> tuple[Optional[PlanInHand], float, float]:
    """(plan in hand or None, cells per second, seconds to keep for one more quick plan).

    Only under a seconds budget on a floor above ``FALLBACK_WORK`` cells x jobs (less under a short
    budget); elsewhere the first exact evaluation is cheap and serves as the plan in hand."""
    n = world.n_objects
    if meter.deadline is None or n == 0:
        return None, 0.0, 0.0
    if world.n_cells * n <= FALLBACK_WORK * min(1.0, meter.budget.seconds / FALLBACK_FULL_S):
        return None, 0.0, 0.0
    # the order and the A* legs' landmark fields are made once, before the quick plan is timed: a
    # later quick plan repeats only the legs, so only they price it (on 400x400/1000 the insertion
    # and the fields were 70% of the first plan's seconds, and every later stage was refused)
    om = octile_model(world)
    order = insertion(farthest_first(om), *om.arrays)
    ev.landmarks  # noqa: B018 - built here, not inside the timed quick plan
    t = meter.clock()
    c, o, a = ev.repaired_plan(order, quick=True)
    t1 = meter.clock()
    t_quick = max(t1 - t, 1e-6)
    stats["fallback_s"] = t_quick
    stats["first_plan_s"] = t1 - meter.t0  # the whole first plan since the budget began (setup, legs)
    stats["fallback_work"] = ev.last_work
    stats["quick_rate"] = ev.last_work / t_quick  # cells per second of quick legs: bounds a later quick plan
    # the exact evaluation touches cells more slowly than quick legs: its bound counts on EXACT_SPEED
    return (c, o, a, "quick legs (first plan)"), EXACT_SPEED * ev.last_work / t_quick, quick_reserve(stats)


def first_plan_only(meter, inc: Optional[PlanInHand], stats: dict) -> bool:
    """Whether the first plan in hand (the fallback's) left too little time for another plan: then
    it is returned as it is and nothing more is started (``ordering`` may still add the octile
    bound where its setup fits). Another plan of any order ends with at least one more quick-leg
    plan, ``stats["fallback_s"]``; where that would not end within half the grace after the
    deadline (``quick_too_slow``, the final plan's own rule), the model, greedy and the search are
    seconds spent past the deadline for nothing (2000x2000/2000 at 10 s: the first plan ended at
    9.9 s, and what followed ended at 11.2 s). A plan that cost more than the budget and its grace
    says so in a ``budget overrun`` cut (the contract's one exception: no cheaper valid plan of this
    floor exists; docs/ordering.md, "The budget")."""
    secs = meter.budget.seconds
    first_s = stats.get("first_plan_s", stats.get("fallback_s", 0.0))
    if inc is None or meter.deadline is None:
        return False
    slack = 0.5 * grace_seconds(secs)
    # (the first plan's own seconds first: no clock read where it clearly left time)
    if first_s + stats.get("fallback_s", 0.0) < 0.9 * (secs + slack) or not quick_too_slow(meter, stats, slack):
        return False
    if first_s > secs + grace_seconds(secs):
        meter.cut(f"budget overrun: the first valid plan ({inc[3]}) took {first_s:.2f} s, more than the "
                  f"{secs:g} s budget allows; no cheaper plan of this floor exists, so it is returned as it is "
                  f"(raise the budget to search)")
    else:
        meter.cut("everything after the first plan (no time left for another plan)")
    stats["plan"] = inc[3]
    return True


def quick_reserve(stats: dict) -> float:
    """Seconds kept for the final quick-leg plan of a searched order: the fallback's measured
    seconds for a whole quick plan of this floor (``stats["fallback_s"]``) with ``QUICK_MARGIN``."""
    return QUICK_MARGIN * stats.get("fallback_s", 0.0) + 0.01


def exact_estimate(stats: dict, rate: float) -> float:
    """Seconds one exact plan of a whole order should take, priced before any was run: the
    fallback's cells (``stats["fallback_work"]``) times ``EXACT_WORK`` at ``rate`` (cells per
    second of an exact evaluation); inf when nothing was measured."""
    work = stats.get("fallback_work", 0)
    return EXACT_WORK * work / rate if rate > 0 and work > 0 else float("inf")


def over_memory_cut(model_b: float, floor_b: float, max_memory: float) -> str:
    """The cut of a static port model over its memory: what it needs, what it may have (``max_memory``
    less the exact evaluation's bytes). Its dense object-to-object table (9 n^2 P^2 bytes: 2.3 GB at
    2000 objects of 8 ports) does not shrink with ``k_near``, which only decides which entries are exact."""
    return (f"static port model (over max_memory: needs {model_b / 1e9:.3g} GB, {(max_memory - floor_b) / 1e9:.3g} GB "
            f"left of max_memory={max_memory:.3g} beside the exact evaluation): searched on octile distances")


def model(world, ev: OrderEvaluator, meter, stats: dict, k_near: int, reserve: float, rate: float,
          max_memory: float) -> tuple[StaticModel, bool]:
    """(the model to search on, whether it is the static port model), within budget and memory."""
    floor_b, model_b = memory_estimate(world)
    timed = meter.deadline is not None
    t = meter.clock()
    sm = None
    if model_b > max_memory - floor_b:
        meter.cut(over_memory_cut(model_b, floor_b, max_memory))
    else:
        # a gross early check from the measured speed (a Dial field settles cells faster than A*
        # legs; the model then times its own first field and decides)
        field_s = float(ev.comp.sum()) / (3.0 * rate) if rate > 0 else 0.0
        # soft: STATIC_SHARE of the budget (then k_near shrinks); hard: a quarter is left to search
        hard_reserve = reserve + 0.05 + (0.25 * meter.budget.seconds if timed else 0.0)
        sm = build_static(world, ev.comp, k_near, meter if timed else None, reserve=hard_reserve,
                          share=STATIC_SHARE, field_s=field_s)
        if sm is None:
            meter.cut("static port model (would not fit the budget): searched on octile distances")
    stats["static_model_s"] = meter.clock() - t
    stats["model"] = "ports" if sm is not None else "octile"
    if sm is not None:  # what of OO is exact (the rest are lower bounds; SO and RO are exact)
        stats["static_exact_share"] = sm.exact_share
    if sm is not None and sm.k_near < k_near:
        meter.cut(f"static port model's k_near ({k_near} -> {sm.k_near}: more far pairs are bounds)")
    chosen = sm if sm is not None else octile_model(world)
    landmark_legs(chosen, ev, meter, stats, reserve)
    return chosen, sm is not None


def landmark_legs(model: StaticModel, ev: OrderEvaluator, meter, stats: dict, reserve: float) -> None:
    """Raise ``model``'s far object-to-object legs with the evaluator's landmark fields
    (``search.tighten``: walls the model did not see), where that fits half the time left before
    ``reserve``; ``stats["landmark_legs"]`` says how many entries it raised and its seconds. Floors
    without landmarks (below ``landmarks.LANDMARK_CELLS`` cells) are left as they are."""
    lm = ev.landmarks
    if lm.shape[1] == 0:
        tighten(model, lm, ev.comp)  # nothing to raise (one compiled kernel for the warm-up)
        return
    if meter.deadline is not None:
        est = tighten_s(model, lm.shape[1]) / meter.cpu_share()
        if est > 0.5 * (meter.remaining() - reserve):
            meter.cut("landmark bounds of the model's far legs (would not fit the budget)")
            return
    t = meter.clock()
    raised = tighten(model, lm, ev.comp)
    stats["landmark_legs"] = {"raised": raised, "s": meter.clock() - t}


def try_plan(ev: OrderEvaluator, order, inc: Optional[PlanInHand], meter, reserve: float, rate: float,
             quick: bool = False, slack: float = 0.0) -> tuple[Optional[PlanInHand], bool]:
    """(the plan in hand after trying ``order``, whether its evaluation was given up).

    ``order`` (repaired) replaces ``inc`` (None: no plan yet) if it is better. Under a seconds
    budget, with a plan in hand and a measured ``rate`` (cells per second of an exact
    evaluation), the evaluation is given up once it would not end ``reserve`` seconds before the
    deadline (``slack`` seconds after it: the last call may use part of the grace)."""
    max_work = 0
    if meter.deadline is not None and inc is not None and rate > 0:
        allowance = meter.remaining() - reserve + slack
        if allowance <= 0:
            return inc, True  # no time: not even started
        max_work = int(rate * allowance) + 1
    c, o, a = ev.repaired_plan(order, quick=quick, max_work=max_work)
    if a is None:
        return inc, True
    if inc is None or c < inc[0]:
        return (c, np.asarray(o, dtype=np.int64), a, "quick legs" if quick else "exact"), False
    return inc, False


def first_exact(ev: OrderEvaluator, order, inc: Optional[PlanInHand], meter, reserve: float, rate: float,
                stats: dict) -> tuple[PlanInHand, bool, float, float]:
    """The first exact evaluation: (plan in hand, exact evaluations fit, seconds to keep for the
    final plan, cells per second). Without a plan in hand it always runs (and prices the rest)."""
    t = meter.clock()
    cand, aborted = try_plan(ev, order, inc, meter, reserve, rate)
    t_eval = meter.clock() - t
    stats["exact_eval_s"] = t_eval
    if aborted:
        meter.cut("exact evaluation (too slow for the budget on this floor): quick legs instead")
        return inc, False, reserve, rate
    return cand, True, 1.4 * t_eval + 0.01, ev.last_work / max(t_eval, 1e-6)


def quick_too_slow(meter, stats: dict, slack: float) -> bool:
    """Whether a whole quick-leg plan, priced by the fallback's (``stats["fallback_s"]``), would not
    end ``slack`` seconds after the deadline: then it is not started (it would be given up anyway)."""
    return meter.deadline is not None and stats.get("fallback_s", 0.0) > meter.remaining() + slack


def final(ev: OrderEvaluator, order, inc: Optional[PlanInHand], meter, rate: float, exact_ok: bool,
          stats: dict) -> PlanInHand:
    """The plan to return: ``order`` planned (exactly if that fits, else with quick legs) against
    the plan in hand."""
    slack = 0.5 * grace_seconds(meter.budget.seconds) if meter.deadline is not None else 0.0
    if exact_ok or inc is None:
        inc, aborted = try_plan(ev, order, inc, meter, 0.0, rate, slack=slack)
        if aborted:
            meter.cut("exact evaluation of the solver's order: quick legs instead")
        else:
            stats["plan"] = inc[3]
            return inc
    if inc is not None and (meter.time_up() or quick_too_slow(meter, stats, slack)):  # keep the plan in hand
        meter.cut("quick-leg plan of the solver's order (would not end by the deadline): the plan in hand")
        stats["plan"] = inc[3]
        return inc
    inc, aborted = try_plan(ev, order, inc, meter, 0.0, stats.get("quick_rate", 0.0), quick=True, slack=slack)
    if aborted:  # bounded by the quick legs' measured speed: the plan in hand is kept
        meter.cut("quick-leg plan of the solver's order (would not end by the deadline): the plan in hand")
    stats["plan"] = inc[3]
    return inc


def start_order(sm: StaticModel, ports: bool, inc: Optional[PlanInHand], stats: dict) -> list[int]:
    """The order a peer starts from, as ``ordering`` starts: the better on the model of its
    nearest-neighbour order and its farthest-first insertion; on the octile model with a fallback
    plan in hand, the fallback's order (already that insertion, repaired: not built again).
    ``stats["solver_start"]`` names it and ``stats["start_cost"]`` is its model cost (cells)."""
    from tidyplan.search.construct import nearest
    from tidyplan.search.surrogate import tour_cost

    if len(sm.obj_np) == 0:
        return []
    A = sm.arrays
    cands = {"nearest": np.asarray(nearest(*A), dtype=np.int64)}
    if inc is not None and not ports:
        cands["fallback's insertion"] = np.asarray(inc[1], dtype=np.int64)
    else:
        cands["insertion"] = np.asarray(insertion(farthest_first(sm), *A), dtype=np.int64)
    costs = {k: float(tour_cost(o, *A)) for k, o in cands.items()}
    name = min(costs, key=costs.get)
    stats.update(solver_start=name, start_cost=costs[name])
    return [int(j) for j in cands[name]]


#: A peer's order gets an exact final plan on the large-floor path only where this many of its
#: estimates fit in the time left (beside the quick plan's reserve), and keeps ``PEER_EXACT_KEEP``
#: of them: the estimate comes from the quick legs' speed, and at load 8 an exact plan took 1.5 times
#: it (ortools at 500x500/500: 10.56 s of a 10 s budget). A quick-leg plan of the same order cost
#: 0.015% more there.
PEER_EXACT_ROOM = 6.0
PEER_EXACT_KEEP = 2.0


def final_reserve(meter, stats: dict, rate: float, quick: float) -> tuple[bool, float]:
    """(whether the solver's order gets an exact plan, seconds kept for the final plan) on the
    large-floor path, decided before the solver runs from the estimate ``exact_estimate``
    (``PEER_EXACT_ROOM``, ``PEER_EXACT_KEEP``); else a quick-leg plan and its reserve ``quick``."""
    est = exact_estimate(stats, rate)
    stats["exact_estimate_s"] = est
    if meter.deadline is None:
        return True, 0.0
    if meter.remaining() - quick > PEER_EXACT_ROOM * est:
        return True, PEER_EXACT_KEEP * est + 0.01
    meter.cut("exact evaluation (too slow for the budget on this floor): quick legs instead")
    return False, quick


def peer_plan(name: str, mdp, meter, k_near: int, max_memory: float, solve) -> tuple[np.ndarray, dict]:
    """The frame of an external order solver (``ortools``, ``lkh``): (primitive actions, stats).

    Refuses a floor whose exact evaluation alone exceeds ``max_memory``; then a plan in hand
    (``fallback``), a model that fits (``model``), the start order ``ordering`` starts from
    (``start_order``), ``solve(sm, base, reserve, stats) -> order`` (with at least two jobs; it
    keeps to ``meter`` itself and may start from ``base``), and the final plan (``final``), or
    greedy's where that is better (``greedy_floor``, ``floored``). On a small floor (no fallback)
    ``base`` is exactly evaluated first (``first_exact``: the plan in hand, and the price of the
    final plan); on a large one the final plan is priced from the fallback's measured speed
    (``final_reserve``), as ``ordering`` prices it: an exact evaluation of the start order there
    took 1.4-3.3 s of a 10 s budget, all of it taken from the solver."""
    from tidyplan.errors import PlannerRefusedError, TidyplanError
    from tidyplan.search.evaluate import evaluator_for

    world = mdp.world
    floor_b, model_b = memory_estimate(world)
    if floor_b > max_memory:
        raise PlannerRefusedError(
            f"{name}: the exact evaluation of this {world.width}x{world.height} floor needs about {floor_b:,} bytes, "
            f"over max_memory={max_memory:.3g}; use greedy, or raise max_memory")
    ev = evaluator_for(mdp)
    stats: dict = {"memory_estimate": floor_b + model_b}
    inc, rate, reserve = fallback(world, ev, meter, stats)
    if first_plan_only(meter, inc, stats):
        plan = inc
    else:
        floor = greedy_floor(mdp, meter, stats)
        sm, ports = model(world, ev, meter, stats, k_near, reserve, rate, max_memory)
        base = start_order(sm, ports, inc, stats)
        if inc is None:
            inc, exact_ok, reserve, rate = first_exact(ev, base, inc, meter, reserve, rate, stats)
        else:
            exact_ok, reserve = final_reserve(meter, stats, rate, reserve)
        order = solve(sm, base, reserve, stats) if world.n_objects >= 2 else base
        plan = floored(final(ev, order, inc, meter, rate, exact_ok, stats), floor, stats)
        if plan is floor:
            stats["plan"] = "greedy"
    travel, order, actions = plan[:3]

    if actions is None or not np.isfinite(travel):  # pragma: no cover - a bug, not an instance
        raise TidyplanError(f"{name}: the repaired order cannot be executed")
    stats.update(order=[int(j) for j in order], t_total=travel * world.s_per_cell + world.t_handling,
                 exact_evals=ev.n_evals, budget=meter.report())
    stats["wall_s"] = stats["budget"]["used_s"]
    return np.asarray(actions, dtype=np.int64), stats
