"""``--budget 2s`` / ``5000it`` / ``2s,5000it``: one compute budget from the command line that
replaces the scenario file's budgets (ladders included) before the study is prepared."""

from __future__ import annotations

import dataclasses
import re
from typing import Optional, Sequence

from tidyplan.errors import TidyplanError
from tidyplan.model.scenario import BudgetModel, PlannerSpec

_PART = re.compile(r"^\s*(?P<num>\d+(?:\.\d*)?|\.\d+)\s*(?P<unit>s|it)\s*$")
_HELP = "expected seconds like 2s, iterations like 5000it, or both: 2s,5000it"
REFERENCE = "greedy"


def parse_budget(text: str) -> BudgetModel:
    """``"2s"`` -> seconds=2, ``"5000it"`` -> iterations=5000, ``"2s,5000it"`` -> both."""
    seconds: Optional[float] = None
    iterations: Optional[int] = None
    for part in str(text).split(","):
        m = _PART.match(part)
        if m is None:
            raise TidyplanError(f"--budget {text!r}: {_HELP}")
        num, unit = m["num"], m["unit"]
        if unit == "s":
            if seconds is not None:
                raise TidyplanError(f"--budget {text!r}: seconds given twice; {_HELP}")
            seconds = float(num)
            if seconds <= 0:
                raise TidyplanError(f"--budget {text!r}: seconds must be positive; {_HELP}")
        else:
            if iterations is not None:
                raise TidyplanError(f"--budget {text!r}: iterations given twice; {_HELP}")
            if "." in num:
                raise TidyplanError(f"--budget {text!r}: iterations must be a whole number; {_HELP}")
            iterations = int(num)
            if iterations < 1:
                raise TidyplanError(f"--budget {text!r}: iterations must be at least 1; {_HELP}")
    return BudgetModel(iterations=iterations, seconds=seconds)


def override_budgets(file_specs: Optional[Sequence[PlannerSpec]], names: Sequence[str],
                     budget: BudgetModel) -> list[PlannerSpec]:
    """The planner list a study runs with ``budget`` in place of the file's budgets.

    With ``--planner`` names, those planners (plain names, as without ``--budget``) each get the
    budget; without, every planner of the file (else greedy alone) gets it except greedy, the
    reference, which ignores budgets anyway. A ladder becomes the one budget."""
    if names:
        return [PlannerSpec(n, budget=budget) for n in names]
    specs = list(file_specs or [PlannerSpec(REFERENCE)])
    return [s if s.name == REFERENCE else dataclasses.replace(s, budget=budget, budgets=None) for s in specs]
