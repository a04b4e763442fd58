"""Exact expectations under SPEC 8's prior on small homes: every layout of the objects, enumerated.

``prior_layouts(sc)`` lists every layout the random generator can draw for the map of instance
``sc`` (tidyplan.model.instances: the objects' kinds as in ``sc``, ``toss`` first; cells uniform
and distinct on the free cells other than the start; each object's receptacle uniform; infeasible
draws redrawn, so dropped here). ``expected_t_total`` runs a planner's controller on each through
the one judge (``run_po_episode``) and weighs the replayed ``t_total``s: the exact expectation a
policy is judged by, with no sampling error (for a stochastic controller, at its fixed seed).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from itertools import combinations, product
from math import comb
from typing import Optional

import numpy as np

from tidyplan.errors import InfeasibleScenarioError, StrandedError, TidyplanError
from tidyplan.model.scenario import ObjectSpec, Scenario
from tidyplan.model.world import World, check_feasible
from tidyplan.study.po_episode import map_world, run_po_episode

#: Most layouts ``prior_layouts`` enumerates before it refuses.
MAX_LAYOUTS = 200_000


def count_layouts(sc: Scenario) -> int:
    """How many layouts ``prior_layouts`` would list (before the feasibility check)."""
    world = map_world(sc)
    free = int(world.static_free.sum()) - 1
    toss = sum(o.primitive == "toss" for o in sc.objects)
    place = len(sc.objects) - toss
    return comb(free, toss) * comb(free - toss, place) * len(sc.receptacles) ** place


def prior_layouts(sc: Scenario, max_layouts: int = MAX_LAYOUTS) -> list[Scenario]:
    """Every feasible layout of ``sc``'s objects under the generator's prior, each equally likely."""
    n_lay = count_layouts(sc)
    if n_lay > max_layouts:
        raise TidyplanError(f"{sc.name}: {n_lay:,} layouts to enumerate, over {max_layouts:,}; use a smaller home or "
                            f"fewer objects")
    world = map_world(sc)
    w = world.width
    cells = [int(c) for c in np.flatnonzero(world.static_free) if int(c) != int(world.start)]
    toss = [o for o in sc.objects if o.primitive == "toss"]
    place = [o for o in sc.objects if o.primitive != "toss"]
    recs = [name for name, _ in sc.receptacles]
    out = []
    for tc in combinations(cells, len(toss)):
        rest = [c for c in cells if c not in tc]
        for pc in combinations(rest, len(place)):
            for rr in product(recs, repeat=len(place)):
                objs = [ObjectSpec((c % w, c // w), "toss", o.receptacle, o.name) for c, o in zip(tc, toss)]
                objs += [ObjectSpec((c % w, c // w), "place", r, o.name) for c, r, o in zip(pc, rr, place)]
                lay = replace(sc, objects=tuple(objs))
                try:
                    check_feasible(World.from_scenario(lay))
                except InfeasibleScenarioError:
                    continue
                out.append(lay)
    return out


@dataclass
class Expectation:
    """A planner's exact expected ``t_total`` over the layouts (and every layout's figure)."""

    planner: str
    mean: float
    t_totals: list
    plan_s: float
    controller_value: Optional[float] = None  # po_vi: the DP's own optimum, for the check
    stranded: int = 0  # layouts where the policy lifted an object it then could not put down (left out of mean)
    per_layout: list = field(default_factory=list)  # per layout its t_total, None where it stranded


def expected_t_total(planner, layouts: list[Scenario], budget=None, label: str = "") -> Expectation:
    """Run ``planner``'s observing controller on every layout (each with its own fresh controller,
    noise-free) through the judge; the mean of the replayed t_totals. An episode that strands
    (``StrandedError``: no policy could finish it from there) is counted in ``stranded`` and left
    out of the mean, which is then over the layouts the policy finishes."""
    totals, plan_s, value, stranded, per = [], 0.0, None, 0, []
    for lay in layouts:
        ctl = planner.observing_controller(map_world(lay), lay.observe, planner.resolve_budget(budget))
        try:
            res = run_po_episode(World.from_scenario(lay), ctl, np.random.default_rng(0), planner=label or planner.name)
        except StrandedError:
            stranded += 1
            per.append(None)
            continue
        totals.append(res.t_total)
        per.append(res.t_total)
        plan_s += res.plan_s
        value = getattr(ctl, "expected", value)
    mean = float(np.mean(totals)) if totals else float("nan")
    return Expectation(label or planner.name, mean, totals, plan_s, value, stranded, per)


__all__ = ["prior_layouts", "count_layouts", "expected_t_total", "Expectation", "MAX_LAYOUTS"]
