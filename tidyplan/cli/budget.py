"""``--budget 2s`` / ``5000it`` / ``2s,5000it``: one compute budget from the command line that
replaces the scenario file's budgets (ladders included) before the study is prepared."""

from __future__ import annotations

import dataclasses
import re
from typing import Optional, Sequence

from tidyplan.cli.flags import shown
from tidyplan.errors import TidyplanError
from tidyplan.model import limits as L
from tidyplan.model.scenario import BudgetModel, PlannerSpec

_PART = re.compile(r"^\s*(?P<num>[0-9]+(?:\.[0-9]*)?|\.[0-9]+)\s*(?P<unit>s|it)\s*$", re.ASCII)
_HELP = "expected seconds like 2s, iterations like 5000it, or both: 2s,5000it (digits 0-9)"
_SECONDS = f"seconds must be more than 0 and at most {L.MAX_SECONDS:g} (a day)"
_ITERATIONS = f"iterations must be a whole number 1..{L.MAX_ITERATIONS}"
REFERENCE = "greedy"


def parse_budget(text: str) -> BudgetModel:
    """``"2s"`` -> seconds=2, ``"5000it"`` -> iterations=5000, ``"2s,5000it"`` -> both.

    Digits are ASCII (0-9) and every value is checked against the file format's ranges
    (``tidyplan.model.limits``), so a bad value is one ``TidyplanError`` naming ``--budget``."""
    seconds: Optional[float] = None
    iterations: Optional[int] = None
    where = f"--budget {shown(text)}"
    for part in str(text).split(","):
        m = _PART.match(part)
        if m is None:
            raise TidyplanError(f"{where}: {_HELP}")
        num, unit = m["num"], m["unit"]
        if unit == "s":
            if seconds is not None:
                raise TidyplanError(f"{where}: seconds given twice; {_HELP}")
            seconds = float(num)  # a huge number of digits reads as inf: out of range below
            if not 0 < seconds <= L.MAX_SECONDS:
                raise TidyplanError(f"{where}: {_SECONDS}; {_HELP}")
        else:
            if iterations is not None:
                raise TidyplanError(f"{where}: iterations given twice; {_HELP}")
            if "." in num:
                raise TidyplanError(f"{where}: {_ITERATIONS}; {_HELP}")
            digits = num.lstrip("0") or "0"
            if len(digits) > len(str(L.MAX_ITERATIONS)) or not 1 <= int(digits) <= L.MAX_ITERATIONS:
                raise TidyplanError(f"{where}: {_ITERATIONS}; {_HELP}")
            iterations = int(digits)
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
