"""The ``po_vi`` planner and its controller: follow the belief DP's optimal macro, move by move."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar, Optional

import tidyplan.model.limits as L
from tidyplan.errors import PlannerRefusedError
import tidyplan.planners.params as P
from tidyplan.model.actions import PICK0, PLACE
from tidyplan.model.observe import Observe
from tidyplan.model.paths import moves_along
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, Plan, Planner, register_planner
from tidyplan.planners.po_vi.dp import MAX_STATES, BeliefDP, known_key

_DP: dict = {}


def belief_dp(map_world: World, observe: Observe, n_objects: int, n_toss: int, max_states: int = MAX_STATES,
              name: str = "po_vi") -> BeliefDP:
    """The DP of one map and prior, kept for the last one asked (the layouts of one home share it)."""
    m = map_world
    key = (m.width, m.height, int(m.start), int(m.reach), m.static_free.tobytes(), m.rec_cell.tobytes(),
           float(m.s_per_cell), float(m.t_toss), float(m.t_pick), observe, int(n_objects), int(n_toss), int(max_states))
    hit = _DP.get(key)
    if hit is None:
        _DP.clear()
        hit = _DP[key] = BeliefDP(m, observe, n_objects, n_toss, max_states, name)
    return hit


class PoViController:
    """Acts on a ``POView``: at each decision the DP's optimal macro (a look: drive through quiet
    cells to the first cell showing unseen candidate cells; a pick or a place), queued as moves."""

    def __init__(self, map_world: World, observe: Observe, planner: "PoViPlanner", name: str = "po_vi"):
        self.map, self.observe, self.planner, self.name = map_world, observe, planner, name
        self.dp: Optional[BeliefDP] = None
        self.queue: list[int] = []
        self.replans = 0
        self.plan_s = 0.0
        self.expected: Optional[float] = None

    def notify(self, deviated: bool) -> None:
        if deviated:
            self.queue.clear()

    def act(self, view) -> int:
        t0 = time.perf_counter()
        if self.dp is None:
            n = view.n_objects
            toss = n if self.planner.toss < 0 else self.planner.toss
            observe = self.observe if view.observe is None else view.observe
            self.dp = belief_dp(self.map, observe, n if n is not None else 0, toss, self.planner.max_states, self.name)
            self.expected = self.dp.root_value()
        if not self.queue:
            self._decide(view)
        self.plan_s += time.perf_counter() - t0
        return self.queue.pop(0)

    def _decide(self, view) -> None:
        dp = self.dp
        seen = dp.seen_bits(view.seen)
        known = known_key(view.objects, view.status)
        n_toss = sum(1 for o in known if o[1])
        if n_toss > dp.n_toss or len(known) - n_toss > dp.n - dp.n_toss:
            kind, have = ("toss", dp.n_toss) if n_toss > dp.n_toss else ("place", dp.n - dp.n_toss)
            raise PlannerRefusedError(f"{self.name}: found more {kind} objects than its prior holds ({have} of {dp.n}: "
                                      f"toss={dp.n_toss}); set po_vi's toss to the scenario's number of toss objects "
                                      f"(random.toss)")
        c = int(view.cell)
        best = dp.decision(c, seen, known)
        if best is None:
            raise RuntimeError(f"{self.name}: no decision at cell {list(self.map.xy(c))} (nothing left to do?)")
        dist, parent, edge = dp.quiet_field(c, seen, known)
        kind, target = best[0], best[-1]
        if kind == "look":
            cells = _path(parent, edge[target][1]) + [target]
        else:
            cells = _path(parent, target)
        acts = moves_along(cells, self.map.width)
        if kind == "place":
            acts.append(PLACE)
        elif kind == "pick":
            kid = next(o.id for o in view.objects if int(o.cell) == best[1])
            acts.append(PICK0 + int(kid))
        self.queue = acts
        self.replans += 1


def _path(parent: dict, target: int) -> list[int]:
    out = [int(target)]
    while parent[out[-1]] >= 0:
        out.append(int(parent[out[-1]]))
    out.reverse()
    return out


@register_planner("po_vi")
@dataclass
class PoViPlanner(Planner):
    """The Bayes-optimal policy under SPEC 8's prior on small homes: an exact DP over beliefs.

    The belief is the robot's cell, the seen candidate cells and the known objects; the unseen
    objects lie uniformly on distinct unseen candidate cells, ``toss`` of all the objects toss
    objects and the rest place objects with a receptacle uniform over the receptacles (the random
    generator's rule). Needs ``count_known: true``; refuses homes whose DP would pass
    ``max_states``. Optimal without noise (under ``dynamics:`` it acts on the same values).

    Parameters:
        toss: how many of the objects are toss objects (-1: all of them).
        max_states: most belief states memoised before the planner refuses.
    """

    toss: int = P.integer(-1, -1, L.MAX_OBJECTS)
    max_states: int = P.integer(MAX_STATES, 1)

    iteration_means: ClassVar[str] = "nothing: po_vi ignores the budget (an exact DP, refused beyond max_states)"

    def plan(self, mdp, budget: Optional[Budget] = None) -> Plan:
        """Fully observed: nothing to look for, so the plan is ``vi``'s (the exact optimum)."""
        from tidyplan.planners.vi.planner import ValueIterationPlanner

        p = ValueIterationPlanner().plan(mdp, budget)
        return Plan(p.actions, planner=self.name, optimal=p.optimal, stats=dict(p.stats, fully_observed=True))

    def observing_controller(self, map_world: World, observe: Observe, budget: Optional[Budget] = None):
        """The controller of one episode under partial observability (the budget is ignored)."""
        return PoViController(map_world, observe, self, self.name)


__all__ = ["PoViPlanner", "PoViController", "belief_dp"]
