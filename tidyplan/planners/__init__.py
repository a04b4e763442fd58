"""Planners behind one interface; see ``base`` for the plug-in API.

Importing this package registers every built-in planner (``_builtin``), so the registry in
``base`` is complete before any name is resolved, without ``base`` importing a planner.
"""

from tidyplan.planners.base import Budget, BudgetMeter, Plan, Planner, available_planners, make_planner, register_planner, resolve_planner
from tidyplan.planners.greedy import GreedyPlanner
from tidyplan.planners import _builtin  # noqa: F401,E402  (registers the built-ins)

__all__ = [
    "Budget", "BudgetMeter", "Plan", "Planner", "available_planners", "make_planner", "register_planner",
    "resolve_planner", "GreedyPlanner",
]
