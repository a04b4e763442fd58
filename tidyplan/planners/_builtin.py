"""Imports the built-in planners so that their ``register_planner`` decorators run."""

from . import greedy  # noqa: F401
from . import value_iteration  # noqa: F401
from . import mcts  # noqa: F401
from . import ordering  # noqa: F401
from . import ortools_planner  # noqa: F401  (OR-Tools is imported only when it plans)
from . import lkh_planner  # noqa: F401  (elkai is imported only when it plans)
from . import rtdp  # noqa: F401
