"""The ``pomcp`` planner: parameters, and the controller it makes for each episode."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Optional

import tidyplan.model.limits as L
import tidyplan.planners.params as P
from tidyplan.model.observe import Observe
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, Plan, Planner, register_planner
from tidyplan.planners.ordering import OrderingPlanner

#: Most particles of the paired set drawn per decision (each holds a layout of the unseen objects).
MAX_PAIRED = 100_000


@register_planner("pomcp")
@dataclass
class PomcpPlanner(Planner):
    """MCTS over macro actions (do a known job, go look at a region) on exact belief particles.

    Particles are drawn exactly from the belief over the unseen objects; root children are
    compared on paired particles with a control variate for the layout's difficulty; anytime per
    decision, with bounded tree reuse. The default budget is 300 simulations per decision, the
    same search on every machine.

    Parameters:
        c_uct: UCT exploration constant (costs scaled by the root's estimated cost to go).
        c_explore: seconds per still-unseen object added to the leaf estimate (None: 0.36 x the
            seconds to cross the floor's longer side: 80 s on explore.yaml's 50x50, where 80 was
            tuned, and 8 s on a 5x5 home, where 80 made the search leave cells behind).
        regions: looks listed per node (the best by seconds per wanted cell).
        tiles: the floor is cut into about tiles x tiles look regions (each at least 2 radius + 1
            wide).
        cell_looks: on a floor of at most this many stand cells every stand cell is its own look
            region instead (tiles at least 2 radius + 1 wide leave a small home one to four looks).
        cell_regions: looks listed per node on such a floor (at least regions): neighbouring cells
            see nearly the same, so the 3 best are nearly one look.
        max_depth: macros per simulation in the tree.
        max_nodes: tree memory cap (nodes).
        reuse_nodes: most nodes kept when the taken child's subtree is reused.
        seed: particle stream, and the endgame ordering's seed.
        exact_max_s: the endgame ordering's exact-DP threshold (seconds).
        leaf: estimate (nearest-neighbour completion plus c_explore) or rollout (the base policy on
            the particle, then the estimate; slower and measured worse) or tour (the same with looks
            at the nearest cover viewpoint still seeing a wanted cell; measured worse on h1).
        path_k: sight simulated every path_k cells along a macro's path (0: end points only; 1: the
            whole path, step by step; measured no better at the default budget).
        c_tour: weight of the leaf's nearest-neighbour tour over the regions that still hold wanted
            unseen cells (0: off; measured no better).
        looks: look targets: tiles (per tile the cell seeing most wanted cells) or cover (greedy
            cover viewpoints of the wanted cells; measured no better).
        paired: common random numbers at the root: the k-th simulation of every root child runs
            on particle k mod P of one set drawn per decision, P at most paired and the iterations
            budget; drawn inside the decision's budget, and refused up front where the set would
            not fit the memory guard (0: a fresh particle each).
        control: with paired, a control variate: each simulation's return is lowered by its
            particle's root estimate, less the mean root estimate over the set in use (how much
            harder that layout is than the set's average).
        strand_risk: a known place object is a job only when no layout of the unseen objects could
            close every way to its receptacle once it is lifted, or when the chance that they fill
            the smallest such cut is at most this (0: never lift at any risk; 0.01 keeps the
            large floors' place jobs, where three unseen objects filling a door is a one in a
            million chance, and defers the lift on a small home whose one door an unseen object
            may hold). Lifting at risk may strand the episode (``StrandedError``).
    """

    c_uct: float = P.number(0.1, 0)
    c_explore: Optional[float] = P.number(None, 0, none=True)
    regions: int = P.integer(3, 1, L.MAX_OBJECTS)
    tiles: int = P.integer(5, 1, L.MAX_SIDE)
    max_depth: int = P.integer(6, 1, P.MAX_DEPTH)
    max_nodes: int = P.integer(50_000, 1)
    reuse_nodes: int = P.integer(10_000, 1)
    seed: int = P.seed()
    exact_max_s: float = P.number(0.02, 0)
    leaf: str = P.choice("estimate", "estimate", "rollout", "tour")
    path_k: int = P.integer(0, 0, L.MAX_SIDE)
    c_tour: float = P.number(0.0, 0)
    looks: str = P.choice("tiles", "tiles", "cover")
    cell_looks: int = P.integer(100, 0)
    cell_regions: int = P.integer(12, 1, L.MAX_OBJECTS)
    paired: int = P.integer(300, 0, MAX_PAIRED)
    control: bool = P.flag(True)
    strand_risk: float = P.number(0.01, 0, 1)

    default_budget: ClassVar[Budget] = Budget(iterations=300)
    spends_budget: ClassVar[bool] = True
    needs_limit: ClassVar[bool] = True
    iteration_means: ClassVar[str] = "per decision: one simulation (a particle down the macro tree and its leaf estimate)"

    def plan(self, mdp, budget: Optional[Budget] = None) -> Plan:
        """Fully observed: nothing to look for, so the plan is ``ordering``'s."""
        p = OrderingPlanner(seed=self.seed).plan(mdp, budget)
        return Plan(p.actions, planner=self.name, optimal=p.optimal, stats=dict(p.stats, fully_observed=True))

    def observing_controller(self, map_world: World, observe: Observe, budget: Optional[Budget] = None):
        """The controller of one episode under partial observability (``budget``: per decision)."""
        from tidyplan.planners.pomcp.controller import PomcpController

        return PomcpController(map_world, observe, self.resolve_budget(budget), self)
