"""Which planner ``tidyplan animate -p NAME`` draws: the scenario file's entry for NAME, if any.

``run`` without ``--planner`` runs the file's ``planners:`` entries with their parameters and
budgets; ``animate`` draws one planner, so ``-p NAME`` picks the file's entry whose label is NAME,
else the first whose planner name is NAME, with that entry's parameters and budget (a budget
ladder: its last, largest rung). A NAME the file does not list runs with the planner's own
defaults, and the command says so: a tuned policy is never silently swapped for the default one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

from tidyplan.model.scenario import BudgetModel, PlannerSpec, budget_label


@dataclass(frozen=True)
class Chosen:
    """The planner to draw: the label it is shown under, its spec and budget, and a note for the user."""

    label: str
    spec: PlannerSpec
    budget: Optional[BudgetModel]
    note: Optional[str] = None


def file_entry(name: str, specs: Optional[Sequence[PlannerSpec]]) -> Optional[PlannerSpec]:
    """The entry of ``specs`` labelled ``name``, else the first one of planner ``name``, else None."""
    specs = list(specs or ())
    return next((s for s in specs if s.label_ == name), None) or next((s for s in specs if s.name == name), None)


def choose(name: str, specs: Optional[Sequence[PlannerSpec]], flag: str = "--planner") -> Chosen:
    """The file's entry for ``name`` (see the module doc), or ``name`` with its defaults and a note."""
    spec = file_entry(name, specs)
    if spec is None:
        listed = ", ".join(dict.fromkeys(s.label for s in specs or ())) or "none"
        return Chosen(name, PlannerSpec(name), None,
                      f"note: {flag} {name} is not among the file's planners ({listed}); it runs with its default "
                      f"parameters and budget")
    ladder = spec.budget_ladder()
    note = None
    if len(ladder) > 1:
        note = (f"note: {flag} {name}: the file gives a budget ladder of {len(ladder)}; the animation uses its "
                f"last budget, {budget_label(ladder[-1])}")
    return Chosen(spec.label, spec, ladder[-1], note)
