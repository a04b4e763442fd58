"""Imports the built-in planners so that their ``register_planner`` decorators run (the package
``tidyplan.planners`` imports this module, so every import of a planner module completes the registry)."""

from tidyplan.planners import greedy  # noqa: F401
import tidyplan.planners.vi.planner as value_iteration  # noqa: F401
import tidyplan.planners.po_vi.planner as po_vi  # noqa: F401
import tidyplan.planners.mcts.planner as mcts  # noqa: F401
from tidyplan.planners import ordering  # noqa: F401
import tidyplan.planners.peers.ortools_planner as ortools_planner  # noqa: F401  (OR-Tools is imported only when it plans)
import tidyplan.planners.peers.lkh_planner as lkh_planner  # noqa: F401  (elkai is imported only when it plans)
import tidyplan.planners.peers.pyvrp_planner as pyvrp_planner  # noqa: F401  (PyVRP is imported only when it plans)
import tidyplan.planners.peers.pomdppy_planner as pomdppy_planner  # noqa: F401  (pomdp-py is imported only when it plans)
import tidyplan.planners.rtdp.planner as rtdp  # noqa: F401
from tidyplan.planners.explore import planners as explore_planners  # noqa: F401
import tidyplan.planners.pomcp.planner as pomcp  # noqa: F401
