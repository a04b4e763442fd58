"""Planners at scale: planning, replay and memory on large random floors (issue 20, "past the tuned sizes").

One row per (floor, planner). Each row runs in a fresh child process, so its peak RSS is that run
alone; the child first warms up (compiles or loads the numba kernels), then draws the floor with
the project's ``random:`` machinery (three wall segments, four receptacles drawn at random, half
the objects tossed), plans, and replays the plan with the simulator. Columns:

- ``draw s``: ``parse_scenario`` + ``scenario_instances`` (validation, the draws and the
  feasibility check of SPEC section 5); ``world s``: ``World.from_scenario``; ``feas s``: the
  feasibility check alone (run again, to show its share);
- ``plan s`` / ``cpu s``: the planner's wall and CPU seconds after warm-up (CPU is the fairer
  figure on a shared machine); ``replay s``: ``simulate`` of the plan;
- ``RSS MB``: resident memory once the floor is built, and the peak after planning and replay;
- ``old s``: the full-field greedy (one distance field per decision, as before issue 20;
  ``tests/reference_greedy.py``) where affordable, and whether its plan is the same, action for
  action.

    python benchmarks/bench_scale.py                       # the issue's four floors and 1000x1000/1000
    python benchmarks/bench_scale.py --old all             # the old greedy on every floor (slow)
    python benchmarks/bench_scale.py --floors 500/500 400/1000
    python benchmarks/bench_scale.py --floors 1000/40/0.05  # SIZE/OBJECTS[/CELL_M]

Planners other than greedy plug in through ``PLANNERS`` (a name and how to build it).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: (side, objects, cell_m): the four floors of issue 20, then 2x beyond.
FLOORS = ["300/300", "500/500", "400/1000", "1000/40/0.05", "1000/1000/0.05"]
#: Planners the benchmark runs, by name: a function (no arguments) returning the planner.
PLANNERS = {"greedy": lambda: __import__("tidyplan").make_planner("greedy")}
#: ``--old auto`` runs the old greedy where objects x cells is at most this (about a minute).
OLD_AFFORDABLE = 2.5e8


def floor_data(spec: str, seed: int = 1) -> dict:
    """The scenario mapping of floor ``SIZE/OBJECTS[/CELL_M]``: three wall segments, four receptacles."""
    parts = spec.split("/")
    size, objects = int(parts[0]), int(parts[1])
    cell_m = float(parts[2]) if len(parts) > 2 else 1.0
    q = size // 4
    walls = [[q, q, 3 * q, q], [q, 2 * q, q, 3 * q], [2 * q, 3 * q, 3 * q, 3 * q]]
    return {"name": f"scale-{size}-{objects}", "grid": {"size": size, "cell_m": cell_m},
            "receptacles": ["drawer", "closet", "recycling_bin", "storage_box"],
            "obstacles": [{"rect": w} for w in walls],
            "random": {"objects": objects, "toss": objects // 2, "seed": seed}}


def _rss_mb() -> float:
    """This process's current resident memory (Linux /proc), MB."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def measure(spec: str, planner: str, old: bool) -> dict:
    """One row, in this (fresh) process."""
    import tidyplan as tp
    from tidyplan.study.warmup import warm_up

    warm_up([planner] if planner in ("greedy", "ordering", "mcts", "rtdp") else ["greedy"])
    t0 = time.perf_counter()
    (sc,) = tp.scenario_instances(tp.parse_scenario(floor_data(spec), f"<{spec}>"), path=f"<{spec}>")
    draw_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    world = tp.World.from_scenario(sc)
    world_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    tp.feasibility_report(world)
    feas_s = time.perf_counter() - t0
    mdp = tp.CleanupMDP(world)
    rss0 = _rss_mb()
    t0, c0 = time.perf_counter(), time.process_time()
    plan = PLANNERS[planner]().plan(mdp)
    plan_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    t0 = time.perf_counter()
    res = tp.simulate(world, plan.actions)
    replay_s = time.perf_counter() - t0
    row = dict(floor=spec, planner=planner, cells=world.n_cells, objects=world.n_objects, draw_s=draw_s,
               world_s=world_s, feas_s=feas_s, plan_s=plan_s, cpu_s=cpu_s, replay_s=replay_s,
               n_actions=len(plan.actions), t_total=res.t_total, rss_mb=rss0, peak_mb=_peak_mb())
    if old:
        sys.path.insert(0, str(ROOT / "tests"))
        from reference_greedy import reference_baseline

        t0 = time.perf_counter()
        actions, _ = reference_baseline(tp.CleanupMDP(world))
        row.update(old_s=time.perf_counter() - t0, same=actions == plan.actions.tolist(), old_peak_mb=_peak_mb())
    return row


