"""Internals of the ``mcts`` planner, on the one search engine ``tidyplan.search.tree``: job tables
(``jobs``), the leaf models (``tree``: exact job tables, ``porttree``: port prefixes at scale,
``stochastic``: sampled jobs under noise), the search driver both paths share (``search``) with the
exact path (``exact``) and the static one (``scale``), rollouts (``policies``), the static port model
(``ports``), the fallback plan and the cost estimates. The planner itself (parameters and wiring)
is ``tidyplan.planners.mcts.planner.MCTSPlanner``."""
