"""The LNS prices each move on a window of the order; its costs must equal a full ``tour_cost``."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from tidyplan.search.construct import nearest
from tidyplan.search.lns import SearchState, _reinsert, _window_insert, job_distances, neighbours, run_lns
from tidyplan.search.surrogate import backward_tail, block_cost_from, forward_from, tour_cost, tour_work

_spec = importlib.util.spec_from_file_location(
    "bench_lns", Path(__file__).resolve().parents[1] / "benchmarks" / "bench_lns.py")
bench_lns = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench_lns)


def _state(n, seed):
    A, sm = bench_lns.synthetic_model(n, seed=seed)
    order = nearest(*A)
    return A, SearchState.start(order, tour_cost(order, *A), seed), neighbours(sm, 10)


@pytest.mark.parametrize("with_dmin", [False, True])
@pytest.mark.parametrize("n, span, seed", [(40, 50, 1), (90, 5, 2), (120, 12, 3), (3, 1, 4)])
def test_incremental_cost_equals_tour_cost_after_every_chunk(n, span, seed, with_dmin):
    """After any sequence of moves (chunks of 7 iterations, epochs of 60 so restarts happen) the
    cost the search carries equals a full ``tour_cost`` of its current and best orders."""
    A, st, near = _state(n, seed)
    kw = {"dmin": job_distances(bench_lns.synthetic_model(n, seed=seed)[1])} if with_dmin else {}
    improved = 0
    for _ in range(40):
        improved += run_lns(st.cur, st.best, st.scal, st.rng, 7, 60, 0.05, 0.001, max(1, min(15, n // 3)), near, *A,
                            span=span, **kw)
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


def test_job_distances_are_the_least_port_cost_of_each_leg():
    """``job_distances[i, j]`` is the least entry of the port block the search pushes for i -> j."""
    A, sm = bench_lns.synthetic_model(12, seed=7)
    d = job_distances(sm)
    for i in range(12):
        for j in range(12):
            M = sm.OO[i, j] if sm.toss[i] else sm.RO[sm.rec[i], j]
            assert d[i, j] == M.min()


def _tables(A, sub, n_s, last, vin, nxt, Bn, P):
    _, F, E, B, _, _, _ = tour_work(len(sub), P)
    forward_from(last, vin, sub, n_s, F, E, *A)
    backward_tail(sub, n_s, B, nxt, Bn, *A)
    return F, E, B


def _every_place(A, block, skip, sub, n_s, last, vin, nxt, Bn, P):
    """The reference: price every place of the window (fresh tables), the first cheapest wins."""
    sub = np.concatenate([sub[:n_s], [max(nxt, 0)]]).astype(np.int64)
    F, _, B = _tables(A, sub, n_s, last, vin, nxt, Bn, P)
    n_ext = n_s
    if nxt >= 0:
        B[n_s] = Bn
        n_ext = n_s + 1
    best_p, best = -1, np.inf
    e, x, x2 = np.empty(P), np.empty(P), np.empty(P)
    for p in range(n_s + 1):
        if p == skip:
            continue
        v = block_cost_from(last, vin, p, block, len(block), sub, n_ext, F, B, e, x, x2, *A)
        if v < best:
            best_p, best = p, v
    return best_p, best


def _ends(A, sm, perm, P):
    """(last, vin, nxt, Bn) for a window at the order's start and end, after a job, before a job."""
    for last, nxt in [(-1, -1), (int(perm[0]), -1), (-1, int(perm[-1])), (int(perm[0]), int(perm[-1]))]:
        vin = np.zeros(1) if last < 0 else _tables(A, np.array([last]), 1, -1, np.zeros(1), -1, np.zeros(P), P)[0][0]
        Bn = np.zeros(P) if nxt < 0 else _tables(A, np.array([nxt]), 1, -1, np.zeros(1), -1, np.zeros(P), P)[2][0]
        yield last, vin, nxt, Bn


