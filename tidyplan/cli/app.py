"""The ``tidyplan`` command line: run, sweep, animate, show, validate, reproduce, planners.

Errors a user can fix (bad files, unknown planners, refused work) print one line naming the file,
the field and the fix, and exit with status 2; nothing is half-written.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import sys
import textwrap
from dataclasses import replace
from pathlib import Path
from typing import Optional, Sequence

from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from tidyplan import __version__
from tidyplan.cli.console import make_console, print_table
from tidyplan.cli.flags import (ECHO_CHARS, SCHEDULER_FORMS, check_out_dir, check_out_file, scheduler_address, shown,
                                whole_number)
from tidyplan.cli.tables import Col, fitted_table, fitted_tables
from tidyplan.errors import TidyplanError
from tidyplan.model import limits as L

EXIT_USAGE = 2
#: the longest FILE argument taken (Linux's PATH_MAX)
MAX_PATH = 4096
#: --workers: at most this many local processes
MAX_WORKERS = 1024
#: animate: the frame rate and frame cap it takes (every frame is held in memory until written)
MAX_FPS, MAX_FRAMES = 100, 2000

SEED = whole_number("--seed", 0, L.MAX_SEED)
EPISODES = whole_number("--episodes", 1, L.MAX_EPISODES)
EPISODE = whole_number("--episode", 0, L.MAX_EPISODES - 1)
WORKERS = whole_number("--workers", 1, MAX_WORKERS)

DESCRIPTION = """\
tidyplan: plan how a mobile manipulator tidies a cluttered floor.

