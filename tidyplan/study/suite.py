"""Studies: every planner and budget of a scenario file on every instance, through an executor,
written as each run completes, skipping runs already in the output directory."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

from tidyplan.model.instances import scenario_instances
from tidyplan.study.runner import Record, RunTask, check_planners, expand_tasks, planner_specs
from tidyplan.model.scenario import ScenarioFile
from tidyplan.study.files import load_scenarios
from tidyplan.study.store import ResultStore


@dataclass
class Study:
    """The validated tasks of a study, before any planning."""

    file: str
    scenarios: list[ScenarioFile]
    tasks: list[RunTask]


def prepare_study(path, planner_names: Sequence[str] = (), *, seed: Optional[int] = None,
                  episodes: Optional[int] = None, scenarios: Optional[list[ScenarioFile]] = None,
                  allow_import: bool = False) -> Study:
    """Validate the file, draw its instances and check its planners; nothing is run yet.

    ``allow_import``: the file's ``module:Class`` planners may import their modules."""
    sfs = scenarios if scenarios is not None else load_scenarios(path, allow_import=allow_import)
    _check_cli_names(planner_names)
    tasks: list[RunTask] = []
    for sf in sfs:
        insts = scenario_instances(sf, seed=seed, episodes=episodes, path=str(path))
        specs = planner_specs(planner_names, sf.planners, reference="frontier" if sf.observe is not None else "greedy")
        check_planners(specs, str(path))
        if sf.observe is not None:
            from tidyplan.planners.specs import check_observing_planners

            check_observing_planners(specs, str(path), lambda i: "--planner")  # the file's own were checked at load
        tasks += expand_tasks(insts, specs, str(path))
    return Study(str(path), sfs, tasks)


def _check_cli_names(names: Sequence[str]) -> None:
    """Planner names given on the command line: an unknown one is named with its flag and a hint."""
    from tidyplan.errors import UnknownPlannerError
    from tidyplan.planners.base import available_planners, resolve_planner
    from tidyplan.model.scenario import did_you_mean

    for name in names:
        try:
            resolve_planner(name)
        except UnknownPlannerError as exc:
            close = "" if ":" in name else did_you_mean(name, available_planners())
            raise UnknownPlannerError(f"--planner {name}: {close[2:] + ' ' if close else ''}{exc}") from None


def run_study(study: Study, executor, *, out: Optional[ResultStore] = None,
              on_record: Optional[Callable[[Record, bool], None]] = None) -> list[Record]:
    """Run the study's tasks not yet in ``out``; return all its records in task order.

    ``on_record(record, cached)`` sees each record: first those loaded from ``out`` (cached=True),
    then each new one as it completes (it is already written to ``out`` by then). While it runs it
    holds ``out``'s writer lock: a second study on the same directory gets ``StoreInUseError``."""
    if out is None:
        return _run(study, executor, None, on_record)
    with out.writing():  # one writer per --out directory; a second run is refused here
        return _run(study, executor, out, on_record)


def _run(study: Study, executor, out: Optional[ResultStore],
         on_record: Optional[Callable[[Record, bool], None]]) -> list[Record]:
    have: dict[tuple, Record] = {}
    if out is not None:
        out.repair()
        have = {r.key: r for r in out.load()}
    todo = [t for t in study.tasks if t.key not in have]
    if on_record:
        for t in study.tasks:
            if t.key in have:
                on_record(have[t.key], True)
    for rec in executor.run(todo):
        have[rec.key] = rec
        if out is not None:
            out.append(rec)
        if on_record:
            on_record(rec, False)
    records = [have[t.key] for t in study.tasks]
    if out is not None:
        out.write_csv()
    return records
