"""``pomcp``: MCTS over macro actions on belief particles, for ``observe:`` scenarios
(docs/observability.md). ``planner`` registers it; ``controller`` decides; ``model`` is its leaf
model on the one engine (``tidyplan.search.tree``); the belief is ``tidyplan.model.belief``."""
