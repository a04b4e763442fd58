"""Ruin-and-recreate large-neighbourhood search with simulated-annealing acceptance (jitted).

Each iteration takes the current order, applies one operator, and accepts the result by the
Metropolis rule at a temperature that falls geometrically over an *epoch* of ``epoch`` iterations;
each epoch restarts from the best order found so far (a fixed, budget-independent schedule, so a
run with more iterations replays a shorter run and goes on). Operators, drawn at random:

* ruin a cluster (a random job and its nearest neighbours) and reinsert each removed job at its
  cheapest position (SISR-style);
* ruin a string of consecutive jobs, and reinsert;
* or-opt / relocate: move a block of 1 to 3 consecutive jobs to its cheapest other position;
* swap two neighbouring jobs (by distance).

Every price is on the static port model (``surrogate``), where inserting anywhere costs O(P^2) per
position. The random generator is a xorshift64* whose state lives in the search state, so a run is
a pure function of (start order, seed, iterations).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from tidyplan.search.surrogate import backward, block_cost_at, forward, tour_cost, tour_work


@nb.njit(cache=True, inline="always")
def _rand(st):
    """xorshift64*: next float in [0, 1) from the state st[0]."""
    x = st[0]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    st[0] = x
    return float((x * np.uint64(2685821657736338717)) >> np.uint64(11)) / 9007199254740992.0


@nb.njit(cache=True, inline="always")
def _randint(st, n):
    return min(int(_rand(st) * n), n - 1)


@nb.njit(cache=True)
def _best_insert(block, nb_, tour, n_t, F, E, B, e, x, x2, obj_np, rec_np, SO, RO, OO, toss, rec):
    """(position, total) of the cheapest place for ``block`` in ``tour[:n_t]``."""
    best_p = 0
    best = np.inf
    for p in range(n_t + 1):
        v = block_cost_at(p, block, nb_, tour, n_t, F, B, e, x, x2, obj_np, rec_np, SO, RO, OO, toss, rec)
        if v < best:
            best = v
            best_p = p
    return best_p, best


@nb.njit(cache=True)
def _insert(tour, n_t, p, block, nb_):
    for i in range(n_t - 1, p - 1, -1):
        tour[i + nb_] = tour[i]
    for k in range(nb_):
        tour[p + k] = block[k]
    return n_t + nb_


@nb.njit(cache=True)
def _recreate(tour, n_t, removed, n_r, st, F, E, B, e, x, x2, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Insert the removed jobs one by one (random order) at their cheapest positions."""
    for k in range(n_r - 1, 0, -1):  # shuffle
        q = _randint(st, k + 1)
        removed[k], removed[q] = removed[q], removed[k]
    one = np.empty(1, dtype=np.int64)
    for k in range(n_r):
        forward(tour, n_t, F, E, obj_np, rec_np, SO, RO, OO, toss, rec)
        backward(tour, n_t, B, obj_np, rec_np, SO, RO, OO, toss, rec)
        one[0] = removed[k]
        p, _ = _best_insert(one, 1, tour, n_t, F, E, B, e, x, x2, obj_np, rec_np, SO, RO, OO, toss, rec)
        n_t = _insert(tour, n_t, p, one, 1)
    return n_t


