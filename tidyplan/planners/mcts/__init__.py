"""Internals of the ``mcts`` planner: job tables (``jobs``), the flat-array UCT tree (``tree``),
rollout policies (``policies``), the static port model and its order-prefix tree for large floors
(``ports``, ``porttree``, ``scale``), and open-loop sampling under noise (``stochastic``). The
planner itself is ``tidyplan.planners.mcts.planner.MCTSPlanner``."""
