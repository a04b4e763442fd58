"""Moved to the bound library: ``tidyplan.search.bounds.cost_to_go`` (this name stays importable)."""

from tidyplan.search.bounds.cost_to_go import *  # noqa: F401,F403
from tidyplan.search.bounds.cost_to_go import __all__  # noqa: F401
