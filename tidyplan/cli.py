"""The ``tidyplan`` command line: run, sweep, animate, show, validate, reproduce, planners.

Errors a user can fix (bad files, unknown planners, refused work) print one line naming the file,
the field and the fix, and exit with status 2; nothing is half-written.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Optional, Sequence

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from . import __version__
from .errors import TidyplanError

EXIT_USAGE = 2

DESCRIPTION = """\
tidyplan: plan how a mobile manipulator tidies a cluttered floor.

Every plan is replayed by one simulator of the canonical model; reported times are replayed ones."""

RUN_EPILOG = """\
The planners run are --planner names if given, else the file's planners: list, else greedy.
greedy (TidyBot's nearest-object baseline) always runs as the reference for improvements.
With --json, stdout holds one JSON array of records (scenario, episode, planner, t_total,
t_travel, t_handling, plan_s, optimal, valid, ...); progress goes to stderr.

examples:
  tidyplan run scenarios/large.yaml
  tidyplan run scenarios/small.yaml --planner greedy --json
  tidyplan run scenarios/paper.yaml --seed 3 --episodes 5
  tidyplan run my.yaml --planner mypkg.planners:MyPlanner
  tidyplan run scenarios/large.yaml --out results/ --workers 2

A planner entry in the file may give a budget ladder, one run per budget:
  planners: [greedy, {name: mcts, budgets: [{iterations: 100}, {iterations: 1000}]}]"""


def _executor_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: one per core; 1 = in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed scheduler, e.g. tcp://host:8786 (pip install 'tidyplan[dask]')")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tidyplan", description=DESCRIPTION,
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
    run.add_argument("--seed", type=int, default=None, help="base seed for random instances (episode k uses seed+k)")
    run.add_argument("--episodes", type=int, default=None, metavar="K", help="number of random instances")
    run.add_argument("--out", metavar="DIR", default=None,
                     help="write records.jsonl (as runs finish), records.csv and plots here; re-running with the "
                          "same DIR skips the runs already there")
    run.add_argument("--allow-import", action="store_true",
                     help="let the file's planners: name module:Class planners, importing (running) that module's "
                          "code; only for files you trust (--planner module:Class needs no flag)")
    _executor_args(run)

    val = sub.add_parser("validate", help="check a scenario file and report its instances",
                         description="Validate a scenario file: schema, cells, names and feasibility.")
    val.add_argument("file", help="scenario YAML file")
    val.add_argument("--seed", type=int, default=None, help="base seed for random instances")
    val.add_argument("--episodes", type=int, default=None, metavar="K", help="number of random instances")
    val.add_argument("--allow-import", action="store_true",
                     help="let the file's planners: name module:Class planners (their modules are imported to "
                          "check them); without it such a file is refused and nothing is imported")

    sw = sub.add_parser("sweep", help="scalability study over floor sizes and object counts",
                        description="Run a scalability sweep: every (size, objects) setting of the file's sweep: "
                                    "section, K seeds each; print planning time and t_total per setting with fitted "
                                    "growth exponents, and plot them log-log.",
                        epilog="example file:\n  grid: {size: 10}\n  receptacles: [drawer, closet, bin]\n"
                               "  sweep: {size: [25, 50, 100], objects: [5, 10, 20], toss_fraction: 0.5, seeds: 3}\n"
                               "  planners: [greedy, vi]\n\n(grid.size is replaced by each swept size)",
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    sw.add_argument("file", help="sweep YAML file (a scenario file with a sweep: section)")
    sw.add_argument("--out", metavar="DIR", required=True, help="write records, CSV and plots here; re-running resumes")
    sw.add_argument("--planner", "-p", action="append", default=[], metavar="NAME", help="planner to run (repeatable)")
    _executor_args(sw)

    an = sub.add_parser("animate", help="animate a planner cleaning one instance (GIF or MP4)",
                        description="Animate the cleaning of one instance: objects vanish as they are picked, the "
                                    "carried object rides on the robot, the trail and a clock in seconds are drawn. "
                                    "--vs puts a second planner beside it on the same instance.")
    an.add_argument("file", help="scenario YAML file")
    an.add_argument("--planner", "-p", required=True, metavar="NAME", help="planner to animate")
    an.add_argument("--vs", metavar="NAME", default=None, help="a second planner, drawn side by side")
    an.add_argument("--out", required=True, metavar="FILE", help="output .gif (or .mp4 where ffmpeg exists)")
    an.add_argument("--episode", type=int, default=0, metavar="K", help="which instance of the file (default 0)")
    an.add_argument("--seed", type=int, default=None, help="base seed for random instances")
    an.add_argument("--fps", type=int, default=10, help="frames per second (default 10)")
    an.add_argument("--max-frames", type=int, default=400, help="frame cap; long plans are subsampled (default 400)")

    sh = sub.add_parser("show", help="draw one instance as a PNG",
                        description="Draw one instance of a scenario file (obstacles, receptacles, objects, start).")
    sh.add_argument("file", help="scenario YAML file")
    sh.add_argument("--out", required=True, metavar="FILE", help="output PNG")
    sh.add_argument("--episode", type=int, default=0, metavar="K", help="which instance of the file (default 0)")
    sh.add_argument("--seed", type=int, default=None, help="base seed for random instances")

    rep = sub.add_parser("reproduce", help="reproduce the seed paper's two published rows",
                         description="Reproduce the seed paper's published baseline and MDP times with its own "
                                     "model (tidyplan.seed), beside the canonical model's greedy and exact vi "
                                     "on the same scenes.")
    rep.add_argument("--json", action="store_true", help="print the rows as JSON")

    sub.add_parser("planners", help="list the available planners",
                   description="List built-in planners and those installed through the tidyplan.planners entry points.")
    return p


def _cmd_sweep(args, console: Console, err: Console) -> int:
    from .executors import make_executor
    from .store import ResultStore
    from .suite import prepare_study, run_study
    from .sweep import fit_growth, format_fit, load_sweep, sweep_rows

    study = prepare_study(args.file, args.planner, scenarios=load_sweep(args.file))
    executor = make_executor(args.workers, args.scheduler)
    store = ResultStore(args.out)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=err, transient=True, disable=not err.is_terminal) as prog:
        task = prog.add_task("sweep", total=len(study.tasks))
        records = run_study(study, executor, out=store,
                            on_record=lambda r, c: prog.update(task, advance=1, description=f"{r.scenario}: {r.planner}"))
    rows = sweep_rows(records)
    table = Table(title=f"{args.file}: scalability ({len(records)} runs)")
    for c in ("planner", "size", "objects", "runs", "mean plan s", "mean t_total s"):
        table.add_column(c, justify="left" if c == "planner" else "right")
    for r in rows:
        refused = f"refused ({r['n_refused']}/{r['runs']})" if r["n_refused"] else None
        table.add_row(r["planner"], str(r["size"]), str(r["objects"]), str(r["runs"]),
                      refused if r["plan_s"] is None else _fmt(r["plan_s"], ".4f"),
                      refused if r["t_total"] is None else _fmt(r["t_total"]) + (f" ({refused})" if refused else ""))
    console.print(table)
    fits_t, fits_q = fit_growth(rows, "plan_s"), fit_growth(rows, "t_total")
    fits = Table(title="fitted growth (log-log least squares over the settings)")
    for c in ("planner", "planning time ~", "t_total ~"):
        fits.add_column(c)
    for p in dict.fromkeys(r["planner"] for r in rows):
        fits.add_row(p, format_fit(fits_t.get(p, {})), format_fit(fits_q.get(p, {})))
    console.print(fits)
    from .viz import plot_scaling

    files = [store.jsonl, store.csv]
    for x in ("size", "objects"):
        if len({r[x] for r in rows}) > 1:
            files += plot_scaling(rows, str(store.dir / f"scaling_{x}"), x=x,
                                  fits={p: f[x] for p, f in fits_t.items() if x in f})
    err.print(f"wrote {len(files)} files to {store.dir}: " + ", ".join(p.name for p in files), markup=False)
    return 0


def _pick_instance(args):
    from .instances import load_instances
    from .limits import MAX_EPISODES

    if not 0 <= args.episode < MAX_EPISODES:
        raise TidyplanError(f"{args.file}: --episode: expected 0..{MAX_EPISODES - 1}, got {args.episode}")
    insts = load_instances(args.file, seed=args.seed, episodes=None if args.seed is None else args.episode + 1,
                           allow_import=getattr(args, "allow_import", False))
    if not 0 <= args.episode < len(insts):
        raise TidyplanError(f"{args.file}: --episode: expected 0..{len(insts) - 1}, got {args.episode}")
    return insts[args.episode]


def _cmd_show(args, console: Console) -> int:
    from .viz import save_instance_png
    from .world import World

    if not args.out.lower().endswith(".png"):
        raise TidyplanError(f"--out {args.out}: expected a .png file name")
    path = save_instance_png(World.from_scenario(_pick_instance(args)), args.out)
    console.print(f"wrote {path}")
    return 0


def _cmd_animate(args, console: Console) -> int:
    from .mdp import CleanupMDP
    from .planners.base import make_planner
    from .simulate import simulate
    from .viz import animate_plans
    from .world import World

    if not args.out.lower().endswith((".gif", ".mp4")):
        raise TidyplanError(f"--out {args.out}: expected a .gif or .mp4 file name")
    world = World.from_scenario(_pick_instance(args))
    names = [args.planner] + ([args.vs] if args.vs else [])
    planners = [(n, make_planner(n)) for n in names]  # fail on a bad name before any planning
    plans = []
    for name, planner in planners:
        plan = planner.plan(CleanupMDP(world), None)
        res = simulate(world, plan.actions, planner=name)
        plans.append((name, plan.actions))
        console.print(f"{name}: t_total {res.t_total:.2f} s")
    path = animate_plans(world, plans, args.out, fps=args.fps, max_frames=args.max_frames)
    console.print(f"wrote {path}")
    return 0


def _cmd_reproduce(args, console: Console) -> int:
    from .mdp import CleanupMDP
    from .planners.base import make_planner
    from .seed import PAPER_SCENES, reproduce_paper
    from .seed.canonical import to_canonical
    from .simulate import simulate
    from .world import World, check_feasible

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
    table = Table(title="The seed paper reproduced (seed model), and the same scenes in the canonical model")
    cols = ("(N, n_obj, n_t)", "paper baseline", "paper MDP", "tidyplan seed baseline", "tidyplan seed MDP",
            "canonical greedy", "canonical vi (optimal)", "vi vs greedy")
    for c in cols:
        table.add_column(c, justify="right")
    for r in rows:
        table.add_row(r["scene"], f"{r['paper_baseline']:.2f} s", f"{r['paper_mdp']:.2f} s",
                      f"{r['seed_baseline']:.2f} s", f"{r['seed_mdp']:.2f} s",
                      f"{r['canonical_greedy']:.2f} s", f"{r['canonical_vi']:.2f} s",
                      f"{100 * (r['canonical_greedy'] - r['canonical_vi']) / r['canonical_greedy']:+.2f}%")
    console.print(table)
    for r in rows:
        console.print(f"{r['scene']}: seed value iteration {r['vi_sweeps']} sweeps in {1e3 * r['vi_seconds']:.1f} ms "
                      f"(first call, JIT compile or cache load: {r['compile_seconds']:.2f} s)")
    return 0


def _cmd_planners(console: Console) -> int:
    from .planners.base import available_planners, resolve_planner

    table = Table(title="planners")
    table.add_column("name")
    table.add_column("description")
    for name in available_planners():
        doc = (resolve_planner(name).__doc__ or "").strip().splitlines()
        table.add_row(name, doc[0] if doc else "")
    console.print(table)
    return 0


def _cmd_validate(args, console: Console) -> int:
    from .instances import scenario_instances
    from .scenario import load_scenarios

    for sf in load_scenarios(args.file, allow_import=args.allow_import):
        insts = scenario_instances(sf, seed=args.seed, episodes=args.episodes, path=args.file)
        sc = insts[0]
        if sf.sweep is not None:
            sw = sf.sweep
            console.print(f"[green]ok[/green] {args.file}: {sf.name}: sweep of {len(sw.size) * len(sw.objects)} "
                          f"setting(s), sizes {sw.size} x objects {sw.objects}, toss fraction {sw.toss_fraction:g}, "
                          f"{args.episodes or sw.seeds} seed(s) each from seed {sw.seed if args.seed is None else args.seed}: "
                          f"{len(insts)} instance(s), {len(sc.receptacles)} receptacles; all feasible",
                          markup=True, highlight=False)
        else:
            console.print(f"[green]ok[/green] {args.file}: {sf.name}: {len(insts)} instance(s), {sc.width}x{sc.height} "
                          f"grid, {sc.n_objects} objects ({sc.n_toss} toss), {len(sc.receptacles)} receptacles, "
                          f"{len(sc.obstacles)} obstacle cells; all feasible", highlight=False)
        imports = sorted({s.imports for s in sf.planners or () if s.imports})
        if imports:
            console.print(f"imports (allowed by --allow-import): {', '.join(imports)} for planners "
                          f"{', '.join(s.name for s in sf.planners if s.imports)}", markup=False, highlight=False)
    return 0


def _fmt(x: Optional[float], spec: str = ".2f") -> str:
    return "-" if x is None else format(x, spec)


def _summary_table(title: str, records) -> Table:
    from .runner import summarise

    rows = summarise(records)
    stochastic = any(r["mc_episodes"] for r in rows)
    table = Table(title=title)
    cols = ["scenario", "planner", "budget", "runs", "mean t_total s", "95% CI", "vs greedy",
            "gap", "certified gap", "plan s", "proven opt"]
    if stochastic:
        cols.insert(7, "Δ vs greedy, CRN")
    for col in cols:
        table.add_column(col, justify="left" if col in ("scenario", "planner", "budget") else "right")
    for row in rows:
        imp, gap = row["improvement_pct"], row["gap_pct"]
        cells = [
            row["scenario"], row["planner"], row["budget_label"],
            f"{row['runs']}" + (f" ({row['refused']} refused)" if row["refused"] else ""),
            _fmt(row["mean"]), "-" if row["ci95"] is None else f"±{row['ci95']:.2f}",
            "-" if imp is None else f"{imp:+.2f}%",
            "-" if gap is None else f"{gap:.2f}%" + ("" if row["reference"] == "optimum" else "*"),
            "-" if row["lb_gap_pct"] is None else f"<= {max(0.0, row['lb_gap_pct']):.2f}%",
            _fmt(row["plan_s"], ".3f"), f"{row['optimal']}",
        ]
        if stochastic:
            d, ci = row["crn_diff"], row["crn_ci95"]
            cells.insert(7, "-" if d is None else f"{d:+.2f} s" + ("" if ci is None else f" ±{ci:.2f}"))
        table.add_row(*cells)
    caption = ("vs greedy: mean improvement over the baseline on the same instances. gap: mean excess over the "
               "proven optimum, or (*) over the best plan any run found. certified gap: the worst excess over the "
               "planner's own lower bound, so the plan is at most that far from optimal.")
    if stochastic:
        caption += (f" Stochastic dynamics: t_total is the mean over Monte Carlo episodes; Δ vs greedy is the mean "
                    f"paired difference on the same outcome streams (negative = faster), with its 95% CI.")
    table.caption = caption
    return table


def _estimate_note(study, workers: int) -> Optional[str]:
    """A warning when the planners' budgets add up to more than about two minutes."""
    from .planners.base import resolve_planner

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
    from .executors import make_executor
    from .store import ResultStore
    from .suite import prepare_study, run_study

    if args.episodes is not None and args.episodes < 1:
        raise TidyplanError(f"{args.file}: --episodes: expected a positive integer, got {args.episodes}")
    study = prepare_study(args.file, args.planner, seed=args.seed, episodes=args.episodes,
                          allow_import=args.allow_import)  # validates all first
    executor = make_executor(args.workers, args.scheduler)
    note = _estimate_note(study, getattr(executor, "workers", 1))
    if note:
        err.print(note, markup=False, highlight=False)
    store = ResultStore(args.out) if args.out else None
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=err, transient=True, disable=not err.is_terminal) as prog:
        task = prog.add_task("planning", total=len(study.tasks))

        def tick(rec, cached):
            prog.update(task, advance=1, description=f"{rec.scenario} ep {rec.episode}: {rec.planner}"
                        + (" (already done)" if cached else ""))

        records = run_study(study, executor, out=store, on_record=tick)
    if args.json:
        json.dump([r.as_dict() for r in records], sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        n_inst = len({r.scenario_hash for r in records})
        console.print(_summary_table(f"{args.file}: {n_inst} instance(s); t_total replayed by the simulator", records))
        for r in records:
            if r.refused:
                console.print(f"[yellow]refused[/yellow] {r.planner} on {r.scenario} episode {r.episode}: {r.refused}")
    if store is not None:
        from .runner import enrich
        from .viz import plot_budget_curves, plot_improvement

        rows = enrich(records)
        files = [store.jsonl, store.csv]
        files += plot_budget_curves(rows, str(store.dir / "budget_curves"), metric="t_total")
        if any(d["gap_pct"] is not None for d in rows):
            files += plot_budget_curves(rows, str(store.dir / "budget_gap"), metric="gap")
        files += plot_improvement(rows, str(store.dir / "improvement"))
        err.print(f"wrote {len(files)} files to {store.dir}: " + ", ".join(p.name for p in files), markup=False)
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``tidyplan`` command; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    console = Console(width=None if sys.stdout.isatty() else 132, soft_wrap=True)
    err = Console(stderr=True)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        if args.command == "run":
            return _cmd_run(args, console, err)
        if args.command == "validate":
            return _cmd_validate(args, console)
        if args.command == "sweep":
            return _cmd_sweep(args, console, err)
        if args.command == "show":
            return _cmd_show(args, console)
        if args.command == "animate":
            return _cmd_animate(args, console)
        if args.command == "reproduce":
            return _cmd_reproduce(args, console)
        if args.command == "planners":
            return _cmd_planners(console)
    except TidyplanError as exc:
        err.print(f"tidyplan: error: {exc}", markup=False, highlight=False, soft_wrap=True)
        return EXIT_USAGE
    except KeyboardInterrupt:
        err.print("tidyplan: interrupted", markup=False)
        return 130
    parser.error(f"unknown command {args.command!r}")
    return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
