"""LNS iterations per second and cost at a fixed number of seconds on synthetic port models.

A synthetic static model (``synthetic_model``: objects and four receptacles scattered on a square,
P = 8 ports each, Euclidean port-to-port costs, half the jobs tossed) isolates the search from the
model's construction, so the same script measures any checkout of ``tidyplan.search.lns``:

    python benchmarks/bench_lns.py 150 500 1000 --seconds 3
    PYTHONPATH=OTHER_CHECKOUT python benchmarks/bench_lns.py ...   # the same on another tree

The JIT is warmed up first (a short run on a small model); each size starts from the nearest-
neighbour order, runs chunks of 50 iterations until the seconds are spent, and prints iterations
per second (wall and CPU) and the best cost reached (also checked against a full ``tour_cost``).
"""

from __future__ import annotations

import argparse
import os
import time
from types import SimpleNamespace

import numpy as np

from tidyplan.search.construct import nearest
from tidyplan.search.lns import SearchState, neighbours, run_lns

try:  # a checkout before the reinsertion bound has no job_distances
    from tidyplan.search.lns import job_distances
except ImportError:  # pragma: no cover
    job_distances = None
from tidyplan.search.surrogate import tour_cost

P = 8


def synthetic_model(n: int, seed: int = 0, n_rec: int = 4):
    """(arrays, model-like namespace) of a random port model with ``n`` jobs."""
    rng = np.random.default_rng(seed)
    side = 10.0 * np.sqrt(n)
    obj = rng.uniform(0, side, (n, 2))
    rc = rng.uniform(0, side, (n_rec, 2))
    off = rng.uniform(-1.0, 1.0, (n + n_rec, P, 2))
    op = obj[:, None, :] + off[:n]
    rp = rc[:, None, :] + off[n:]
    start = np.array([side / 2, side / 2])
    SO = np.linalg.norm(op - start, axis=2)
    OO = np.linalg.norm(op[:, None, :, None, :] - op[None, :, None, :, :], axis=4)
    RO = np.linalg.norm(rp[:, None, :, None, :] - op[None, :, None, :, :], axis=4)
    toss = rng.random(n) < 0.5
    rec = rng.integers(0, n_rec, n).astype(np.int64)
    obj_np = np.full(n, P, dtype=np.int64)
    rec_np = np.full(n_rec, P, dtype=np.int64)
    A = (obj_np, rec_np, SO, RO, OO, toss, rec)
    return A, SimpleNamespace(obj_np=obj_np, toss=toss, OO=OO, RO=RO, rec=rec)


def run(n: int, seconds: float, seed: int = 1, span: int | None = None) -> dict:
    A, sm = synthetic_model(n)
    order = nearest(*A)
    st = SearchState.start(order, tour_cost(order, *A), seed)
    near = neighbours(sm, 10)
    kw = {} if job_distances is None else {"dmin": job_distances(sm)}
    kmax = max(1, min(15, n // 3))
    w0, c0 = time.perf_counter(), time.process_time()
    while time.perf_counter() - w0 < seconds:
        if span is None:  # the checkout's default (a checkout before windows has no such argument)
            run_lns(st.cur, st.best, st.scal, st.rng, 50, 2000, 0.05, 0.001, kmax, near, *A, **kw)
        else:
            run_lns(st.cur, st.best, st.scal, st.rng, 50, 2000, 0.05, 0.001, kmax, near, *A, span=span, **kw)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    full = tour_cost(st.best, *A)
    assert abs(full - st.best_cost) <= 1e-6 * max(1.0, full), (full, st.best_cost)
    return {"n": n, "iters": st.iterations, "wall": wall, "cpu": cpu, "start": float(tour_cost(order, *A)),
            "best": st.best_cost}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sizes", type=int, nargs="*", default=[150, 500, 1000])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--span", type=int, default=None, help="run_lns's window half-width (default: its own)")
    a = ap.parse_args()
    t = time.perf_counter()
    run(30, 0.2)
    print(f"# bench_lns: JIT warm-up {time.perf_counter() - t:.1f} s; load {os.getloadavg()[0]:.2f}")
    for n in a.sizes:
        r = run(n, a.seconds, span=a.span)
        print(f"n={n:5d}  iterations {r['iters']:7d}  it/s wall {r['iters'] / r['wall']:9.0f}  "
              f"it/s cpu {r['iters'] / max(r['cpu'], 1e-9):9.0f}  start {r['start']:.1f}  best {r['best']:.1f} "
              f"({100 * (r['best'] / r['start'] - 1):+.2f}%)")
    print(f"# load after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