@pytest.mark.parametrize("seed", range(6))
def test_a_ruins_reinsertion_picks_the_place_and_price_of_pricing_every_place(seed):
    """``_reinsert`` (tables pushed only past the rows a previous reinsertion left valid, places its
    lower bound rules out skipped) returns the same place and total, bit for bit, as pricing every
    place of the window afresh, with the job distances or a weaker bound (zeros), at the order's
    start, end or middle; and the rows it leaves valid equal freshly pushed ones."""
    n = 30
    A, sm = bench_lns.synthetic_model(n, seed=seed)
    P = sm.OO.shape[2]
    perm = np.random.default_rng(seed).permutation(n).astype(np.int64)
    D = job_distances(sm)
    for last, vin, nxt, Bn in _ends(A, sm, perm, P):
        inner = [int(j) for j in perm if j not in (last, nxt)]
        for dm in (D, np.zeros((n, n))):
            sub = np.empty(n + 2, dtype=np.int64)
            n_s = 8
            sub[:n_s] = inner[:n_s]
            _, F, E, B, e, x, x2 = tour_work(n + 2, P)
            fw, bw = 0, n_s
            for j in inner[n_s: n_s + 10]:
                want = _every_place(A, np.array([j]), -1, sub, n_s, last, vin, nxt, Bn, P)
                got = _reinsert(j, sub, n_s, fw, bw, last, vin, nxt, Bn, F, E, B, e, x, x2, np.empty(1, dtype=np.int64),
                                dm, np.empty(n + 2), *A)
                assert got == want
                Fr, _, Br = _tables(A, sub, n_s, last, vin, nxt, Bn, P)
                assert np.array_equal(F[:n_s], Fr[:n_s]) and np.array_equal(B[:n_s], Br[:n_s])
                p = got[0]
                sub[p + 1: n_s + 1] = sub[p: n_s].copy()
                sub[p] = j
                n_s += 1
                B[p + 1: n_s] = B[p: n_s - 1].copy()
                fw, bw = p, p + 1


@pytest.mark.parametrize("seed", range(4))
def test_a_blocks_best_place_is_that_of_pricing_every_place(seed):
    """``_window_insert`` of a block of 1-3 jobs, its own place skipped, returns what pricing every
    place returns, bit for bit, with the job distances' bound."""
    n = 24
    A, sm = bench_lns.synthetic_model(n, seed=seed)
    P = sm.OO.shape[2]
    rng = np.random.default_rng(seed)
    perm = rng.permutation(n).astype(np.int64)
    D = job_distances(sm)
    for last, vin, nxt, Bn in _ends(A, sm, perm, P):
        inner = np.array([j for j in perm if j not in (last, nxt)], dtype=np.int64)
        for L in (1, 2, 3):
            for _ in range(4):
                block = rng.choice(inner, L, replace=False).astype(np.int64)
                rest = np.array([j for j in inner if j not in block], dtype=np.int64)
                skip = int(rng.integers(-1, len(rest) + 1))
                want = _every_place(A, block, skip, rest, len(rest), last, vin, nxt, Bn, P)
                sub = np.concatenate([rest, [0, 0]]).astype(np.int64)
                _, F, E, B, e, x, x2 = tour_work(n + 2, P)
                got = _window_insert(block, L, skip, sub, len(rest), last, vin, nxt, Bn, F, E, B, e, x, x2, D,
                                     np.empty(n + 2), *A)
                assert got == want


def test_the_job_distances_change_the_speed_not_the_search():
    """300 iterations with ``dmin`` give the same orders, costs and RNG state as without it."""
    A, a, near = _state(100, 8)
    _, b, _ = _state(100, 8)
    D = job_distances(bench_lns.synthetic_model(100, seed=8)[1])
    run_lns(a.cur, a.best, a.scal, a.rng, 300, 100, 0.05, 0.001, 15, near, *A, span=20)
    run_lns(b.cur, b.best, b.scal, b.rng, 300, 100, 0.05, 0.001, 15, near, *A, span=20, dmin=D)
    assert np.array_equal(a.best, b.best) and np.array_equal(a.cur, b.cur)
    assert np.array_equal(a.scal, b.scal) and np.array_equal(a.rng, b.rng)
