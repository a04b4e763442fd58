"""tidyplan: planning how a mobile manipulator tidies a cluttered floor.

The public API is what this module re-exports; nothing else is promised.

Example::

    import tidyplan as tp
    sc = tp.load_instances("scenarios/small.yaml")[0]
    world = tp.World.from_scenario(sc)
    mdp = tp.CleanupMDP(world)
    plan = tp.make_planner("greedy").plan(mdp)
    print(tp.simulate(world, plan.actions).t_total)

Names are imported lazily (PEP 562): ``import tidyplan`` loads no planner, numba kernel,
OR-Tools, matplotlib or Gymnasium until a name that needs it is first used, so the command line
and ``import tidyplan`` start fast. ``from tidyplan import X`` and ``tidyplan.X`` work as before.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

from tidyplan._version import __version__

#: public name -> the submodule (relative to this package) that defines it
_LAZY: dict[str, str] = {
    **dict.fromkeys(("PLACE", "action_name", "pick"), "tidyplan.model.actions"),
    **dict.fromkeys(("EpisodeFailedError", "InfeasibleScenarioError", "InvalidPlanError", "PlannerRefusedError", "ScenarioError",
                     "StepLimitError", "StrandedError", "TidyplanError", "UnknownPlannerError"), "tidyplan.errors"),
    "scenario_instances": "tidyplan.model.instances",
    **dict.fromkeys(("load_instances", "load_scenario", "parse_scenario"), "tidyplan.study.files"),
    **dict.fromkeys(("CleanupMDP", "State"), "tidyplan.model.mdp"),
    **dict.fromkeys(("FieldCache", "distance_field"), "tidyplan.model.paths"),
    "Budget": "tidyplan.budget",
    **dict.fromkeys(("GreedyPlanner", "Plan", "Planner", "available_planners", "make_planner",
                     "register_planner", "resolve_planner"), "tidyplan.planners"),
    "MCTSPlanner": "tidyplan.planners.mcts.planner",
    "OrderingPlanner": "tidyplan.planners.ordering",
    "RTDPPlanner": "tidyplan.planners.rtdp.planner",
    **dict.fromkeys(("ValueIterationPlanner", "ValueTable", "solve_values"), "tidyplan.planners.vi.planner"),
    "evaluate_order": "tidyplan.search",
    **dict.fromkeys(("Dynamics", "outcomes"), "tidyplan.model.dynamics"),
    **dict.fromkeys(("Controller", "ReplanController"), "tidyplan.planners.policy"),
    **dict.fromkeys(("controller_for", "run_episode"), "tidyplan.study.closed_loop"),
    "Record": "tidyplan.study.records",
    **dict.fromkeys(("RunTask", "execute"), "tidyplan.study.runner"),
    **dict.fromkeys(("prepare_study", "run_study"), "tidyplan.study.suite"),
    **dict.fromkeys(("DaskExecutor", "LocalExecutor"), "tidyplan.study.executors"),
    **dict.fromkeys(("ObjectSpec", "PlannerSpec", "Scenario", "ScenarioFile"), "tidyplan.model.scenario"),
    **dict.fromkeys(("Result", "simulate"), "tidyplan.model.simulate"),
    **dict.fromkeys(("MapFrame", "MapInfo", "load_map_frame", "read_map_yaml"), "tidyplan.model.maps"),
    **dict.fromkeys(("World", "check_feasible", "feasibility_report"), "tidyplan.model.world"),
    # fleets and baskets (SPEC 9, docs/fleets.md)
    **dict.fromkeys(("Fleet", "RobotSpec"), "tidyplan.model.scenario"),
    "FleetWorld": "tidyplan.fleet.world",
    **dict.fromkeys(("FleetPlan", "Place", "Wait"), "tidyplan.fleet.plan"),
    "FleetPlanError": "tidyplan.errors",
    **dict.fromkeys(("FleetResult", "judge"), "tidyplan.fleet.judge"),
    # fleet front ends: the judged plan as states, plan files (docs/fleets.md)
    **dict.fromkeys(("FleetReplay", "replay_fleet"), "tidyplan.fleet.replay"),
    **dict.fromkeys(("read_fleet_plan", "write_fleet_plan"), "tidyplan.study.fleet_export"),
}

__all__ = [
    "PLACE", "action_name", "pick",
    "EpisodeFailedError", "InfeasibleScenarioError", "InvalidPlanError", "PlannerRefusedError", "ScenarioError", "StepLimitError",
    "StrandedError", "TidyplanError", "UnknownPlannerError",
    "load_instances", "scenario_instances",
    "CleanupMDP", "State",
    "FieldCache", "distance_field",
    "Budget", "GreedyPlanner", "Plan", "Planner", "available_planners", "make_planner", "register_planner",
    "resolve_planner",
    "MCTSPlanner", "OrderingPlanner", "RTDPPlanner", "ValueIterationPlanner", "ValueTable", "solve_values",
    "evaluate_order",
    "Dynamics", "outcomes", "Controller", "ReplanController", "controller_for", "run_episode",
    "Record", "RunTask", "execute", "prepare_study", "run_study", "DaskExecutor", "LocalExecutor",
    "ObjectSpec", "PlannerSpec", "Scenario", "ScenarioFile", "load_scenario", "parse_scenario",
    "Result", "simulate",
    "MapFrame", "MapInfo", "load_map_frame", "read_map_yaml",
    "World", "check_feasible", "feasibility_report",
    "Fleet", "RobotSpec", "FleetWorld", "FleetPlan", "Place", "Wait", "FleetPlanError",
    "FleetResult", "judge",
    "FleetReplay", "replay_fleet", "read_fleet_plan", "write_fleet_plan",
    "__version__",
]


def __getattr__(name: str) -> Any:
    """Import the submodule behind a public name on first use and cache the name here."""
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'tidyplan' has no attribute {name!r}")
    value = getattr(importlib.import_module(mod, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


class _Package(types.ModuleType):
    """Keeps a public name that is also a submodule's name (``simulate``) bound to the function:
    importing ``tidyplan.model.simulate`` would otherwise rebind ``tidyplan.model.simulate`` to the module, as
    the eager ``from .simulate import simulate`` used to prevent."""

    def __setattr__(self, name: str, value: Any) -> None:
        if (isinstance(value, types.ModuleType) and _LAZY.get(name) == f".{name}"
                and value.__name__ == f"{__name__}.{name}" and hasattr(value, name)):
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


if TYPE_CHECKING:  # static tools see the real names; nothing is imported at run time
    from tidyplan.model.actions import PLACE, action_name, pick  # noqa: F401
    from tidyplan.planners.policy import Controller, ReplanController  # noqa: F401
    from tidyplan.study.closed_loop import controller_for, run_episode  # noqa: F401
    from tidyplan.model.dynamics import Dynamics, outcomes  # noqa: F401
    from tidyplan.errors import (EpisodeFailedError, InfeasibleScenarioError, InvalidPlanError, PlannerRefusedError, ScenarioError,  # noqa: F401
                         StepLimitError, StrandedError, TidyplanError, UnknownPlannerError)
    from tidyplan.study.executors import DaskExecutor, LocalExecutor  # noqa: F401
    from tidyplan.model.instances import scenario_instances  # noqa: F401
    from tidyplan.study.files import load_instances, load_scenario, parse_scenario  # noqa: F401
    from tidyplan.model.mdp import CleanupMDP, State  # noqa: F401
    from tidyplan.search import evaluate_order  # noqa: F401
    from tidyplan.model.paths import FieldCache, distance_field  # noqa: F401
    from tidyplan.budget import Budget  # noqa: F401
    from tidyplan.planners import (GreedyPlanner, Plan, Planner, available_planners, make_planner,  # noqa: F401
                           register_planner, resolve_planner)
    from tidyplan.planners.mcts.planner import MCTSPlanner  # noqa: F401
    from tidyplan.planners.ordering import OrderingPlanner  # noqa: F401
    from tidyplan.planners.rtdp.planner import RTDPPlanner  # noqa: F401
    from tidyplan.planners.vi.planner import ValueIterationPlanner, ValueTable, solve_values  # noqa: F401
    from tidyplan.study.records import Record  # noqa: F401
    from tidyplan.study.runner import RunTask, execute  # noqa: F401
    from tidyplan.model.scenario import ObjectSpec, PlannerSpec, Scenario, ScenarioFile  # noqa: F401
    from tidyplan.model.simulate import Result, simulate  # noqa: F401
    from tidyplan.study.suite import prepare_study, run_study  # noqa: F401
    from tidyplan.model.world import World, check_feasible, feasibility_report  # noqa: F401
    from tidyplan.model.scenario import Fleet, RobotSpec  # noqa: F401
    from tidyplan.fleet.world import FleetWorld  # noqa: F401
    from tidyplan.fleet.plan import FleetPlan, Place, Wait  # noqa: F401
    from tidyplan.errors import FleetPlanError  # noqa: F401
    from tidyplan.fleet.judge import FleetResult, judge  # noqa: F401
    from tidyplan.fleet.replay import FleetReplay, replay_fleet  # noqa: F401
    from tidyplan.study.fleet_export import read_fleet_plan, write_fleet_plan  # noqa: F401
