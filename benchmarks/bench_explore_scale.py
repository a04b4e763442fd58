"""Partial observability at scale: one ``observe:`` episode of ``frontier`` and of ``pomcp`` on
explore.yaml's home scaled up (walls, doors and furniture by a factor k: 200x200 at k = 4).

Each (planner, floor) runs in its own process, after a warm-up episode on a small floor (so no
kernel compiles or loads inside the timed episode), and reports: the episode's t_total, actions,
decisions (re-plans), the controller's seconds (``plan_s``, its setup included), the wall seconds
of the episode (the judge included) and the process's peak memory. The objects are drawn on the
free cells of the scaled map (seed ``--seed``, half of them toss objects); radius 5, occlusion on.

    python benchmarks/bench_explore_scale.py                        # 200x200, 5 objects
    python benchmarks/bench_explore_scale.py --scale 4 10 --objects 5 --planners frontier
    python benchmarks/bench_explore_scale.py --pomcp-budget 30it    # a cheaper pomcp search
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "explore.yaml"


def scaled_home(k: int, n_objects: int, seed: int = 0, radius: int = 5):
    """explore.yaml's map scaled by ``k`` with ``n_objects`` objects drawn uniformly on free cells."""
    import tidyplan as tp
    from tidyplan.model.instances import load_instances
    from tidyplan.model.observe import Observe

    base = load_instances(SCENARIO, episodes=1)[0]
    obs = {(k * x + dx, k * y + dy) for x, y in base.obstacles for dx in range(k) for dy in range(k)}
    recs = tuple((name, (k * x, k * y)) for name, (x, y) in base.receptacles)
    start = (k * base.start[0], k * base.start[1])
    taken = obs | {c for _, c in recs} | {start}
    free = [(x, y) for y in range(base.height * k) for x in range(base.width * k) if (x, y) not in taken]
    rng = np.random.default_rng(seed)
    names = [r for r, _ in recs]
    objs = tuple(tp.ObjectSpec(free[int(i)], "toss" if j < n_objects // 2 else "place", names[int(rng.integers(len(names)))])
                 for j, i in enumerate(rng.choice(len(free), size=n_objects, replace=False)))
    return tp.Scenario(width=base.width * k, height=base.height * k, start=start, receptacles=recs, objects=objs,
                       obstacles=tuple(sorted(obs)), observe=Observe(radius=radius), name=f"explore-x{k}")


def one(planner: str, k: int, n_objects: int, seed: int, budget: str) -> dict:
    """Warm up, then time one episode (this process's figures)."""
    from tidyplan.cli.budget import parse_budget
    from tidyplan.model.world import World
    from tidyplan.planners.base import Budget, make_planner
    from tidyplan.study.po_episode import map_world, run_po_episode

    b = parse_budget(budget) if budget else None
    b = Budget(iterations=b.iterations, seconds=b.seconds) if b is not None else None
    for sc in (scaled_home(1, 3, seed=99), scaled_home(k, n_objects, seed=seed)):
        t0 = time.perf_counter()
        ctl = make_planner(planner).observing_controller(map_world(sc), sc.observe, b)
        res = run_po_episode(World.from_scenario(sc), ctl, np.random.default_rng(0), planner=planner)
        wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return {"planner": planner, "floor": f"{sc.width}x{sc.height}", "objects": n_objects, "budget": budget or "default",
            "t_total": res.t_total, "actions": res.n_actions, "decisions": res.replans, "plan_s": ctl.plan_s,
            "wall_s": wall, "peak_mib": peak / 2**20}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=int, nargs="+", default=[4], help="map scale factors (4: 200x200)")
    ap.add_argument("--objects", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--planners", nargs="+", default=["frontier", "pomcp"])
    ap.add_argument("--pomcp-budget", default="", help="pomcp's per-decision budget (default: its own, 300it)")
    ap.add_argument("--one", nargs=3, metavar=("PLANNER", "K", "BUDGET"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        name, k, budget = args.one
        print(json.dumps(one(name, int(k), args.objects, args.seed, "" if budget == "-" else budget)))
        return
    rows = []
    for k in args.scale:
        for name in args.planners:
            budget = (args.pomcp_budget or "-") if name == "pomcp" else "-"
            cmd = [sys.executable, __file__, "--one", name, str(k), budget, "--objects", str(args.objects),
                   "--seed", str(args.seed)]
            out = subprocess.run(cmd, capture_output=True, text=True)
            if out.returncode:
                print(f"{name} x{k}: failed: {out.stderr.strip().splitlines()[-1] if out.stderr.strip() else out.returncode}")
                continue
            rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
            r = rows[-1]
            print(f"{r['planner']} {r['floor']}: {r['wall_s']:.1f} s", file=sys.stderr, flush=True)
    head = ("planner", "floor", "objects", "budget", "t_total s", "actions", "decisions", "controller s", "episode wall s",
            "peak MiB")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        print(f"| {r['planner']} | {r['floor']} | {r['objects']} | {r['budget']} | {r['t_total']:.1f} | {r['actions']} | "
              f"{r['decisions']} | {r['plan_s']:.2f} | {r['wall_s']:.2f} | {r['peak_mib']:.0f} |")


if __name__ == "__main__":
    main()
