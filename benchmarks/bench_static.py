"""The static port model at scale (issue 20 item 2): build seconds, k_near, exact share and memory.

Per floor of ``bench_scale.py`` (``SIZE/OBJECTS[/CELL_M]``, the same draws), after warming the
kernels up: ``build_static(world, comp)`` with no meter (k_near = 12), wall and CPU seconds; the
share of OO entries it claims exact (the rest are lower bounds; SO and RO are exact) and the MB of
its arrays. ``--before REF`` also times the ``build_static`` of git revision REF (default
``main``; its ``static.py`` is loaded beside this one, so only the builder differs), and
``--budget S`` builds it as ``ordering`` does under an S-second budget (``budgeted.model``): the
k_near it chose and whether it kept the port model.

    python benchmarks/bench_static.py                             # the five floors, before and after
    python benchmarks/bench_static.py --floors 500/500 --budget 2 10
    python benchmarks/bench_static.py --before none               # this tree only

The machine is shared: the 1-minute load average is printed with each row; CPU seconds are the
fairer figure.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_scale import FLOORS, floor_data  # noqa: E402


def _world(spec: str):
    import tidyplan as tp

    (sc,) = tp.scenario_instances(tp.parse_scenario(floor_data(spec), f"<{spec}>"), path=f"<{spec}>")
    return tp.World.from_scenario(sc)


def _before_module(ref: str, cache: Path):
    """The ``static.py`` of git revision ``ref``, loaded as a module of its own."""
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{ref}:tidyplan/search/bounds/static.py"],
                         capture_output=True, text=True, check=True).stdout
    path = cache / f"static_{ref.replace('/', '_')}.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def _timed(fn):
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t, time.process_time() - c


def _mb(sm) -> float:
    arrays = (sm.SO, sm.RO, sm.OO, getattr(sm, "OO_exact", None))
    return sum(a.nbytes for a in arrays if a is not None) / 2**20


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--floors", nargs="*", default=FLOORS, help="SIZE/OBJECTS[/CELL_M] (default: %(default)s)")
    ap.add_argument("--before", default="main", help="git revision to compare with, or 'none' (default: main)")
    ap.add_argument("--budget", nargs="*", type=float, default=[], help="seconds budgets to build under, as ordering does")
    ap.add_argument("--k-near", type=int, default=12)
    args = ap.parse_args(argv)

    import tidyplan as tp
    from tidyplan.search import budgeted
    from tidyplan.search.bounds import static
    from tidyplan.search.evaluate import evaluator_for

    with tempfile.TemporaryDirectory() as tmp:
        old = None if args.before == "none" else _before_module(args.before, Path(tmp))
        w0 = _world("60/20")  # warm-up: compile or load every kernel the rows run
        comp0 = evaluator_for(tp.CleanupMDP(w0)).comp
        for mod in (static, old):
            if mod is not None:
                mod.build_static(w0, comp0, args.k_near)
        rows = []
        for spec in args.floors:
            world = _world(spec)
            ev = evaluator_for(tp.CleanupMDP(world))
            load = os.getloadavg()[0]
            row = {"floor": spec, "load": load}
            if old is not None:
                sm, row["old_s"], row["old_cpu"] = _timed(lambda: old.build_static(world, ev.comp, args.k_near))
                row["old_mb"] = _mb(sm)
                del sm
            sm, row["new_s"], row["new_cpu"] = _timed(lambda: static.build_static(world, ev.comp, args.k_near))
            row.update(new_mb=_mb(sm), k=sm.k_near, exact=sm.exact_share)
            del sm
            for s in args.budget:
                meter = tp.Budget(seconds=s).start()
                stats: dict = {}
                # as ordering's search calls it: no plan in hand yet, nothing reserved
                sm, ports = budgeted.model(world, ev, meter, stats, args.k_near, 0.0, 0.0, 2e9)
                row[f"b{s:g}"] = (f"{stats['static_model_s']:.2f}s k={sm.k_near} {stats.get('static_exact_share', 0):.3f}"
                                  if ports else f"{stats['static_model_s']:.2f}s octile")
                del sm
            rows.append(row)
            print(f"  {row}", file=sys.stderr, flush=True)
    head = f"{'floor':>15} {'before s':>9} {'cpu':>6} {'MB':>6} {'after s':>8} {'cpu':>6} {'MB':>6} {'k':>3} {'exact':>6}"
    head += "".join(f" {'at ' + format(s, 'g') + ' s':>24}" for s in args.budget) + f" {'load':>5}"
    print("\n" + head)
    for r in rows:
        before = (f"{r['old_s']:9.2f} {r['old_cpu']:6.2f} {r['old_mb']:6.0f}" if "old_s" in r else f"{'-':>9} {'-':>6} {'-':>6}")
        line = (f"{r['floor']:>15} {before} {r['new_s']:8.2f} {r['new_cpu']:6.2f} {r['new_mb']:6.0f} {r['k']:3d} "
                f"{r['exact']:6.3f}")
        line += "".join(f" {r[f'b{s:g}']:>24}" for s in args.budget) + f" {r['load']:5.1f}"
        print(line)
    print(f"\n(seconds: build_static with no meter, k_near={args.k_near}, kernels warm; exact = share of OO entries "
          f"claimed exact; MB = SO, RO, OO and its flags; 'at S s' = budgeted.model under an S-second budget: "
          f"seconds, k_near, exact share; load = 1-minute load average; {os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
