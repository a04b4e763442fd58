"""Scenario files as a study and the command line load them: validated whole, before any work.

``tidyplan.model.scenario`` validates a file's content (and refuses a ``module:Class`` planner
without ``allow_import``) without knowing any planner; the functions here add the check of its
``planners:`` entries against the registry (``tidyplan.planners.specs``: names, parameters and
their ranges, what can act under ``observe:``), so that a bad planner is a one-line
``ScenarioError`` naming the file and the field before anything is drawn or run. These are the
public ``tidyplan.parse_scenario``, ``tidyplan.load_scenario`` and ``tidyplan.load_instances``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional, Union

import tidyplan.model.scenario as model_files
from tidyplan.model.instances import scenario_instances
from tidyplan.model.scenario import Scenario, ScenarioFile
from tidyplan.planners.specs import check_planner_specs


def parse_scenario(data: Any, path: str = "<scenario>", *, allow_import: bool = False) -> ScenarioFile:
    """Validate already-parsed YAML data, planners included; raise ``ScenarioError`` naming
    ``path`` and the field. A ``module:Class`` planner imports its module only with ``allow_import``."""
    sf = model_files.parse_scenario(data, path, allow_import=allow_import)
    check_planner_specs(sf, path, allow_import=allow_import)
    return sf


def load_scenarios(path: Union[str, Path], *, allow_import: bool = False) -> list[ScenarioFile]:
    """Read and validate every scenario of a YAML file (``tidyplan.model.scenario.load_scenarios``),
    planners included."""
    sfs = model_files.load_scenarios(path, allow_import=allow_import)
    for k, sf in enumerate(sfs):
        check_planner_specs(sf, str(path) if len(sfs) == 1 else f"{path} (document {k + 1})", allow_import=allow_import)
    return sfs


def load_scenario(path: Union[str, Path], *, allow_import: bool = False) -> ScenarioFile:
    """Read and validate a file holding exactly one scenario, planners included."""
    sf = model_files.load_scenario(path, allow_import=allow_import)
    check_planner_specs(sf, str(path), allow_import=allow_import)
    return sf


def load_instances(path: Union[str, Path], *, seed: Optional[int] = None, episodes: Optional[int] = None,
                   allow_import: bool = False) -> list[Scenario]:
    """Every instance of a validated file, planners included (``tidyplan.model.instances.scenario_instances``
    of each scenario; ``seed``/``episodes`` override the file's ``random:``)."""
    return [sc for sf in load_scenarios(path, allow_import=allow_import)
            for sc in scenario_instances(sf, seed=seed, episodes=episodes, path=str(path))]


__all__ = ["load_instances", "load_scenario", "load_scenarios", "parse_scenario"]