Every plan is replayed by one simulator of the canonical model; reported times
are replayed ones."""

RUN_EPILOG = """\
The planners run are --planner names if given, else the file's planners: list,
else greedy. greedy (TidyBot's nearest-object baseline) always runs as the
reference for improvements. With --json, stdout holds one JSON array of records
(scenario, episode, planner, t_total, t_travel, t_handling, plan_s, optimal,
valid, ...); progress goes to stderr. A run that fails is a record too (valid
false, failure, failure_kind; the table counts it), never the end of a study.

examples:
  tidyplan run scenarios/large.yaml
  tidyplan run scenarios/small.yaml --planner greedy --json
  tidyplan run scenarios/paper.yaml --seed 3 --episodes 5
  tidyplan run my.yaml --planner mypkg.planners:MyPlanner   (mypkg/ in the cwd)
  tidyplan run scenarios/large.yaml --out results/ --workers 2
  tidyplan run scenarios/budgets.yaml --budget 0.5s    (all but greedy at 0.5 s)
  tidyplan run scenarios/large.yaml -p ordering --budget 2s,5000it

A planner entry in the file may give a budget ladder, one run per budget:
  planners: [greedy, {name: mcts, budgets: [{iterations: 100},
                                            {iterations: 1000}]}]
--budget replaces the file's budgets (ladders included) for the --planner
planners, or for all the file's planners but greedy when no --planner is given.
Under observe: only the planners that act on what the robot has seen run
(`tidyplan planners` names them), and frontier is the reference, not greedy.

The first run after an install compiles numba kernels (about 2 min, once; it
says so on stderr); `tidyplan warmup` does it ahead of time."""

SWEEP_EPILOG = """\
example file:
  grid: {size: 10}
  receptacles: [drawer, closet, bin]
  sweep: {size: [25, 50, 100], objects: [5, 10, 20], toss_fraction: 0.5,
          seeds: 3}
  planners: [greedy, vi]

or an explicit list of settings, each with its own cell size if given:
  sweep: {settings: [{size: 100, objects: 40},
                     {size: 1000, objects: 1000, cell_m: 0.05}], seeds: 1}

(grid.size is replaced by each swept size; scenarios/scale.yaml is issue 20's
study)"""

BUDGET_HELP = ("compute budget replacing the file's budgets: seconds (2s), iterations (5000it) or both "
               "(2s,5000it); for the --planner planners, else all the file's planners but greedy")


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are one line: ``error`` raises ``TidyplanError`` (``main`` prints it
    and exits 2) instead of printing the usage block, and values it echoes are cut short."""

    def error(self, message: str):  # type: ignore[override]
        raise TidyplanError(f"{_cut_echoes(message)} (see {self.prog} --help)")


def _cut_echoes(message: str, limit: int = 300) -> str:
    """``message`` with every quoted value and every word longer than ``ECHO_CHARS`` cut short,
    then at most ``limit`` long."""
    message = re.sub(r"'([^']{%d,})'" % (ECHO_CHARS + 1), lambda m: repr(m[1][: ECHO_CHARS - 5] + "..."), message)
    message = re.sub(r"\S{%d,}" % (ECHO_CHARS + 1), lambda m: m[0][: ECHO_CHARS - 3] + "...", message)
    return message if len(message) <= limit else message[: limit - 3] + "..."


def _wrap(text: str) -> str:
    """A description wrapped to 78 columns (raw-description parsers keep line breaks as given)."""
    return textwrap.fill(" ".join(text.split()), 78)


def _executor_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=WORKERS, default=None, metavar="N",
                   help=f"local worker processes, 1..{MAX_WORKERS} (default: one per core; 1 = in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help=f"run on a Dask distributed scheduler: {SCHEDULER_FORMS} (pip install 'tidyplan[dask]')")


def _allow_import_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--allow-import", action="store_true",
                   help="let the file's planners: name module:Class planners, importing (running) that module's "
                        "code; only for files you trust (--planner module:Class needs no flag)")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="tidyplan", description=DESCRIPTION,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"tidyplan {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    run = sub.add_parser("run", help="run planners on every instance of a scenario file",
                         description="Run planners on every instance of a scenario file and compare them.",
                         epilog=RUN_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    run.add_argument("file", help="scenario YAML file (format: README, docs/scenarios.md)")
    run.add_argument("--planner", "-p", action="append", default=[], metavar="NAME",
                     help="planner to run (repeatable): a name from `tidyplan planners` or module:Class")
    run.add_argument("--json", action="store_true", help="print the records as one JSON array on stdout")
    run.add_argument("--seed", type=SEED, default=None,
                     help=f"base seed for random instances, 0..{L.MAX_SEED} (episode k uses seed+k)")
    run.add_argument("--episodes", type=EPISODES, default=None, metavar="K",
                     help=f"number of random instances, 1..{L.MAX_EPISODES}")
    run.add_argument("--out", metavar="DIR", default=None,
                     help="write records.jsonl (as runs finish), records.csv, plots and each run's plan (plans/*.json, "
                          "*.csv: timed steps in metres) here; re-running with the same DIR skips the runs already there")
    run.add_argument("--budget", metavar="BUDGET", default=None, help=BUDGET_HELP)
    _allow_import_arg(run)
    _executor_args(run)

    val = sub.add_parser("validate", help="check a scenario file and report its instances",
                         description="Validate a scenario file: schema, cells, names and feasibility.")
    val.add_argument("file", help="scenario YAML file")
    val.add_argument("--seed", type=SEED, default=None, help=f"base seed for random instances, 0..{L.MAX_SEED}")
    val.add_argument("--episodes", type=EPISODES, default=None, metavar="K",
                     help=f"number of random instances, 1..{L.MAX_EPISODES}")
    val.add_argument("--allow-import", action="store_true",
                     help="let the file's planners: name module:Class planners (their modules are imported to "
                          "check them); without it such a file is refused and nothing is imported")

    sw = sub.add_parser("sweep", help="scalability study over floor sizes and object counts",
                        description=_wrap("Run a scalability sweep: every setting of the file's sweep: section (the "
                                          "size x objects cross product, or its settings: list; each crossed with "
                                          "the robots: and capacity: lists of a fleet sweep), K seeds each; "
                                          "print planning wall and CPU seconds, peak memory, t_total (and a "
                                          "fleet's robots, capacity and makespan), against greedy and the "
                                          "certified gap per setting, with growth exponents fitted on cells and "
                                          "objects, and plot them log-log."),
                        epilog=SWEEP_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    sw.add_argument("file", help="sweep YAML file (a scenario file with a sweep: section)")
    sw.add_argument("--out", metavar="DIR", required=True, help="write records, CSV and plots here; re-running resumes")
    sw.add_argument("--planner", "-p", action="append", default=[], metavar="NAME", help="planner to run (repeatable)")
    sw.add_argument("--budget", metavar="BUDGET", default=None, help=BUDGET_HELP)
    _allow_import_arg(sw)
    _executor_args(sw)

    an = sub.add_parser("animate", help="animate a planner cleaning one instance (GIF or MP4)",
                        description="Animate the cleaning of one instance: objects vanish as they are picked, the "
                                    "carried object rides on the robot, the trail and a clock in seconds are drawn. "
                                    "--vs puts a second planner beside it on the same instance. On a fleet file "
                                    "(SPEC 9) every robot is drawn in its own colour with its basket, as the fleet "
                                    "judge replays the plan.")
    an.add_argument("file", help="scenario YAML file")
    an.add_argument("--planner", "-p", required=True, metavar="NAME",
                    help="planner to animate: the file's planners: entry with this label, else the first of "
                         "this name (its parameters and budget; a ladder's last budget); a planner the file "
                         "does not list runs with its defaults, and the command says so")
    an.add_argument("--vs", metavar="NAME", default=None, help="a second planner (chosen the same way), drawn "
                                                               "side by side")
    an.add_argument("--out", required=True, metavar="FILE", help="output .gif (or .mp4 where ffmpeg exists)")
    an.add_argument("--episode", type=EPISODE, default=0, metavar="K", help="which instance of the file (default 0)")
    an.add_argument("--seed", type=SEED, default=None, help=f"base seed for random instances, 0..{L.MAX_SEED}")
    an.add_argument("--fps", type=whole_number("--fps", 1, MAX_FPS), default=10,
                    help=f"frames per second, 1..{MAX_FPS} (default 10)")
    an.add_argument("--max-frames", type=whole_number("--max-frames", 2, MAX_FRAMES), default=400,
                    help=f"frame cap, 2..{MAX_FRAMES}; long plans are subsampled (default 400)")
    _allow_import_arg(an)

    sh = sub.add_parser("show", help="draw one instance as a PNG",
                        description="Draw one instance of a scenario file (obstacles, receptacles, objects, start; "
                                    "on a fleet file every robot on its start in its own colour).")
    sh.add_argument("file", help="scenario YAML file")
    sh.add_argument("--out", required=True, metavar="FILE", help="output PNG")
    sh.add_argument("--episode", type=EPISODE, default=0, metavar="K", help="which instance of the file (default 0)")
    sh.add_argument("--seed", type=SEED, default=None, help=f"base seed for random instances, 0..{L.MAX_SEED}")
    _allow_import_arg(sh)

    rep = sub.add_parser("reproduce", help="reproduce the seed paper's two published rows",
                         description="Reproduce the seed paper's published baseline and MDP times with its own "
                                     "model (tidyplan.seed), beside the canonical model's greedy and exact vi "
                                     "on the same scenes.")
    rep.add_argument("--json", action="store_true", help="print the rows as JSON")

    pl = sub.add_parser("planners", help="list the available planners, or one planner's parameters",
                        description=_wrap("List built-in planners and those installed through the tidyplan.planners "
                                          "entry points; with a NAME, that planner's parameters (default, type, one "
                                          "line each), its default budget and what one iteration is."),
                        epilog="examples:\n  tidyplan planners\n  tidyplan planners mcts\n\n"
                               "Parameters go in the scenario file: planners: [{name: mcts, c: 2.0}]",
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    pl.add_argument("name", nargs="?", default=None, metavar="NAME", help="a planner name or module:Class")

    ex = sub.add_parser("export", help="write a planner's plan as timed steps in the map frame (JSON, CSV, nav2)",
                        description=_wrap("Plan one instance with one planner, replay it with the simulator and "
                                          "write the plan for a robot: timed steps (pose x, y in metres in the map "
                                          "frame and heading in radians, action, object, receptacle, simulated "
                                          "start and end seconds) as JSON or CSV, or nav2: one YAML list of "
                                          "geometry_msgs/PoseStamped waypoints (frame map) per drive. Formats: "
                                          "docs/maps.md."))
    ex.add_argument("file", help="scenario YAML file")
    ex.add_argument("--planner", "-p", required=True, metavar="NAME", help="planner whose plan is written")
    ex.add_argument("--format", "-f", action="append", default=[], choices=("json", "csv", "nav2"),
                    help="json, csv or nav2 (repeatable; default: all three)")
    ex.add_argument("--out", metavar="DIR", default=".", help="folder for the files (default: the current one)")
    ex.add_argument("--episode", type=int, default=0, metavar="K", help="which instance of the file (default 0)")
    ex.add_argument("--seed", type=int, default=None, help="base seed for random instances")
    ex.add_argument("--budget", metavar="BUDGET", default=None,
                    help="compute budget: seconds (2s), iterations (5000it) or both (default: the planner's)")
    _allow_import_arg(ex)

    wu = sub.add_parser("warmup", help="compile the numba kernels ahead of the first run",
                        description=_wrap("Compile (or load from numba's disk cache) every kernel the built-in "
                                          "planners use, in every mode (fully observed, under noise, under observe:), "
                                          "so that no timed run pays for it; prints how many kernels it compiled or "
                                          "loaded, how long it took and where the cache lives (NUMBA_CACHE_DIR, else "
                                          "__pycache__ beside the installed modules, else numba's user-wide folder). "
                                          "Every study does the same in each of its processes before timing anything; "
                                          "the first run after an install compiles (about two minutes of CPU), later "
                                          "ones load in seconds."),
                        epilog="examples:\n  tidyplan warmup\n  tidyplan warmup -p frontier -p pomcp",
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    wu.add_argument("--planner", "-p", action="append", default=[], metavar="NAME",
                    help="only these built-in planners (repeatable; default: all but ortools and lkh)")
    return p


def _cmd_sweep(args, console: Console, err: Console) -> int:
    from tidyplan.study.executors import make_executor
    from tidyplan.study.store import ResultStore
    from tidyplan.study.suite import prepare_study, run_study
    from tidyplan.study.sweep import fit_growth, fleet_point, format_fit, load_sweep, sweep_rows

    sfs, names = _with_budget(load_sweep(args.file, allow_import=args.allow_import), args.planner, args.budget)
    study = prepare_study(args.file, names, scenarios=sfs, allow_import=args.allow_import)
    executor = make_executor(args.workers, args.scheduler)
    _cold_note(err)
    store = ResultStore(args.out)
    with store.writing():  # one writer per --out, plots included
        resumed = _Resumed(err, len(study.tasks), store.dir)
        with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                      console=err, transient=True, disable=not err.is_terminal) as prog:
            task = prog.add_task("sweep", total=len(study.tasks))

            def tick(rec, cached):
                resumed.see(cached)
                prog.update(task, advance=1, description=f"{rec.scenario}: {rec.planner}")

            records = run_study(study, executor, out=store, on_record=tick)
        resumed.flush()
        rows = sweep_rows(records, {sf.name: sf.grid.cell_m for sf in sfs}, {sf.name: fleet_point(sf) for sf in sfs})
        print_table(console, _sweep_table(console, args.file, rows, len(records)))
        fits_t, fits_q = fit_growth(rows, "plan_s", GROWTH), fit_growth(rows, "t_total", GROWTH)
        fit_cells = [[p, format_fit(fits_t.get(p, {})), format_fit(fits_q.get(p, {}))]
                     for p in dict.fromkeys(r["planner"] for r in rows)]
        fits, _ = fitted_table(console, [Col("planner", "left"), Col("planning time ~", "left"), Col("t_total ~", "left")],
                               fit_cells, title="fitted growth (log-log least squares over the settings)")
        print_table(console, fits)
        from tidyplan.viz import plot_scaling

        files = [store.jsonl, store.csv]
        _print_failures(err, records)
        for x, f in (("size", "cells"), ("objects", "objects")):
            if len({r[x] for r in rows}) > 1:
                # cells = size^2: a size exponent is twice the cells one
                fits = {p: (2 if x == "size" else 1) * e[f] for p, e in fits_t.items() if f in e}
                files += store.write_figures(lambda stem: plot_scaling(rows, stem, x=x, fits=fits), f"scaling_{x}")
        err.print(f"wrote {len(files)} files to {store.dir}: " + ", ".join(p.name for p in files), markup=False)
        return 0


#: what a sweep's growth is fitted on: the floor's cells and its objects
GROWTH = ("cells", "objects")


def _sweep_table(console: Console, file: str, rows: list, n_records: int):
    """The sweep's table, one row per (planner, setting): planning wall and CPU seconds, peak MB,
    t_total, against greedy, certified gap (columns dropped, last first, where the console is narrow)."""
    per_cell = len({r["cell_m"] for r in rows}) > 1
    fleet = any(r["makespan"] is not None for r in rows)  # SPEC 9: robots, capacity and makespan per point
    cols = [Col("planner", "left"), Col("size"), Col("objects")] + ([Col("cell m")] if per_cell else []) + (
        [Col("robots"), Col("capacity")] if fleet else []) + [
        Col("runs", drop=4), Col("plan s"), Col("cpu s", drop=2), Col("peak MB", drop=3)] + (
        [Col("makespan s")] if fleet else []) + [Col("t_total s"), Col("vs greedy", drop=1), Col("gap", drop=1)]
    cells = []
    for r in rows:
        refused = ", ".join(f"{k} ({r['n_' + k]}/{r['runs']})" for k in ("refused", "failed") if r["n_" + k]) or None
        pct = (lambda x: "-" if x is None else f"{100 * x:+.2f}%")
        cells.append([r["planner"], str(r["size"]), str(r["objects"])] + ([f"{r['cell_m']:g}"] if per_cell else []) + (
            [str(r["robots"]), str(r["capacity"])] if fleet else []) + [
            str(r["runs"]), refused if r["plan_s"] is None else _fmt(r["plan_s"], ".4f"),
            "-" if r["cpu_s"] is None else _fmt(r["cpu_s"], ".3f"),
            "-" if r["peak_mb"] is None else f"{r['peak_mb']:.0f}"] + (
            [refused or "-" if r["makespan"] is None else _fmt(r["makespan"])] if fleet else []) + [
            refused if r["t_total"] is None else _fmt(r["t_total"]) + (f" ({refused})" if refused else ""),
            pct(r["vs_greedy"]), "-" if r["gap"] is None else f"{100 * r['gap']:.2f}%"])
    table, hidden = fitted_table(console, cols, cells, title=f"{file}: scalability ({n_records} runs; means over "
                                                             "the seeds; vs greedy and gap in %)")
    if hidden:
        table.caption = f"not shown at this width: {', '.join(hidden)} (records.csv has every run)"
    return table


#: at most this many failed runs are named one per line (the records hold them all)
_MAX_FAILURE_LINES = 10


def _print_failures(err: Console, records) -> None:
    """One stderr line per failed run (kind, planner, scenario, episode, message), the first
    ``_MAX_FAILURE_LINES`` of them; an invalid plan is a planner bug and says so."""
    failed = [r for r in records if r.failure is not None]
    for r in failed[:_MAX_FAILURE_LINES]:
        bug = " (a planner bug: please report it)" if r.failure_kind == "invalid plan" else ""
        err.print(f"failed ({r.failure_kind}{bug}): {r.planner} [{r.budget_label}] on {r.scenario} episode "
                  f"{r.episode}: {r.failure}", markup=False, highlight=False, soft_wrap=True)
    if len(failed) > _MAX_FAILURE_LINES:
        err.print(f"... and {len(failed) - _MAX_FAILURE_LINES} more failed runs (their records say why: --json, "
                  f"or records.jsonl with --out)", markup=False, highlight=False, soft_wrap=True)


def _print_overruns(err: Console, records) -> None:
    """One stderr warning per run that returned after its seconds budget and grace (its record's
    ``stats.budget.within`` is false), with the planner's own reason where it gave one (the
    ``budget overrun`` cut: even its first valid plan cost more than the budget), the first
    ``_MAX_FAILURE_LINES`` of them."""
    over = [r for r in records if isinstance(r.stats, dict) and isinstance(r.stats.get("budget"), dict)
            and r.stats["budget"].get("within") is False]
    for r in over[:_MAX_FAILURE_LINES]:
        b = r.stats["budget"]
        why = next((c for c in b.get("cut", []) if c.startswith("budget overrun")), None)
        err.print(f"warning: {r.planner} [{r.budget_label}] on {r.scenario} episode {r.episode} used "
                  f"{b['used_s']:.2f} s of a {b['requested_s']:g} s budget"
                  + (f": {why}" if why else " (past the grace of max(0.05 s, 5%))"),
                  markup=False, highlight=False, soft_wrap=True)
    if len(over) > _MAX_FAILURE_LINES:
        err.print(f"... and {len(over) - _MAX_FAILURE_LINES} more runs over their budget (stats.budget.within)",
                  markup=False, highlight=False, soft_wrap=True)


class _Resumed:
    """Counts the runs a study found already done (``cached`` in run_study's callback) and says so
    once: "resumed: N of M runs already in DIR", as soon as the first new run completes (or at
    the end when nothing was left to run)."""

    def __init__(self, err: Console, total: int, where):
        self.err, self.total, self.where = err, total, where
        self.cached, self.said = 0, False

    def see(self, cached: bool) -> None:
        if cached:
            self.cached += 1
        else:
            self.flush()

    def flush(self) -> None:
        if self.cached and not self.said:
            self.said = True
            self.err.print(f"resumed: {self.cached} of {self.total} runs already in {self.where}",
                           markup=False, highlight=False, soft_wrap=True)


def _with_budget(sfs, planners: Sequence[str], budget):
    """(scenario files, planner names) for prepare_study, with ``--budget`` (a ``BudgetModel``,
    parsed by ``_check_flags``) written into each file's planner list (then the names are already in it)."""
    if budget is None:
        return sfs, list(planners)
    from tidyplan.cli.budget import override_budgets

    return [sf.model_copy(update={"planners": override_budgets(sf.planners, planners, budget)}) for sf in sfs], []


def _cold_note(err: Console) -> None:
    """Say once, when numba starts compiling tidyplan's kernels in this process (a cold cache, the
    first run after an install), that it is doing so and for how long; loading never says it."""
    from tidyplan.study.warmup import COLD_ESTIMATE_S, on_first_compile

    on_first_compile(lambda: err.print(f"compiling kernels, first run only: about {COLD_ESTIMATE_S} s of CPU "
                                       f"(see tidyplan warmup)", markup=False, highlight=False, soft_wrap=True))


def _explicit_note(sfs, args) -> Optional[str]:
    """A one-line warning when --episodes/--seed cannot apply: files with explicit objects (and a
    fixed start) describe exactly one instance."""
    given = [f"--{k} {v}" for k, v in (("episodes", args.episodes), ("seed", args.seed)) if v is not None]
    fixed = [sf.name for sf in sfs if sf.random is None and sf.robot.start is not None
             and isinstance(sf.receptacles, dict)]
    if not given or not fixed:
        return None
    which = fixed[0] if len(fixed) == 1 else f"{len(fixed)} of {len(sfs)} scenarios"
    return f"warning: {' and '.join(given)} ignored: {which} has explicit objects (one instance)"


def _pick_instance(args):
    """(instance ``--episode`` of the file, the planners: list of the document it comes from)."""
    from tidyplan.model.instances import scenario_instances
    from tidyplan.study.files import load_scenarios

    episodes = None if args.seed is None else args.episode + 1
    found = [(sc, sf.planners) for sf in load_scenarios(args.file, allow_import=args.allow_import)
             for sc in scenario_instances(sf, seed=args.seed, episodes=episodes, path=str(args.file))]
    if not 0 <= args.episode < len(found):
        raise TidyplanError(f"{args.file}: --episode: expected 0..{len(found) - 1}, got {args.episode}")
    return found[args.episode]


@contextlib.contextmanager
def _writing(out: str):
    """An OS error while writing ``--out`` (a full disk, a place the checks up front could not
    foresee) as one line naming the flag."""
    try:
        yield
    except OSError as exc:
        raise TidyplanError(f"--out {shown(out)}: cannot write it ({exc.strerror or exc}); choose another place") from None


def _cmd_show(args, console: Console) -> int:
    from tidyplan.viz import save_instance_png
    from tidyplan.model.world import World

    sc, _ = _pick_instance(args)
    with _writing(args.out):
        if sc.is_fleet:  # every robot on its start, in its colour (tidyplan/viz/fleet.py)
            from tidyplan.fleet.world import FleetWorld
            from tidyplan.viz.fleet import save_fleet_png

            path = save_fleet_png(FleetWorld.from_scenario(sc), args.out)
        else:
            path = save_instance_png(World.from_scenario(sc), args.out)
    console.print(f"wrote {path}", markup=False)
    return 0


def _cmd_animate(args, console: Console, err: Console) -> int:
    from tidyplan.cli.file_planners import choose
    from tidyplan.model.mdp import CleanupMDP
    from tidyplan.planners.specs import check_observing_planners
    from tidyplan.model.simulate import simulate
    from tidyplan.model.world import World
    from tidyplan.planners.base import make_planner
    from tidyplan.study.runner import budget_from_spec
    from tidyplan.viz import animate_plans, check_animation_path

    check_animation_path(args.out)  # a missing ffmpeg fails now, not after the planning
    sc, specs = _pick_instance(args)
    chosen = [choose(args.planner, specs)] + ([choose(args.vs, specs, "--vs")] if args.vs else [])
    if sc.is_fleet:
        return _animate_fleet(sc, chosen, args, console, err)
    world = World.from_scenario(sc)
    if sc.observe is not None:
        check_observing_planners([c.spec for c in chosen], str(args.file),
                                 lambda i: "--planner" if i == 0 else "--vs")
    # fail on a bad name or parameter before any planning
    entries = [(c.label, make_planner(c.spec.name, **c.spec.params),
                budget_from_spec(None if c.budget is None else c.budget.model_dump())) for c in chosen]
    for c in chosen:
        if c.note:
            err.print(c.note, markup=False, highlight=False)
    if sc.observe is not None:  # draw what the robot has seen: tidyplan/viz/fog.py
        from tidyplan.viz.fog import animate_fog_cli

        with _writing(args.out):
            return animate_fog_cli(world, entries, args, console)
    _cold_note(err)
    plans = []
    for label, planner, budget in entries:
        plan = planner.plan(CleanupMDP(world), budget)
        res = simulate(world, plan.actions, planner=label)
        plans.append((label, plan.actions))
        console.print(f"{label}: t_total {res.t_total:.2f} s", markup=False)
    with _writing(args.out):
        path = animate_plans(world, plans, args.out, fps=args.fps, max_frames=args.max_frames)
    console.print(f"wrote {path}", markup=False)
    return 0


def _animate_fleet(sc, chosen, args, console: Console, err: Console) -> int:
    """``animate`` on a fleet file (SPEC 9): each chosen planner's fleet plan (greedy's baseline or
    a ``plan_fleet`` planner; any other refuses), judged, then drawn robot by robot."""
    from tidyplan.fleet.judge import judge
    from tidyplan.fleet.world import FleetWorld
    from tidyplan.planners.base import make_planner
    from tidyplan.study.runner import budget_from_spec, plan_fleet_instance
    from tidyplan.viz.fleet import animate_fleet

    entries = [(c.label, make_planner(c.spec.name, **c.spec.params),
                budget_from_spec(None if c.budget is None else c.budget.model_dump())) for c in chosen]
    for c in chosen:
        if c.note:
            err.print(c.note, markup=False, highlight=False)
    fw = FleetWorld.from_scenario(sc)
    plans = []
    for label, planner, budget in entries:
        plan, _ = plan_fleet_instance(planner, fw, budget, label)
        res = judge(fw, plan, planner=label)
        plans.append((label, plan))
        console.print(f"{label}: makespan {res.makespan:.2f} s, t_sum {res.t_sum:.2f} s ({fw.n_robots} robots)",
                      markup=False)
    with _writing(args.out):
        path = animate_fleet(fw, plans, args.out, fps=args.fps, max_frames=args.max_frames)
    console.print(f"wrote {path}", markup=False)
    return 0


def _cmd_export(args, console: Console) -> int:
    """Plan one instance, replay it, write the plan files (tidyplan/study/export.py)."""
    from tidyplan.cli.budget import parse_budget
    from tidyplan.model.mdp import CleanupMDP
    from tidyplan.model.simulate import simulate
    from tidyplan.model.world import World
    from tidyplan.planners.base import make_planner
    from tidyplan.study.export import safe_stem, write_plan
    from tidyplan.study.runner import budget_from_spec

    given = parse_budget(args.budget) if isinstance(args.budget, str) else args.budget  # flags may parse it first
    budget = budget_from_spec(given.model_dump()) if given is not None else None
    planner = make_planner(args.planner)  # a bad name fails before the file is planned
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise TidyplanError(f"--out {args.out}: expected a folder, got a file")
    picked = _pick_instance(args)
    sc = picked[0] if isinstance(picked, tuple) else picked  # (instance, its file's planners) where it says
    world = World.from_scenario(sc)
    if sc.observe is not None or not sc.dynamics.deterministic:
        raise TidyplanError(f"{args.file}: export writes an open-loop plan; this file has "
                            f"{'observe:' if sc.observe is not None else 'dynamics:'}, whose runs re-plan as they go: "
                            f"remove it to export the nominal plan")
    plan = planner.plan(CleanupMDP(world), budget)
    res = simulate(world, plan.actions, planner=args.planner)
    stem = safe_stem(sc.name, f"ep{sc.episode}", args.planner.rpartition(":")[2])
    files = write_plan(out, stem, world, plan.actions, args.format or ("json", "csv", "nav2"),
                       {"scenario": sc.name, "episode": sc.episode, "planner": args.planner})
    console.print(f"{args.planner}: t_total {res.t_total:.2f} s (replayed); wrote {', '.join(map(str, files))}",
                  markup=False)
    return 0


def _write_run_plans(store, study, records) -> list:
    """``run --out``: each new open-loop run's plan as ``plans/<scenario>-ep<k>-<label>-<budget>.json/.csv``
    (a fleet run's with every robot's steps: ``tidyplan.study.fleet_export``)."""
    from tidyplan.fleet.world import FleetWorld
    from tidyplan.model.world import World
    from tidyplan.study.export import safe_stem, write_plan
    from tidyplan.study.fleet_export import write_fleet_plan

    by_key = {t.key: t for t in study.tasks}
    files = []
    for r in records:
        actions = getattr(r, "plan_actions", None)
        task = by_key.get(r.key)
        if actions is None or task is None or not r.valid:
            continue
        sc = task.scenario
        stem = safe_stem(sc.name, f"ep{sc.episode}", r.planner, r.budget_label)
        meta = {"scenario": sc.name, "episode": sc.episode, "planner": r.planner, "budget": r.budget_label}
        if sc.is_fleet:
            files += write_fleet_plan(Path(store.dir) / "plans", stem, FleetWorld.from_scenario(sc), actions, meta)
        else:
            files += write_plan(Path(store.dir) / "plans", stem, World.from_scenario(sc), actions, meta=meta)
    return files


def _cmd_reproduce(args, console: Console) -> int:
    from tidyplan.model.mdp import CleanupMDP
    from tidyplan.planners.base import make_planner
    from tidyplan.seed import PAPER_SCENES, reproduce_paper
    from tidyplan.seed.canonical import to_canonical
    from tidyplan.model.simulate import simulate
    from tidyplan.model.world import World, check_feasible

    rows = reproduce_paper()
    for row, ps in zip(rows, PAPER_SCENES):
        world = World.from_scenario(to_canonical(ps.scene))
        check_feasible(world, f"seed scene {ps.label}")
        for key, name in (("canonical_greedy", "greedy"), ("canonical_vi", "vi")):
            plan = make_planner(name).plan(CleanupMDP(world))
            row[key] = simulate(world, plan.actions, planner=name).t_total
            row[key + "_optimal"] = bool(plan.optimal)
    if args.json:
        json.dump(rows, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    cols = [Col("scene", "left"), Col("paper baseline"), Col("paper MDP"), Col("seed baseline"), Col("seed MDP"),
            Col("greedy"), Col("vi (opt.)"), Col("vi vs greedy")]
    cells = [[r["scene"], f"{r['paper_baseline']:.2f}", f"{r['paper_mdp']:.2f}", f"{r['seed_baseline']:.2f}",
              f"{r['seed_mdp']:.2f}", f"{r['canonical_greedy']:.2f}", f"{r['canonical_vi']:.2f}",
              f"{100 * (r['canonical_greedy'] - r['canonical_vi']) / r['canonical_greedy']:+.2f}%"] for r in rows]
    table, _ = fitted_table(console, cols, cells, title="The seed paper reproduced, and the same scenes in the "
                                                        "canonical model (seconds)")
    print_table(console, table)
    console.print("scene: (N, n_obj, n_t). paper: the published figures; seed: tidyplan.seed, the paper's own "
                  "model; greedy and vi (proven optimal): the canonical model on the same scenes.",
                  highlight=False)
    for r in rows:
        console.print(f"{r['scene']}: seed value iteration {r['vi_sweeps']} sweeps in {1e3 * r['vi_seconds']:.1f} ms "
                      f"(first call, JIT compile or cache load: {r['compile_seconds']:.2f} s)")
    return 0


def _cmd_planners(args, console: Console) -> int:
    from tidyplan.cli.planner_info import budget_text, summary_line
    from tidyplan.planners.base import available_planners, resolve_planner

    if args.name is not None:
        return _cmd_planner_detail(args.name, console)
    cells = [[name, summary_line(resolve_planner(name)), budget_text(resolve_planner(name).default_budget)]
             for name in available_planners()]
    table, _ = fitted_table(console, [Col("name", "left"), Col("description", "left"), Col("default budget", "left", 1)],
                            cells, title="planners")
    print_table(console, table)
    from tidyplan.planners.explore import observing_planners

    console.print(f"under observe: (partial observability) these act on what the robot has seen: "
                  f"{', '.join(observing_planners())}.", markup=False, highlight=False)
    console.print("`tidyplan planners NAME` lists a planner's parameters.", markup=False, highlight=False)
    return 0


def _cmd_planner_detail(name: str, console: Console) -> int:
    """One planner: what it is, its default budget, what an iteration is, and its parameters."""
    from tidyplan.cli.planner_info import budget_text, planner_params, summary_line
    from tidyplan.planners.base import resolve_planner

    cls = resolve_planner(name)
    console.print(f"{name}: {summary_line(cls)}", markup=False, highlight=False)
    default = getattr(cls, "default_budget", None)
    how = ("anytime: it searches until the budget is spent" if getattr(cls, "spends_budget", False)
           else "the budget is a cap: it stops as soon as it is done")
    console.print(f"default budget: {budget_text(default)} ({how})", markup=False, highlight=False)
    fleet = getattr(cls, "fleet_budget", None)
    if fleet is not None:  # a planner whose fleet plans (SPEC 9) have a default of their own
        console.print(f"default budget for fleets: {budget_text(fleet)}", markup=False, highlight=False)
    means = getattr(cls, "iteration_means", None)
    if means:
        console.print(f"one iteration: {means}", markup=False, highlight=False)
    params = planner_params(cls)
    if not params:
        console.print("parameters: none", markup=False, highlight=False)
        return 0
    console.print("parameters (name = default, the values it takes, what it does):", markup=False, highlight=False)
    width = max(40, min(console.width, 100))
    for p in params:  # one block each: a four-column table would squeeze the help into a sliver at 80 columns
        for line in textwrap.wrap(f"{p.name} = {p.default}  [{p.type}]", width - 2, subsequent_indent="      "):
            console.print("  " + line, markup=False, highlight=False, soft_wrap=True)
        for line in textwrap.wrap(p.help, width - 6):
            console.print("      " + line, markup=False, highlight=False, soft_wrap=True)
    console.print(f"set them in a scenario file: planners: [{{name: {name}, {params[0].name}: {params[0].default}}}]",
                  markup=False, highlight=False)
    return 0


def _cmd_validate(args, console: Console) -> int:
    from tidyplan.model.instances import scenario_instances
    from tidyplan.study.files import load_scenarios

    for sf in load_scenarios(args.file, allow_import=args.allow_import):
        insts = scenario_instances(sf, seed=args.seed, episodes=args.episodes, path=args.file)
        sc = insts[0]
        ok = f"[green]ok[/green] {escape(str(args.file))}: {escape(sf.name)}:"  # names are not markup
        if sf.sweep is not None:
            sw = sf.sweep
            pts = sw.points(sf.grid.cell_m)
            what = (f"sizes {sw.size} x objects {sw.objects}" if sw.settings is None else
                    "settings " + ", ".join(f"{s}/{n}" + (f"/{c:g}m" if c != sf.grid.cell_m else "") for s, n, c in pts))
            what += "".join(f" x {key} {getattr(sw, key)}" for key in ("robots", "capacity") if getattr(sw, key))
            console.print(f"{ok} sweep of {len(pts)} "
                          f"setting(s), {escape(what)}, toss fraction {sw.toss_fraction:g}, "
                          f"{args.episodes or sw.seeds} seed(s) each from seed {sw.seed if args.seed is None else args.seed}: "
                          f"{len(insts)} instance(s), {len(sc.receptacles)} receptacles; all feasible",
                          markup=True, highlight=False)
        else:
            console.print(f"{ok} {len(insts)} instance(s), {sc.width}x{sc.height} "
                          f"grid, {sc.n_objects} objects ({sc.n_toss} toss), {len(sc.receptacles)} receptacles, "
                          f"{len(sc.obstacles)} obstacle cells; all feasible", highlight=False)
        imports = sorted({s.imports for s in sf.planners or () if s.imports})
        if imports:
            console.print(f"imports (allowed by --allow-import): {', '.join(imports)} for planners "
                          f"{', '.join(s.name for s in sf.planners if s.imports)}", markup=False, highlight=False)
    return 0


def _fmt(x: Optional[float], spec: str = ".2f") -> str:
    return "-" if x is None else format(x, spec)


#: the run summary's columns; ``drop`` says which go first on a narrow terminal
#: (columns holding no figure at all go before any of these: tidyplan.cli.tables.fit_columns); outside
#: observe:, cert. gap, the figure that bounds how far a plan is from optimal, stays longest
_SUMMARY_COLS = [Col("planner", "left"), Col("budget", "left"), Col("runs"), Col("t_total s"), Col("±95%", drop=4),
                 Col("vs greedy"), Col("CRN Δ s", drop=3), Col("gap"), Col("cert. gap", drop=1),
                 Col("bound", "left", drop=6), Col("plan s", drop=2), Col("optimal", drop=5), Col("regret"),
                 Col("vs po_bound", drop=10), Col("gap closed", drop=9)]
#: under observe:, which columns go first on a narrow terminal (the others as in ``_SUMMARY_COLS``)
_PO_DROP = {"bound": 8, "gap": 7, "optimal": 6, "cert. gap": 5, "plan s": 4, "±95%": 3, "CRN Δ s": 2}
_PO_ONLY = ("regret", "vs po_bound", "gap closed")
_MEANINGS = {
    "t_total s": "mean t_total in seconds over the instances",
    "±95%": "its 95% CI",
    "vs greedy": "mean improvement over the greedy baseline on the same instances",
    "CRN Δ s": "mean paired difference to greedy on the same outcome streams, negative = faster, with its 95% CI",
    "gap": "mean excess over the proven optimum, or (*) over the best plan any run found",
    "cert. gap": "the worst excess over the planner's own lower bound, so the plan is at most that far from optimal",
    "bound": "how the certified bound was obtained (proven, port LP, port B&B, assignment, ...)",
    "plan s": "mean planning seconds",
    "optimal": "plans proven optimal / plans",
    "regret": "observe: mean t_total / clairvoyant - 1, the clairvoyant figure being the best known with every "
              "object known from the start (docs/observability.md), with its 95% CI over episodes",
    "vs po_bound": "observe: mean t_total / po_bound - 1, po_bound being a lower bound of any policy's expected "
                   "t_total (the sweep bound or the clairvoyant one, docs/observability.md)",
    "gap closed": "observe: the share of frontier's gap to po_bound that the planner closes",
}


def _summary_tables(console: Console, records) -> tuple[list, str]:
    """The run summary, one table per scenario (its name as the title), fitted to the console; and
    the note that explains the columns shown and names those left out for lack of width."""
    from tidyplan.study.failures import failure_note
    from tidyplan.study.runner import summarise

    rows = summarise(records)
    stochastic = any(r["mc_episodes"] for r in rows)
    observing = any(r.get("regret") is not None for r in rows)
    paired = stochastic or observing  # observe: the episodes pair over the same true layouts (and outcome streams)
    cols = [c for c in _SUMMARY_COLS if (paired or c.header != "CRN Δ s") and (observing or c.header not in _PO_ONLY)]
    if observing:  # regret and the paired difference say more than the gap to the best run: they stay longest
        cols = [replace(c, drop=_PO_DROP[c.header]) if c.header in _PO_DROP else c for c in cols]
    groups: dict[str, list] = {}
    for row in rows:
        imp, gap, ok = row["improvement_pct"], row["gap_pct"], row["valid"]
        d, ci = row["crn_diff"], row["crn_ci95"]
        not_ok = ", ".join(f"{row[k]} {k}" for k in ("refused", "failed") if row[k])
        cells = {
            "planner": row["planner"], "budget": row["budget_label"],
            "runs": f"{row['runs']}" + (f" ({not_ok})" if not_ok else ""),
            "t_total s": _fmt(row["mean"]), "±95%": "-" if row["ci95"] is None else f"±{row['ci95']:.2f}",
            "vs greedy": "-" if imp is None else f"{imp:+.2f}%",
            "CRN Δ s": "-" if d is None else f"{d:+.2f}" + ("" if ci is None else f" ±{ci:.2f}"),
            "gap": "-" if gap is None else f"{gap:.2f}%" + ("" if row["reference"] == "optimum" else "*"),
            "cert. gap": "-" if row["lb_gap_pct"] is None else f"<={max(0.0, row['lb_gap_pct']):.2f}%",
            "plan s": _fmt(row["plan_s"], ".3f"), "optimal": f"{row['optimal']}/{ok}",
            "regret": "-" if row.get("regret") is None else f"{100 * row['regret']:.1f}"  # one word: never wraps
                      + ("" if row.get("regret_ci95") is None else f"±{100 * row['regret_ci95']:.1f}") + "%",
            "bound": row.get("bound_method") or "-",
            "vs po_bound": "-" if row.get("bound_gap") is None else f"{100 * row['bound_gap']:+.1f}%",
            "gap closed": "-" if row.get("gap_closed") is None else f"{100 * row['gap_closed']:.0f}%",
        }
        groups.setdefault(row["scenario"], []).append([cells[c.header] for c in cols])
    n_inst = {}
    for r in records:
        n_inst.setdefault(r.scenario, set()).add(r.scenario_hash)
    titled = [(f"{scen} ({len(n_inst.get(scen, ()))} instance{'s' if len(n_inst.get(scen, ())) != 1 else ''})", cells)
              for scen, cells in groups.items()]
    tables, hidden = fitted_tables(console, cols, titled)
    shown = [c.header for c in cols if c.header not in hidden]
    note = "; ".join(f"{h}: {_MEANINGS[h]}" for h in shown if h in _MEANINGS) + "."
    bounds = {row["scenario"]: (row["po_bound"], row["po_bound_method"]) for row in rows if row.get("po_bound")}
    if bounds and ("vs po_bound" in shown or "gap closed" in shown):
        note += " po_bound: " + ", ".join(f"{scen} {b:.1f} s ({how})" for scen, (b, how) in bounds.items()) + "."
    if observing and "CRN Δ s" in shown:
        note += " Under observe: greedy's place is taken by frontier, paired over the same true layouts."
    if stochastic:
        note += " Stochastic dynamics: t_total is the mean over Monte Carlo episodes."
    if hidden:
        note += f" Not shown at this width: {', '.join(hidden)} (a wider terminal or --json shows them)."
    failed = failure_note(records)
    if failed:
        note += " " + failed
    return tables, note


def _estimate_note(study, workers: int) -> Optional[str]:
    """A warning when the planners' budgets add up to more than about two minutes."""
    from tidyplan.planners.base import resolve_planner

    per_planner: dict[str, float] = {}
    for t in study.tasks:
        cls = resolve_planner(t.planner)
        if not getattr(cls, "spends_budget", False):
            continue
        secs = (t.budget or {}).get("seconds")
        if secs is None:
            secs = getattr(getattr(cls, "default_budget", None), "seconds", None)
        if secs:
            per_planner[t.label] = per_planner.get(t.label, 0.0) + secs
    total = sum(per_planner.values()) / max(1, workers)
    if total <= 120:
        return None
    worst = max(per_planner, key=per_planner.get)
    return (f"note: the planners' budgets add up to about {total / 60:.1f} min on {workers} worker(s) "
            f"({worst}: {per_planner[worst]:.0f} s in all); lower budgets or --episodes for a quicker run")


def _cmd_run(args, console: Console, err: Console) -> int:
    from tidyplan.study.executors import make_executor
    from tidyplan.study.files import load_scenarios
    from tidyplan.study.store import ResultStore
    from tidyplan.study.suite import prepare_study, run_study

    sfs, names = _with_budget(load_scenarios(args.file, allow_import=args.allow_import), args.planner, args.budget)
    study = prepare_study(args.file, names, seed=args.seed, episodes=args.episodes, scenarios=sfs,
                          allow_import=args.allow_import)  # validates all
    explicit = _explicit_note(sfs, args)
    if explicit:
        err.print(explicit, markup=False, highlight=False, soft_wrap=True)
    executor = make_executor(args.workers, args.scheduler)
    note = _estimate_note(study, getattr(executor, "workers", 1))
    if note:
        err.print(note, markup=False, highlight=False)
    _cold_note(err)
    store = ResultStore(args.out) if args.out else None
    with store.writing() if store is not None else contextlib.nullcontext():  # one writer per --out, plots included
        resumed = _Resumed(err, len(study.tasks), store.dir if store else "")
        with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                      console=err, transient=True, disable=not err.is_terminal) as prog:
            task = prog.add_task("planning", total=len(study.tasks))

            def tick(rec, cached):
                resumed.see(cached)
                prog.update(task, advance=1, description=f"{rec.scenario} ep {rec.episode}: {rec.planner}"
                            + (" (already done)" if cached else ""))

            records = run_study(study, executor, out=store, on_record=tick)
        resumed.flush()
        if args.json:
            json.dump([r.as_dict() for r in records], sys.stdout, indent=1)
            sys.stdout.write("\n")
        else:
            n_inst = len({r.scenario_hash for r in records})
            console.print(f"{args.file}: {n_inst} instance(s); mean t_total in seconds, replayed by the simulator",
                          markup=False, highlight=False)
            tables, explain = _summary_tables(console, records)
            for t in tables:
                print_table(console, t)
            console.print(explain, markup=False, highlight=False)
            for r in records:
                if r.refused:
                    console.print(f"[yellow]refused[/yellow] {escape(f'{r.planner} on {r.scenario} episode {r.episode}: {r.refused}')}")
            _print_fleet_lines(console, records)
        _print_failures(err, records)
        _print_overruns(err, records)
        if store is not None:
            from tidyplan.study.runner import enrich
            from tidyplan.viz import plot_budget_curves, plot_improvement

            rows = enrich(records)
            files = [store.jsonl, store.csv]
            files += store.write_figures(lambda stem: plot_budget_curves(rows, stem, metric="t_total"), "budget_curves")
            if any(d["gap_pct"] is not None for d in rows):
                files += store.write_figures(lambda stem: plot_budget_curves(rows, stem, metric="gap"), "budget_gap")
            files += store.write_figures(lambda stem: plot_improvement(rows, stem), "improvement")
            plans = _write_run_plans(store, study, records)
            err.print(f"wrote {len(files)} files to {store.dir}: " + ", ".join(p.name for p in files), markup=False)
            if plans:
                err.print(f"plans: {len(plans) // 2} run(s) as timed steps in metres (JSON, CSV) in "
                          f"{Path(store.dir) / 'plans'}", markup=False, highlight=False, soft_wrap=True)
        return 0


def _print_fleet_lines(console: Console, records) -> None:
    """One line per fleet run (SPEC 9): makespan, t_sum (t_total above is the objective) and each
    robot's finish time and objects done."""
    for r in records:
        if r.makespan is None or not r.robots:
            continue
        per = ", ".join(f"{d['finish']:.2f} s/{d['objects']}" for d in r.robots)
        console.print(f"fleet {r.scenario} episode {r.episode}, {r.planner}: makespan {r.makespan:.2f} s, t_sum "
                      f"{r.t_sum:.2f} s; robots' finish/objects: {per}", markup=False, highlight=False, soft_wrap=True)


def _cmd_warmup(args, console: Console) -> int:
    """Compile or load every kernel now; say which it did, how long it took and where numba keeps them."""
    from tidyplan.model.scenario import did_you_mean
    from tidyplan.study.warmup import builtin_planners, kernel_counts, warm_up

    known = builtin_planners()
    for name in args.planner:
        if name not in known:
            raise TidyplanError(f"--planner {name}: not a built-in planner{did_you_mean(name, known) or ';'} expected "
                                f"one of: {', '.join(known)} (a plug-in planner warms up its own kernels)")
    _cold_note(console)
    before = kernel_counts()
    secs = warm_up(args.planner or None)
    after = kernel_counts()
    compiled, loaded = after.compiled - before.compiled, after.loaded - before.loaded
    which = ", ".join(dict.fromkeys(args.planner)) if args.planner else "every built-in planner"
    did = (f"compiled {compiled} kernel(s) and loaded {loaded} from numba's cache for {which} in {secs:.1f} s"
           if compiled else f"loaded {loaded} kernel(s) from numba's cache for {which} in {secs:.1f} s (nothing to compile)")
    console.print(did, markup=False, highlight=False)
    where, writable = numba_cache_dir(after.cache_dirs)
    console.print(f"numba cache: {where}" + ("" if writable else " (not writable: every process compiles again; "
                                                                   "set NUMBA_CACHE_DIR to a writable directory)"),
                  markup=False, highlight=False)
    return 0


def numba_cache_dir(dirs: Sequence[str] = ()) -> tuple[str, bool]:
    """Where numba keeps tidyplan's compiled kernels (``dirs``: the kernels' cache folders), and
    whether it can write there: ``NUMBA_CACHE_DIR`` if set, else ``__pycache__`` beside each module,
    else numba's user-wide folder."""
    from tidyplan.study.warmup import cache_location

    return cache_location(dirs), all(os.access(d, os.W_OK) for d in dirs)


def _import_from_cwd(args) -> None:
    """Let ``--planner module:Class`` import from the current directory, as ``python -m`` would:
    the console script's sys.path does not hold the cwd."""
    given = getattr(args, "planner", None)  # a list (run, sweep, warmup) or one name (animate)
    names = [given] if isinstance(given, str) else list(given or [])
    names += [v for v in (getattr(args, "vs", None), getattr(args, "name", None)) if isinstance(v, str)]
    if any(":" in n for n in names):
        cwd = os.getcwd()
        if cwd not in sys.path and "" not in sys.path:
            sys.path.insert(0, cwd)


def _check_flags(args) -> None:
    """Check the flags that name files, budgets and schedulers, before any file is read or planned;
    ``--budget`` becomes a ``BudgetModel`` and ``--scheduler`` the address to connect to."""
    file = getattr(args, "file", None)
    if file is not None and len(file) > MAX_PATH:
        raise TidyplanError(f"FILE {shown(file)}: a path of {len(file)} characters; expected the path of a scenario "
                            f"file (at most {MAX_PATH} characters)")
    for flag, given in (("--planner", getattr(args, "planner", None)), ("--vs", getattr(args, "vs", None)),
                        ("NAME", getattr(args, "name", None))):
        for name in [given] if isinstance(given, str) else given or ():
            if not name.strip() or len(name) > L.MAX_STRING:
                raise TidyplanError(f"{flag} {shown(name)}: expected a planner name of 1..{L.MAX_STRING} characters "
                                    f"(tidyplan planners lists them) or module:Class")
    if getattr(args, "budget", None) is not None:
        from tidyplan.cli.budget import parse_budget

        args.budget = parse_budget(args.budget)
    if getattr(args, "scheduler", None) is not None:
        args.scheduler = scheduler_address(args.scheduler)
    out = getattr(args, "out", None)
    if args.command in ("run", "sweep") and out is not None:
        check_out_dir(out)
    elif args.command == "show":
        check_out_file(out, (".png",))
    elif args.command == "animate":
        check_out_file(out, (".gif", ".mp4"))


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``tidyplan`` command; returns the exit status."""
    console = make_console()  # the terminal's width; piped: COLUMNS, else 80 (for tables)
    err = make_console(stderr=True)
    parser = _parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return EXIT_USAGE
        _check_flags(args)
        _import_from_cwd(args)
        if args.command == "run":
            return _cmd_run(args, console, err)
        if args.command == "validate":
            return _cmd_validate(args, console)
        if args.command == "sweep":
            return _cmd_sweep(args, console, err)
        if args.command == "show":
            return _cmd_show(args, console)
        if args.command == "animate":
            return _cmd_animate(args, console, err)
        if args.command == "reproduce":
            return _cmd_reproduce(args, console)
        if args.command == "planners":
            return _cmd_planners(args, console)
        if args.command == "warmup":
            return _cmd_warmup(args, console)
        if args.command == "export":
            return _cmd_export(args, console)
    except TidyplanError as exc:
        err.print(f"tidyplan: error: {exc}", markup=False, highlight=False, soft_wrap=True)
        return EXIT_USAGE
    except KeyboardInterrupt:
        err.print("tidyplan: interrupted", markup=False)
        return 130
    err.print(f"tidyplan: error: unknown command {args.command!r}", markup=False, highlight=False)
    return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
