"""Planners behind one interface; see ``base`` for the plug-in API."""

from tidyplan.planners.base import Budget, BudgetMeter, Plan, Planner, available_planners, make_planner, register_planner, resolve_planner
from tidyplan.planners.greedy import GreedyPlanner

__all__ = [
    "Budget", "BudgetMeter", "Plan", "Planner", "available_planners", "make_planner", "register_planner",
    "resolve_planner", "GreedyPlanner",
]
