"""``pomdppy``: pomdp-py's POMCP (the standard library's, optional) as a peer of ``pomcp``.

The same decision problem as ``pomcp``, searched by ``pomdp_py.POMCP`` instead of tidyplan's
engine: at every decision the controller (``PomdpPyController``, a ``PomcpController`` with its
``_search`` replaced) builds pomcp's macro model (``tidyplan.planners.pomcp.model``: the same
macros, "do job k" and "go look at region b", the same look regions, and ``particles`` layouts
of the unseen objects drawn exactly from the same belief), hands it to pomdp-py as a black-box
generative model and follows the root action with the highest value. What pomdp-py does is its
own: a history tree branching on observations (the objects a macro reveals), UCB1 with
``exploration_const = c_uct`` times the root's estimated cost to go, rollouts to the end with the
base policy (the nearest known job, else the look with least seconds per wanted cell; pomcp's
``leaf: rollout``), undiscounted, up to ``max_depth`` macros in all. The particles are drawn in
turn (the k-th simulation of a decision starts on particle k mod ``particles``), so a search is
deterministic; the tree is rebuilt at every decision from the exact belief (pomdp-py's own
particle update is not used). Carrying, the endgame once every object is known, and following a
macro move by move are ``pomcp``'s (``PomcpController``), so the two differ in the search alone,
and the judge (``tidyplan.study.po_episode``) replays every action.

Budget per decision: iterations are pomdp-py simulations; under a seconds budget the search runs
in short slices between budget checks. Install with ``pip install pomdp-py`` (``tidyplan[pomdp]``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Optional

import tidyplan.model.limits as L
import tidyplan.planners.params as P
from tidyplan.errors import TidyplanError
from tidyplan.model.observe import Observe
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, Plan, Planner, register_planner
from tidyplan.planners.explore.controller import STRAND_RISK
from tidyplan.planners.ordering import OrderingPlanner

def import_pomdp_py():
    """The ``pomdp_py`` module, or a one-line ``TidyplanError`` saying how to install it."""
    try:
        import pomdp_py
    except ImportError:
        raise TidyplanError("the pomdppy planner needs pomdp-py: pip install pomdp-py (or tidyplan[pomdp])") from None
    return pomdp_py


@register_planner("pomdppy")
@dataclass
class PomdpPyPlanner(Planner):
    """pomdp-py's POMCP on pomcp's macros, belief particles and simulator (a peer; optional extra).

    The default budget is 300 simulations per decision, pomcp's.

    Parameters:
        c_uct: UCB1 exploration constant, times the root's estimated cost to go (seconds).
        max_depth: macros per simulation, the tree's and the rollout's together.
        particles: layouts of the unseen objects per decision, drawn exactly from the belief
            (at most the iterations budget); simulations take them in turn.
        regions: looks listed per node (the best by seconds per wanted cell).
        tiles: the floor is cut into about tiles x tiles look regions.
        seed: particle stream, and the endgame ordering's seed.
        exact_max_s: the endgame ordering's exact-DP threshold (seconds).
    """

    c_uct: float = P.number(0.1, 0)
    max_depth: int = P.integer(60, 1, P.MAX_DEPTH)
    particles: int = P.integer(300, 1, 100_000)
    regions: int = P.integer(3, 1, L.MAX_OBJECTS)
    tiles: int = P.integer(5, 1, L.MAX_SIDE)
    seed: int = P.seed()
    exact_max_s: float = P.number(0.02, 0)

    # pomcp's model settings that the peer keeps fixed (``PomcpController`` reads them)
    looks: ClassVar[str] = "tiles"
    path_k: ClassVar[int] = 0
    c_tour: ClassVar[float] = 0.0
    c_explore: ClassVar[float] = 0.0
    leaf: ClassVar[str] = "rollout"
    paired: ClassVar[int] = 0
    control: ClassVar[bool] = False
    strand_risk: ClassVar[float] = STRAND_RISK  # the macros' rule for lifting a place object, as pomcp's

    default_budget: ClassVar[Budget] = Budget(iterations=300)
    spends_budget: ClassVar[bool] = True
    needs_limit: ClassVar[bool] = True
    iteration_means: ClassVar[str] = "per decision: one pomdp-py POMCP simulation (tree descent and rollout to the end)"

    def plan(self, mdp, budget: Optional[Budget] = None) -> Plan:
        """Fully observed: nothing to look for, so the plan is ``ordering``'s (as ``pomcp``'s)."""
        import_pomdp_py()
        p = OrderingPlanner(seed=self.seed).plan(mdp, budget)
        return Plan(p.actions, planner=self.name, optimal=p.optimal, stats=dict(p.stats, fully_observed=True))

    def observing_controller(self, map_world: World, observe: Observe, budget: Optional[Budget] = None):
        """The controller of one episode under partial observability (``budget``: per decision)."""
        pomdp_py = import_pomdp_py()
        from tidyplan.planners.peers.pomdppy_controller import PomdpPyController

        return PomdpPyController(map_world, observe, self.resolve_budget(budget), self, pomdp_py)


__all__ = ["PomdpPyPlanner", "import_pomdp_py"]
