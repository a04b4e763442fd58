"""The LNS prices each move on a window of the order; its costs must equal a full ``tour_cost``."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from tidyplan.search.construct import nearest
from tidyplan.search.lns import SearchState, neighbours, run_lns
from tidyplan.search.surrogate import tour_cost

_spec = importlib.util.spec_from_file_location(
    "bench_lns", Path(__file__).resolve().parents[1] / "benchmarks" / "bench_lns.py")
bench_lns = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench_lns)


def _state(n, seed):
    A, sm = bench_lns.synthetic_model(n, seed=seed)
    order = nearest(*A)
    return A, SearchState.start(order, tour_cost(order, *A), seed), neighbours(sm, 10)


@pytest.mark.parametrize("n, span, seed", [(40, 50, 1), (90, 5, 2), (120, 12, 3), (3, 1, 4)])
def test_incremental_cost_equals_tour_cost_after_every_chunk(n, span, seed):
    """After any sequence of moves (chunks of 7 iterations, epochs of 60 so restarts happen) the
    cost the search carries equals a full ``tour_cost`` of its current and best orders."""
    A, st, near = _state(n, seed)
    improved = 0
    for _ in range(40):
        improved += run_lns(st.cur, st.best, st.scal, st.rng, 7, 60, 0.05, 0.001, max(1, min(15, n // 3)), near, *A,
                            span=span)
        assert abs(st.scal[0] - tour_cost(st.cur, *A)) <= 1e-9 * max(1.0, st.scal[0])
        assert abs(st.best_cost - tour_cost(st.best, *A)) <= 1e-9 * max(1.0, st.best_cost)
        assert sorted(st.cur) == list(range(n))
    if n > 3:
        assert improved > 0


def test_result_is_a_function_of_seed_and_iterations_not_of_chunks():
    """One call of 300 iterations and 300 iterations in chunks of 1, 2, 3, ... give the same orders."""
    A, a, near = _state(80, 5)
    _, b, _ = _state(80, 5)
    run_lns(a.cur, a.best, a.scal, a.rng, 300, 100, 0.05, 0.001, 10, near, *A, span=8)
    done, c = 0, 1
    while done < 300:
        k = min(c, 300 - done)
        run_lns(b.cur, b.best, b.scal, b.rng, k, 100, 0.05, 0.001, 10, near, *A, span=8)
        done, c = done + k, c + 1
    assert np.array_equal(a.best, b.best) and np.array_equal(a.cur, b.cur)
    assert a.best_cost == b.best_cost and a.iterations == b.iterations == 300
