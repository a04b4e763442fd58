"""Huge floors: wall seconds and peak memory of every command on 1000x1000 and 2000x2000 floors.

One row per (floor, command): validate, show, run with greedy / ordering / mcts / rtdp (greedy is
always run beside them as the reference), animate. Each command runs as a fresh child process of
the command line (``python -m tidyplan.cli.app``), started from a small measuring process of its own,
so ``resource.getrusage(RUSAGE_CHILDREN)`` there is that one command's peak RSS.

    python benchmarks/bench_huge.py            # 1000x1000 and 2000x2000, 600 s per command
    python benchmarks/bench_huge.py --quick    # 1000x1000 only, 120 s per command, 0.5 s budgets
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

COMMANDS = ("validate", "show", "greedy", "ordering", "mcts", "rtdp", "animate")


def scenario_text(size: int, planner: str, seconds: float) -> str:
    """A random floor with three walls and 20 objects (10 toss), one instance."""
    q = size // 4
    walls = [[q, q, 3 * q, q], [q, 2 * q, q, 3 * q], [2 * q, 3 * q, 3 * q, 3 * q]]
    planners = "" if planner in ("greedy", "") else f"planners: [{{name: {planner}, budget: {{seconds: {seconds}}}}}]\n"
    return (f"name: huge-{size}\ngrid: {{size: {size}}}\nreceptacles: [drawer, closet, recycling_bin, storage_box]\n"
            f"obstacles: [{', '.join('{rect: %s}' % w for w in walls)}]\n"
            f"random: {{objects: 20, toss: 10, seed: 0, episodes: 1}}\n" + planners)


def argv_for(command: str, file: Path, out: Path) -> list[str]:
    cli = [sys.executable, "-m", "tidyplan.cli.app"]
    if command == "validate":
        return cli + ["validate", str(file)]
    if command == "show":
        return cli + ["show", str(file), "--out", str(out / "floor.png")]
    if command == "animate":
        return cli + ["animate", str(file), "--planner", "greedy", "--out", str(out / "clean.gif"), "--max-frames", "40"]
    return cli + ["run", str(file), "--workers", "1", "--json"]


def measure(argv: list[str], timeout: float) -> dict:
    """Run ``argv`` from a fresh measuring process; its RUSAGE_CHILDREN is this command alone."""
    probe = [sys.executable, __file__, "--measure", str(timeout), "--"] + argv
    res = subprocess.run(probe, capture_output=True, text=True)
    try:
        return json.loads(res.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return {"rc": res.returncode, "wall_s": None, "peak_mb": None, "note": (res.stderr or "")[-200:]}


def _measure_child(timeout: float, argv: list[str]) -> None:
    t0 = time.perf_counter()
    try:
        res = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
        rc, note = res.returncode, (res.stderr.strip().splitlines() or [""])[-1][:160]
    except subprocess.TimeoutExpired:
        rc, note = "timeout", f"killed after {timeout:g} s"
    wall = time.perf_counter() - t0
    peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    print(json.dumps({"rc": rc, "wall_s": wall, "peak_mb": peak_kb / 1024, "note": note if rc != 0 else ""}))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="1000x1000 only, 120 s per command, 0.5 s budgets")
    ap.add_argument("--sizes", type=int, nargs="*", default=None, help="floor sides (default 1000 2000)")
    ap.add_argument("--commands", nargs="*", default=list(COMMANDS), choices=COMMANDS)
    ap.add_argument("--timeout", type=float, default=None, help="seconds per command (default 600, quick 120)")
    ap.add_argument("--seconds", type=float, default=None, help="planner budget (default 2, quick 0.5)")
    args = ap.parse_args(argv)
    sizes = args.sizes or ([1000] if args.quick else [1000, 2000])
    timeout = args.timeout or (120.0 if args.quick else 600.0)
    seconds = args.seconds or (0.5 if args.quick else 2.0)
    # warm-up: compile (or load from cache) the numba kernels once, outside the timings
    subprocess.run([sys.executable, "-c", "from tidyplan.study.warmup import warm_up; warm_up()"], check=False)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for size in sizes:
            for command in args.commands:
                planner = command if command in ("ordering", "mcts", "rtdp") else ""
                f = out / f"huge-{size}-{command}.yaml"
                f.write_text(scenario_text(size, planner, seconds))
                r = measure(argv_for(command, f, out), timeout)
                rows.append(dict(size=f"{size}x{size}", command=command, **r))
                print(f"  {size}x{size} {command}: {r}", file=sys.stderr, flush=True)
    print(f"\n{'floor':>10} {'command':>9} {'rc':>8} {'wall s':>8} {'peak MB':>8}  note")
    for r in rows:
        wall = "-" if r["wall_s"] is None else f"{r['wall_s']:.1f}"
        peak = "-" if r["peak_mb"] is None else f"{r['peak_mb']:.0f}"
        print(f"{r['size']:>10} {r['command']:>9} {str(r['rc']):>8} {wall:>8} {peak:>8}  {r.get('note', '')}")
    print(f"\n(planner budgets {seconds:g} s; greedy runs beside every planner; python {sys.version.split()[0]})")
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--measure":
        sep = sys.argv.index("--")
        _measure_child(float(sys.argv[2]), sys.argv[sep + 1:])
    else:
        sys.exit(main())