@nb.njit(cache=True)
def run_lns(cur, best, scal, st, iters, epoch, t0, t1, kmax, near, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Run ``iters`` iterations on the search state in place.

    State: ``cur``/``best`` orders, ``scal`` = [cur_cost, best_cost, iteration], ``st`` = RNG state.
    Temperatures ``t0 -> t1`` are fractions of the mean cost per job. Returns the number of times
    the best improved.
    """
    n = len(cur)
    P = SO.shape[1]
    tour, F, E, B, e, x, x2 = tour_work(n, P)
    removed = np.empty(n, dtype=np.int64)
    flag = np.zeros(n, dtype=np.bool_)
    pos = np.empty(n, dtype=np.int64)
    n_better = 0
    K = near.shape[1]
    for _ in range(iters):
        it = int(scal[2])
        phase = (it % epoch) / epoch
        if it % epoch == 0 and it > 0:
            cur[:] = best  # restart each epoch from the best order
            scal[0] = scal[1]
        scal[2] += 1
        if n < 2:
            break
        mean = scal[0] / n
        T = mean * t0 * (t1 / t0) ** phase
        op = _rand(st)
        new_cost = np.inf
        if op < 0.6:
            # ruin a cluster or a string, then recreate
            k = 1 + _randint(st, min(kmax, n - 1))
            n_r = 0
            flag[:] = False
            if op < 0.4:
                s = _randint(st, n)
                removed[0] = s
                flag[s] = True
                n_r = 1
                for q in range(K):
                    if n_r >= k:
                        break
                    c = near[s, q]
                    if c >= 0 and not flag[c] and _rand(st) < 0.8:
                        flag[c] = True
                        removed[n_r] = c
                        n_r += 1
            else:
                a = _randint(st, n - k + 1)
                for q in range(a, a + k):
                    flag[cur[q]] = True
                    removed[n_r] = cur[q]
                    n_r += 1
            n_t = 0
            for q in range(n):
                if not flag[cur[q]]:
                    tour[n_t] = cur[q]
                    n_t += 1
            n_t = _recreate(tour, n_t, removed, n_r, st, F, E, B, e, x, x2, obj_np, rec_np, SO, RO, OO, toss, rec)
            new_cost = tour_cost(tour, obj_np, rec_np, SO, RO, OO, toss, rec)
        elif op < 0.9:
            # or-opt: move a block of 1..3 jobs (maybe reversed) to its cheapest other place
            L = 1 + _randint(st, min(3, n - 1))
            a = _randint(st, n - L + 1)
            blk = cur[a: a + L].copy()
            if L > 1 and _rand(st) < 0.3:
                blk = blk[::-1].copy()
            n_t = 0
            for q in range(n):
                if q < a or q >= a + L:
                    tour[n_t] = cur[q]
                    n_t += 1
            forward(tour, n_t, F, E, obj_np, rec_np, SO, RO, OO, toss, rec)
            backward(tour, n_t, B, obj_np, rec_np, SO, RO, OO, toss, rec)
            bp = -1
            bv = np.inf
            for p in range(n_t + 1):
                if p == a and blk[0] == cur[a]:
                    continue  # the block's own place
                v = block_cost_at(p, blk, L, tour, n_t, F, B, e, x, x2, obj_np, rec_np, SO, RO, OO, toss, rec)
                if v < bv:
                    bv = v
                    bp = p
            if bp >= 0:
                _insert(tour, n_t, bp, blk, L)
                new_cost = bv
        else:
            # swap a job with one of its near neighbours
            for q in range(n):
                pos[cur[q]] = q
            s = _randint(st, n)
            c = near[s, _randint(st, K)]
            if c >= 0:
                tour[:] = cur
                tour[pos[s]], tour[pos[c]] = tour[pos[c]], tour[pos[s]]
                new_cost = tour_cost(tour, obj_np, rec_np, SO, RO, OO, toss, rec)
        if new_cost == np.inf:
            continue
        d = new_cost - scal[0]
        if d <= 0.0 or _rand(st) < np.exp(-d / max(T, 1e-12)):
            cur[:] = tour
            scal[0] = new_cost
            if new_cost < scal[1] - 1e-9:
                best[:] = tour
                scal[1] = new_cost
                n_better += 1
    return n_better


def neighbours(sm, k: int) -> np.ndarray:
    """int64[n, k]: for each job, the jobs whose object is nearest to where it ends (static model)."""
    n = len(sm.obj_np)
    k = max(1, min(k, n - 1))
    d = np.full((n, n), np.inf)
    for i in range(n):
        if sm.toss[i]:
            m = sm.OO[i].min(axis=(1, 2))
        else:
            m = sm.RO[sm.rec[i]].min(axis=(1, 2))
        d[i] = m
        d[i, i] = np.inf
    return np.argsort(d, axis=1, kind="stable")[:, :k].astype(np.int64)


@dataclass
class SearchState:
    """The LNS state carried between chunks of iterations (so a budget can stop it anywhere)."""

    cur: np.ndarray
    best: np.ndarray
    scal: np.ndarray
    rng: np.ndarray

    @classmethod
    def start(cls, order, cost: float, seed: int) -> "SearchState":
        cur = np.asarray(order, dtype=np.int64).copy()
        s = np.array([(int(seed) * 0x9E3779B97F4A7C15 + 0x632BE59BD9B4E019) % (1 << 64) or 1], dtype=np.uint64)
        return cls(cur, cur.copy(), np.array([cost, cost, 0.0]), s)

    @property
    def best_cost(self) -> float:
        return float(self.scal[1])

    @property
    def iterations(self) -> int:
        return int(self.scal[2])
