"""Job ordering with capacity 1: exact order evaluation, exact DP for few jobs, LNS for many.

Public helpers (see docs/ordering.md):

* ``evaluate_order(mdp, order, state=None) -> (seconds, actions)``: the cheapest plan doing the
  jobs in that order (approach cells chosen jointly), e.g. as an MCTS rollout or value estimate.
* ``OrderEvaluator``: the same, in travel cells, with a repair mode for orders that block themselves.
* ``solve_exact(world)``: the (done set, robot cell) DP, proven optimal, for few objects.
* ``build_static`` / ``lower_bound_cells``: the static port model and its certified lower bound,
  from the bound library ``tidyplan.search.bounds`` (ports, static distances, relaxations, rtdp's
  cost-to-go tables).
* ``baseline.baseline_actions``: the SPEC baseline from any floor state (greedy, rtdp), each
  decision searching only as far as it must (``baseline_kernels`` on ``model.wavefront``).

The planners live in ``tidyplan.planners.ordering`` (``ordering``),
``tidyplan.planners.peers.ortools_planner`` (``ortools``) and ``tidyplan.planners.peers.lkh_planner`` (``lkh``);
``budgeted`` is the frame they share under a seconds budget.
"""

from tidyplan.search.bounds import lower_bound_cells
from tidyplan.search.evaluate import OrderEvaluator, evaluate_order, evaluator_for, reference_cost
from tidyplan.search.heldkarp import MAX_DP_OBJECTS, estimate_seconds, solve_exact
from tidyplan.search.bounds.static import StaticModel, build_static

__all__ = [
    "evaluate_order", "OrderEvaluator", "evaluator_for", "reference_cost",
    "solve_exact", "estimate_seconds", "MAX_DP_OBJECTS",
    "StaticModel", "build_static", "lower_bound_cells",
]
