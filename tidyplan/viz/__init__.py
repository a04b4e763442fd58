"""Figures and animations of tidyplan instances, plans and results (matplotlib, Agg only).

Nothing here uses pyplot or shows a window: every figure is a ``Figure`` on its own Agg canvas,
written to a file. Importing this package does not change the user's matplotlib backend.
"""

from tidyplan.viz.animate import animate_plans, check_animation_path
from tidyplan.viz.draw import draw_instance, save_instance_png
from tidyplan.viz.fleet import animate_fleet, draw_fleet, save_fleet_png
from tidyplan.viz.plots import plot_budget_curves, plot_improvement, plot_scaling

__all__ = [
    "draw_instance",
    "save_instance_png",
    "animate_plans",
    "animate_fleet",
    "draw_fleet",
    "save_fleet_png",
    "check_animation_path",
    "plot_budget_curves",
    "plot_improvement",
    "plot_scaling",
]