def _child(spec: str, planner: str, old: bool, timeout: float) -> dict:
    argv = [sys.executable, __file__, "--child", spec, planner, "1" if old else "0"]
    try:
        res = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
        return json.loads(res.stdout.strip().splitlines()[-1])
    except subprocess.TimeoutExpired:
        return dict(floor=spec, planner=planner, note=f"killed after {timeout:g} s")
    except (IndexError, json.JSONDecodeError):
        return dict(floor=spec, planner=planner, note=(res.stderr or "").strip()[-200:])


def _cells_objects(spec: str) -> float:
    parts = spec.split("/")
    return int(parts[0]) ** 2 * int(parts[1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--floors", nargs="*", default=FLOORS, help="SIZE/OBJECTS[/CELL_M] (default: %(default)s)")
    ap.add_argument("--planners", nargs="*", default=list(PLANNERS), choices=list(PLANNERS))
    ap.add_argument("--old", choices=("auto", "all", "none"), default="auto",
                    help=f"run the full-field greedy too: where objects x cells <= {OLD_AFFORDABLE:g} (auto), everywhere, nowhere")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per row (default %(default)s)")
    args = ap.parse_args(argv)
    rows = []
    for spec in args.floors:
        for planner in args.planners:
            old = planner == "greedy" and (args.old == "all" or (args.old == "auto" and _cells_objects(spec) <= OLD_AFFORDABLE))
            load = os.getloadavg()[0]
            r = _child(spec, planner, old, args.timeout)
            r["load"] = load
            rows.append(r)
            print(f"  {spec} {planner}: {r}", file=sys.stderr, flush=True)
    head = (f"{'floor':>15} {'planner':>8} {'draw s':>7} {'world s':>7} {'feas s':>7} {'plan s':>7} {'cpu s':>7} "
            f"{'replay s':>8} {'RSS MB':>11} {'old s':>7} {'same':>5} {'load':>5}")
    print("\n" + head)
    for r in rows:
        if "plan_s" not in r:
            print(f"{r['floor']:>15} {r['planner']:>8}  {r.get('note', '')}")
            continue
        old = f"{r['old_s']:7.1f} {str(r['same']):>5}" if "old_s" in r else f"{'-':>7} {'-':>5}"
        print(f"{r['floor']:>15} {r['planner']:>8} {r['draw_s']:7.2f} {r['world_s']:7.3f} {r['feas_s']:7.2f} "
              f"{r['plan_s']:7.2f} {r['cpu_s']:7.2f} {r['replay_s']:8.3f} {r['rss_mb']:5.0f}/{r['peak_mb']:<5.0f} "
              f"{old} {r['load']:5.1f}")
    print(f"\n(floor = side/objects[/cell_m]; load = 1-minute load average when the row started; "
          f"{os.cpu_count()} cores; python {sys.version.split()[0]})")
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 4 and sys.argv[1] == "--child":
        print(json.dumps(measure(sys.argv[2], sys.argv[3], sys.argv[4] == "1")))
    else:
        sys.exit(main())
