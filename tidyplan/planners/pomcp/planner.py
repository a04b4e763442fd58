"""The ``pomcp`` planner: parameters, and the controller it makes for each episode."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Optional

from tidyplan.model.observe import Observe
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, Plan, Planner, register_planner
from tidyplan.planners.ordering import OrderingPlanner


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
        c_explore: seconds per still-unseen object added to the leaf estimate.
        regions: looks listed per node (the best by seconds per wanted cell).
        tiles: the floor is cut into about tiles x tiles look regions (each at least 2 radius + 1
            wide).
        max_depth: macros per simulation in the tree.
        max_nodes: tree memory cap (nodes).
        reuse_nodes: most nodes kept when the taken child's subtree is reused.
        seed: particle stream, and the endgame ordering's seed.
        exact_max_s: the endgame ordering's exact-DP threshold (seconds).
        leaf: estimate (nearest-neighbour completion plus c_explore) or rollout (the base policy on
            the particle, then the estimate; slower and measured worse).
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
    """

    c_uct: float = 0.1
    c_explore: float = 80.0
    regions: int = 3
    tiles: int = 5
    max_depth: int = 6
    max_nodes: int = 50_000
    reuse_nodes: int = 10_000
    seed: int = 0
    exact_max_s: float = 0.02
    leaf: str = "estimate"
    path_k: int = 0
    c_tour: float = 0.0
    looks: str = "tiles"
    paired: int = 300
    control: bool = True

    default_budget: ClassVar[Budget] = Budget(iterations=300)
    spends_budget: ClassVar[bool] = True
    iteration_means: ClassVar[str] = "per decision: one simulation (a particle down the macro tree and its leaf estimate)"

    def __post_init__(self) -> None:
        if self.leaf not in ("rollout", "estimate"):
            raise ValueError(f"pomcp.leaf: expected 'rollout' or 'estimate', got {self.leaf!r}")
        if self.looks not in ("tiles", "cover"):
            raise ValueError(f"pomcp.looks: expected 'tiles' or 'cover', got {self.looks!r}")
        if not isinstance(self.control, bool):
            raise ValueError(f"pomcp.control: expected true or false, got {self.control!r}")
        if isinstance(self.paired, bool) or not isinstance(self.paired, int) or self.paired < 0:
            raise ValueError(f"pomcp.paired: expected an integer >= 0, got {self.paired!r}")
        for name in ("regions", "tiles", "max_depth", "max_nodes", "reuse_nodes"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"pomcp.{name}: expected a positive integer, got {v!r}")
        if isinstance(self.path_k, bool) or not isinstance(self.path_k, int) or self.path_k < 0:
            raise ValueError(f"pomcp.path_k: expected an integer >= 0, got {self.path_k!r}")
        for name in ("c_uct", "c_explore", "c_tour"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0:
                raise ValueError(f"pomcp.{name}: expected a number >= 0, got {v!r}")

    def plan(self, mdp, budget: Optional[Budget] = None) -> Plan:
        """Fully observed: nothing to look for, so the plan is ``ordering``'s."""
        p = OrderingPlanner(seed=self.seed).plan(mdp, budget)
        return Plan(p.actions, planner=self.name, optimal=p.optimal, stats=dict(p.stats, fully_observed=True))

    def observing_controller(self, map_world: World, observe: Observe, budget: Optional[Budget] = None):
        """The controller of one episode under partial observability (``budget``: per decision)."""
        from tidyplan.planners.pomcp.controller import PomcpController

        return PomcpController(map_world, observe, self.resolve_budget(budget), self)
