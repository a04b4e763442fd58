"""``pyvrp``: PyVRP's routing for fleets (SPEC 9; optional extra ``tidyplan[pyvrp]``).

It plans fleet instances only (``plan_fleet``: ``tidyplan.planners.peers.fleet_pyvrp`` on the fleet
routing model, executed by the fleet path layer and judged); a plain single-robot instance is
refused (``ortools``, ``lkh`` and ``ordering`` plan those). Install with ``pip install pyvrp``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Optional

import tidyplan.planners.params as P
from tidyplan.errors import PlannerRefusedError
from tidyplan.planners.base import Budget, Plan, Planner, register_planner


@register_planner("pyvrp")
@dataclass
class PyvrpPlanner(Planner):
    """PyVRP's iterated local search on the fleet routing model; makespan by bisection on the
    shift duration.

    Parameters:
        seed: PyVRP's random seed (with an iterations budget the plan is a function of it).
    """

    seed: int = P.seed()

    default_budget: ClassVar[Budget] = Budget(seconds=10.0)
    spends_budget: ClassVar[bool] = True
    iteration_means: ClassVar[str] = "one PyVRP iteration (its MaxIterations, over every solve of the bisection)"

    def plan(self, mdp, budget: Optional[Budget] = None) -> Plan:
        from tidyplan.planners.peers.fleet_pyvrp import import_pyvrp

        import_pyvrp()  # the install hint first
        raise PlannerRefusedError(f"{self.name}: plans fleets only (SPEC 9: fleet: or robot.capacity > 1); for one "
                                  f"robot use ortools, lkh or ordering")

    def plan_fleet(self, fw, budget: Optional[Budget] = None) -> tuple:
        """A SPEC 9 fleet plan (PyVRP on the fleet routing model, executed by the fleet path layer)
        and its stats. Returns ``(FleetPlan, stats)``; the runner judges it."""
        from tidyplan.planners.peers.fleet_pyvrp import import_pyvrp, solve_fleet_pyvrp
        from tidyplan.planners.peers.fleet_routes import plan_fleet_routes

        import_pyvrp()

        def solve(model, fw_, meter, time_left, stats):
            stats["seed"] = self.seed
            return solve_fleet_pyvrp(model, fw_, meter, time_left, stats)

        return plan_fleet_routes(self.name, fw, self.resolve_budget(budget), solve)
