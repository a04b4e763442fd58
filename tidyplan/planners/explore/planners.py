"""``frontier``, ``frontier_ordering``, ``coverage`` and ``tour``: the heuristic planners of partial observability.

Each is a planner (parameters only) whose ``observing_controller(map_world, observe, budget)``
makes the episode's controller (``ExploreController``). On a fully observed instance ``plan`` is
its counterpart's plan (greedy or ordering): with nothing to find, the rules reduce to it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Optional

import tidyplan.planners.params as P
from tidyplan.model.observe import Observe
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, Plan, Planner, register_planner
from tidyplan.planners.explore.controller import ExploreController
from tidyplan.planners.greedy import GreedyPlanner
from tidyplan.planners.ordering import OrderingPlanner


class _ExplorePlanner(Planner):
    coverage: ClassVar[bool] = False

    def tidy_planner(self) -> Planner:  # pragma: no cover - interface
        raise NotImplementedError

    def plan(self, mdp, budget: Optional[Budget] = None) -> Plan:
        """Fully observed: the counterpart's plan (nothing to explore)."""
        p = self.tidy_planner().plan(mdp, budget)
        return Plan(p.actions, planner=self.name, optimal=p.optimal, stats=dict(p.stats, fully_observed=True))

    def observing_controller(self, map_world: World, observe: Observe, budget: Optional[Budget] = None):
        """The controller of one episode under partial observability (``budget``: per re-plan)."""
        return ExploreController(map_world, observe, self.tidy_planner(), self.resolve_budget(budget),
                                 coverage=self.coverage, name=self.name)


@register_planner("frontier")
@dataclass
class FrontierPlanner(_ExplorePlanner):
    """TidyBot's greedy over the known objects; with none known, drive to the nearest frontier cell."""

    iteration_means: ClassVar[str] = "nothing: frontier ignores the budget (greedy and frontier rules, no search)"

    def tidy_planner(self) -> Planner:
        return GreedyPlanner()


@register_planner("frontier_ordering")
@dataclass
class FrontierOrderingPlanner(_ExplorePlanner):
    """Re-planning ``ordering`` over the known objects, with frontier's exploration rule.

    The budget applies to each re-plan (a new object known, or a deviation).

    Parameters:
        seed: the ordering's random seed.
        exact_max_s: the ordering's exact-DP threshold (seconds; 0 = never).
    """

    seed: int = P.seed()
    exact_max_s: float = P.number(0.2, 0)

    default_budget: ClassVar[Budget] = Budget(seconds=0.3)
    spends_budget: ClassVar[bool] = True
    needs_limit: ClassVar[bool] = True
    iteration_means: ClassVar[str] = "per re-plan: one ordering LNS move"

    def tidy_planner(self) -> Planner:
        return OrderingPlanner(seed=self.seed, exact_max_s=self.exact_max_s)


@register_planner("coverage")
@dataclass
class CoveragePlanner(FrontierOrderingPlanner):
    """Look, then plan: sweep viewpoints that cover the floor (greedy set cover, nearest-neighbour
    order), then tidy with ``ordering`` (re-planned like frontier_ordering if more turns up).

    Parameters:
        seed: the ordering's random seed.
        exact_max_s: the ordering's exact-DP threshold (seconds; 0 = never).
    """

    coverage: ClassVar[bool] = True
    default_budget: ClassVar[Budget] = Budget(seconds=1.0)


@register_planner("tour")
@dataclass
class TourPlanner(_ExplorePlanner):
    """Tidy and look along one tour of the known jobs and the live viewpoints, re-planned on news.

    The tour from the robot over the known jobs and the cover viewpoints still seeing a wanted
    cell is ordered by local search (or-opt, 2-opt) at each decision; the robot does its first
    node. Once nothing is left to see, ``ordering`` tidies the rest.

    Parameters:
        seed: the endgame ordering's random seed.
        exact_max_s: the endgame ordering's exact-DP threshold (seconds; 0 = never).
    """

    seed: int = P.seed()
    exact_max_s: float = P.number(0.2, 0)

    default_budget: ClassVar[Budget] = Budget(iterations=2000)
    needs_limit: ClassVar[bool] = True  # the endgame ordering gets the budget
    iteration_means: ClassVar[str] = ("per decision: one improving move of the tour's local search (it "
                                      "stops at a local optimum); in the endgame, one ordering LNS move")

    def tidy_planner(self) -> Planner:
        return OrderingPlanner(seed=self.seed, exact_max_s=self.exact_max_s)

    def observing_controller(self, map_world: World, observe: Observe, budget: Optional[Budget] = None):
        """The controller of one episode under partial observability (``budget``: per decision)."""
        from tidyplan.planners.explore.tour import TourController

        return TourController(map_world, observe, self.tidy_planner(), self.resolve_budget(budget), name=self.name)
