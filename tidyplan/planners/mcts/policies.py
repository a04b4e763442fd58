"""Rollout policies (leaf value estimates) of the MCTS planner.

A rollout is given as in MCTS.jl's ``estimate_value``: a name (``"greedy"``: complete the plan with the
cheapest next job, ties lowest index; ``"random"``: complete it with uniformly random doable jobs;
``"ordering"``: the ordering construction on the static port model, see ``ports`` and
``tree.ExactOrderingModel``), a number (a constant cost-to-go in seconds), a function
``f(mdp, state) -> seconds`` or an object with ``estimate_value(mdp, state)``. Names run inside the
jitted search; callables are evaluated per leaf from Python. ``state`` is a ``tidyplan.model.mdp.State``
(in job mode ``carried`` is -1). This module holds the completions on the exact job tables; the
static model's are in ``ports``.
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Real
from typing import Any, Callable, Optional

import numba as nb
import numpy as np

from tidyplan.planners.mcts.jobs import job_row
from tidyplan.model.rng import rng_next

GREEDY, RANDOM, CONST, CALLABLE, ORDERING = 0, 1, 2, 3, 4
INF = np.inf


@dataclass(frozen=True)
class Rollout:
    """A parsed rollout: its kind code, a constant value, and the Python callable (if any)."""

    kind: int
    value: float = 0.0
    fn: Optional[Callable[[Any, Any], float]] = None

    @property
    def label(self) -> str:
        return {GREEDY: "greedy", RANDOM: "random", ORDERING: "ordering", CONST: f"const({self.value:g})"}.get(
            self.kind, getattr(self.fn, "__name__", type(self.fn).__name__)
        )


#: What the planner's ``rollout`` parameter accepts (``rollout_ok``), in words.
ROLLOUT_FORMS = ("'auto', 'greedy', 'ordering', 'random', a finite number of seconds >= 0, a function "
                 "f(mdp, state) or an object with estimate_value(mdp, state)")


def rollout_ok(spec: Any) -> bool:
    """Whether ``spec`` is one of ``ROLLOUT_FORMS`` (the declared range of ``rollout``)."""
    if isinstance(spec, str):
        return spec.lower() in ("auto", "greedy", "ordering", "random")
    if isinstance(spec, Real) and not isinstance(spec, (bool, np.bool_)):
        return bool(np.isfinite(float(spec)) and float(spec) >= 0)
    return callable(getattr(spec, "estimate_value", None)) or callable(spec)


def parse_rollout(spec: Any) -> Rollout:
    """Turn the planner's ``rollout`` parameter into a ``Rollout``; raise ValueError if it is none of the forms."""
    if isinstance(spec, str):
        key = spec.lower()
        if key == "greedy":
            return Rollout(GREEDY)
        if key == "random":
            return Rollout(RANDOM)
        if key == "ordering":
            return Rollout(ORDERING)
        raise ValueError(f"unknown rollout {spec!r}; expected 'greedy', 'random', 'ordering', a number or a callable "
                         "f(mdp, state)")
    if isinstance(spec, Real) and not isinstance(spec, bool):
        return Rollout(CONST, float(spec))
    est = getattr(spec, "estimate_value", None)
    if callable(est):
        return Rollout(CALLABLE, fn=est)
    if callable(spec):
        return Rollout(CALLABLE, fn=spec)
    raise ValueError(f"rollout must be 'greedy', 'random', 'ordering', a number or a callable f(mdp, state), "
                     f"not {spec!r}")


# ----------------------------------------------------------------------------- rng (own state: deterministic)


# ----------------------------------------------------------------------------- job-level completions
@nb.njit(cache=True)
def complete(J, k, done, carried, kind, rng):
    """Seconds to finish from candidate cell ``k`` with mask ``done`` (carrying ``carried`` or -1) by the
    greedy (kind 0) or random (kind 1) job policy; inf if the table store ran out of room."""
    return complete_into(J, k, done, carried, kind, rng, np.empty(0, dtype=np.int64))


@nb.njit(cache=True)
def complete_into(J, k, done, carried, kind, rng, out):
    """``complete`` that also writes the jobs it does into ``out`` (if long enough), -1 padded."""
    for j in range(len(out)):
        out[j] = -1
    nout = 0
    (slot_of, meta, filled, cost, end, gcost, gend, cand, cell2k, static_free, obj_cell, obj_toss, obj_rec,
     rec_cell, w, h, reach, s_per_cell, t_toss, t_pick) = J
    n = len(obj_cell)
    full = (np.int64(1) << n) - 1
    total = 0.0
    if carried >= 0:
        s = job_row(slot_of, meta, filled, cost, end, gcost, gend, cand, cell2k, static_free, obj_cell, obj_toss,
                    obj_rec, rec_cell, w, h, reach, s_per_cell, t_toss, t_pick, done, carried)
        if s < 0:
            return INF
        total += gcost[s, carried, k]
        k = gend[s, carried, k]
        done = done | (np.int64(1) << carried)
        if k < 0:
            return INF
    while done != full:
        best = -1
        bc = INF
        nfeas = 0
        for i in range(n):
            if (done >> i) & 1:
                continue
            s = job_row(slot_of, meta, filled, cost, end, gcost, gend, cand, cell2k, static_free, obj_cell,
                        obj_toss, obj_rec, rec_cell, w, h, reach, s_per_cell, t_toss, t_pick, done, i)
            if s < 0:
                return INF
            c = cost[s, i, k]
            if c == INF:
                continue
            nfeas += 1
            if kind == 0:
                if c < bc:
                    bc = c
                    best = i
        if nfeas == 0:
            return INF
        if kind == 1:
            pickn = int(rng_next(rng) * nfeas)
            for i in range(n):
                if (done >> i) & 1:
                    continue
                c = cost[slot_of[done], i, k]
                if c == INF:
                    continue
                if pickn == 0:
                    best = i
                    bc = c
                    break
                pickn -= 1
        s = slot_of[done]
        if nout < len(out):
            out[nout] = best
            nout += 1
        total += bc
        k = end[s, best, k]
        done = done | (np.int64(1) << best)
    return total
