"""Ruin-and-recreate large-neighbourhood search with simulated-annealing acceptance (jitted).

Each iteration takes the current order, applies one operator, and accepts the result by the
Metropolis rule at a temperature that falls geometrically over an *epoch* of ``epoch`` iterations;
each epoch restarts from the best order found so far (a fixed, budget-independent schedule, so a
run with more iterations replays a shorter run and goes on). Operators, drawn at random:

* ruin a cluster (a random job and its nearest neighbours, wherever they are in the order) and
  reinsert each removed job at its cheapest position in a window of ``span`` positions either side
  of the seed's place (SISR-style);
* ruin a string of consecutive jobs, and reinsert within its window;
* or-opt / relocate: move a block of 1 to 3 consecutive jobs to its cheapest place in its window
  (half the time widened to reach a near neighbour of its first job, wherever that is);
* swap two neighbouring jobs (by distance).

Every price is on the static port model (``surrogate``). The current order's exit costs (prefix)
and costs-to-go (suffix) are kept per position, so a move is priced by pushing only the positions
it rewrites, between the exit costs before them and the costs-to-go after them: O(P^2) per
position of the window, not of the order (a cluster ruin or a swap also pushes once through the
positions between its far members). After an accepted move the two tables are marked stale from
the first and the last changed position and extended lazily, only as far as a later move reads.
A reinsertion prices only the places whose lower bound (``job_distances``: the least port cost of
each leg, summed with the best exit cost before the place and cost-to-go after it) is not above
the best price found, and a ruin's later reinsertions push only the table rows the previous one
changed: the chosen place and total are those of pricing every place, bit for bit, in about a
third of the CPU time. The random generator is a xorshift64* whose state lives in the search state, so a run is
a pure function of (start order, seed, iterations).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from tidyplan.search.surrogate import backward_tail, block_cost_from, forward_from, join, tour_work

#: Half-width (positions) of the window of the order that one move rewrites and is priced on.
SPAN = 50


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
def _insert(tour, n_t, p, block, nb_):
    for i in range(n_t - 1, p - 1, -1):
        tour[i + nb_] = tour[i]
    for k in range(nb_):
        tour[p + k] = block[k]
    return n_t + nb_


@nb.njit(cache=True)
def _ensure(cur, n, Fc, Ec, Bc, fv, bb, lo, hi, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Make the current order's exit costs valid before ``lo`` and its costs-to-go valid after
    ``hi`` (valid today: F below ``fv``, B from ``bb`` on), extending only the rows missing; returns
    the new (fv, bb)."""
    if lo > fv:
        last = cur[fv - 1] if fv > 0 else -1
        vin = Fc[fv - 1] if fv > 0 else np.zeros(1)
        forward_from(last, vin, cur[fv:lo], lo - fv, Fc[fv:], Ec[fv:], obj_np, rec_np, SO, RO, OO, toss, rec)
        fv = lo
    if hi + 1 < bb:
        nxt = cur[bb] if bb < n else -1
        Bn = Bc[bb] if bb < n else Bc[0]
        backward_tail(cur[hi + 1: bb], bb - hi - 1, Bc[hi + 1:], nxt, Bn, obj_np, rec_np, SO, RO, OO, toss, rec)
        bb = hi + 1
    return fv, bb


@nb.njit(cache=True)
def _row_min(v):
    """The least entry of a port vector (inf when empty)."""
    m = np.inf
    for q in range(len(v)):
        if v[q] < m:
            m = v[q]
    return m


@nb.njit(cache=True)
def _best_place(block, nb_, skip, sub, n_s, n_ext, last, vin, F, B, e, x, x2, D, lb,
                obj_np, rec_np, SO, RO, OO, toss, rec):
    """(position, total) of the cheapest place for ``block`` in ``sub[:n_s]`` (F, B: its tables;
    ``n_ext = n_s + 1`` when ``sub[n_s]``/``B[n_s]`` hold the next job), ``skip`` excluded, ties to
    the first place: the result of pricing every place, but a place is priced only where its lower
    bound is not above the best price so far. The bound sums, in the order the price does, the
    least exit cost before the place, the ``D`` job distances (``job_distances``) into, through and
    out of the block, its carries, and the least cost-to-go after it, so it is never above the price."""
    carry = np.zeros(nb_)  # each block job's least carry (0 for a toss)
    for k in range(nb_):
        j = block[k]
        if not toss[j]:
            carry[k] = _row_min(RO[rec[j], j].ravel())
    j0 = block[0]
    jl = block[nb_ - 1]
    p0 = -1
    for p in range(n_s + 1):
        if p == 0 and last < 0:
            v = vin[0] + _row_min(SO[j0])
        elif p == 0:
            v = _row_min(vin) + D[last, j0]
        else:
            v = _row_min(F[p - 1]) + D[sub[p - 1], j0]
        for k in range(nb_):
            if k > 0:
                v = v + D[block[k - 1], block[k]]
            v = v + carry[k]
        if p < n_ext:
            v = v + D[jl, sub[p]] + _row_min(B[p])
        lb[p] = v
        if p != skip and (p0 < 0 or v < lb[p0]):
            p0 = p
    if p0 < 0:
        return -1, np.inf
    best = block_cost_from(last, vin, p0, block, nb_, sub, n_ext, F, B, e, x, x2, obj_np, rec_np, SO, RO, OO,
                           toss, rec)
    best_p = p0 if best < np.inf else -1
    for p in range(n_s + 1):
        if p == p0 or p == skip or lb[p] > best:
            continue
        v = block_cost_from(last, vin, p, block, nb_, sub, n_ext, F, B, e, x, x2, obj_np, rec_np, SO, RO, OO,
                            toss, rec)
        if v < best or (v == best and p < best_p):
            best = v
            best_p = p
    return best_p, best


@nb.njit(cache=True)
def _close(sub, n_s, B, nxt, Bn):
    """Put the next job and its costs-to-go after the window (so block_cost_from joins them);
    returns the window's extended length."""
    if nxt < 0:
        return n_s
    sub[n_s] = nxt
    B[n_s, :] = Bn
    return n_s + 1


@nb.njit(cache=True)
def _window_insert(block, nb_, skip, sub, n_s, last, vin, nxt, Bn, F, E, B, e, x, x2, D, lb,
                   obj_np, rec_np, SO, RO, OO, toss, rec):
    """(position, total) of the cheapest place for ``block`` in the window ``sub[:n_s]`` of an order
    (after job ``last`` with exit costs ``vin``, before job ``nxt`` with costs-to-go ``Bn``; -1: the
    order's start or end), ``skip`` excluded: O(P^2) per position of the window, not of the order."""
    forward_from(last, vin, sub, n_s, F, E, obj_np, rec_np, SO, RO, OO, toss, rec)
    backward_tail(sub, n_s, B, nxt, Bn, obj_np, rec_np, SO, RO, OO, toss, rec)
    n_ext = _close(sub, n_s, B, nxt, Bn)
    return _best_place(block, nb_, skip, sub, n_s, n_ext, last, vin, F, B, e, x, x2, D, lb,
                       obj_np, rec_np, SO, RO, OO, toss, rec)


@nb.njit(cache=True)
def _reinsert(j, sub, n_s, fw, bw, last, vin, nxt, Bn, F, E, B, e, x, x2, one, D, lb,
              obj_np, rec_np, SO, RO, OO, toss, rec):
    """``_window_insert`` of job ``j`` (no skip) for a ruin's reinsertions: the window's exit costs
    ``F`` are still valid below row ``fw`` and its costs-to-go ``B`` from row ``bw`` (the previous
    reinsertion left them so), and only the rest is pushed. Same place and total, bit for bit."""
    if fw < n_s:
        l2 = sub[fw - 1] if fw > 0 else last
        v2 = F[fw - 1] if fw > 0 else vin
        forward_from(l2, v2, sub[fw:], n_s - fw, F[fw:], E[fw:], obj_np, rec_np, SO, RO, OO, toss, rec)
    if bw > 0:
        n2 = sub[bw] if bw < n_s else nxt
        B2 = B[bw] if bw < n_s else Bn
        backward_tail(sub, bw, B, n2, B2, obj_np, rec_np, SO, RO, OO, toss, rec)
    n_ext = _close(sub, n_s, B, nxt, Bn)
    one[0] = j
    return _best_place(one, 1, -1, sub, n_s, n_ext, last, vin, F, B, e, x, x2, D, lb,
                       obj_np, rec_np, SO, RO, OO, toss, rec)


@nb.njit(cache=True)
def run_lns(cur, best, scal, st, iters, epoch, t0, t1, kmax, near, obj_np, rec_np, SO, RO, OO, toss, rec,
            span=SPAN, dmin=None):
    """Run ``iters`` iterations on the search state in place.

    State: ``cur``/``best`` orders, ``scal`` = [cur_cost, best_cost, iteration], ``st`` = RNG state.
    Temperatures ``t0 -> t1`` are fractions of the mean cost per job. Returns the number of times
    the best improved. Every move rewrites a window of the order (``span`` positions either side of
    its place; a cluster ruin, a swap or a far relocate up to its far members) and is priced there,
    between the current order's exit costs before it and costs-to-go after it (kept per position,
    extended lazily after an accepted move): the price does not grow with the order. ``dmin``
    (``job_distances``) lets a ruin's reinsertion skip the places its lower bound rules out
    (without it the bound is weaker, the result the same).
    """
    n = len(cur)
    P = SO.shape[1]
    Fc = np.empty((n + 1, P))
    Ec = np.empty((n + 1, P))
    Bc = np.empty((n + 1, P))
    fv = 0  # Fc valid for positions < fv
    bb = n  # Bc valid for positions >= bb
    Wm = n + 2  # a window (a far relocate's can span the order) and its next job
    sub, F, E, B, e, x, x2 = tour_work(Wm, P)
    sub = np.empty(n + 1, dtype=np.int64)  # a cluster ruin's whole changed range
    left, Fl, El, Bl, _, _, _ = tour_work(n, P)
    right = np.empty(n, dtype=np.int64)
    removed = np.empty(n, dtype=np.int64)
    blk = np.empty(3, dtype=np.int64)
    one = np.empty(1, dtype=np.int64)
    flag = np.zeros(n, dtype=np.bool_)
    pos = np.empty(n, dtype=np.int64)
    for q in range(n):
        pos[cur[q]] = q
    if dmin is None:
        D = np.zeros((n, n))
    else:
        D = dmin
    lb = np.empty(n + 2)
    n_better = 0
    K = near.shape[1]
    for _ in range(iters):
        it = int(scal[2])
        phase = (it % epoch) / epoch
        if it % epoch == 0 and it > 0:
            cur[:] = best  # restart each epoch from the best order
            scal[0] = scal[1]
            for q in range(n):
                pos[cur[q]] = q
            fv = 0
            bb = n
        scal[2] += 1
        if n < 2:
            break
        mean = scal[0] / n
        T = mean * t0 * (t1 / t0) ** phase
        op = _rand(st)
        new_cost = np.inf
        lo = 0
        hi = -1
        if op < 0.6:
            # ruin a cluster or a string within a window of the order, then recreate there
            k = 1 + _randint(st, min(kmax, n - 1))
            n_r = 0
            if op < 0.4:
                s = _randint(st, n)
                lo = max(0, pos[s] - span)
                hi = min(n - 1, pos[s] + span)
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
                lo = max(0, a - span)
                hi = min(n - 1, a + k - 1 + span)
                for q in range(a, a + k):
                    flag[cur[q]] = True
                    removed[n_r] = cur[q]
                    n_r += 1
            # the order changes from the first removed job (or the window) to the last: the jobs kept
            # before the window are pushed through, those after it pulled back, once each
            r_lo = lo
            r_hi = hi
            for q in range(n_r):
                r_lo = min(r_lo, pos[removed[q]])
                r_hi = max(r_hi, pos[removed[q]])
            fv, bb = _ensure(cur, n, Fc, Ec, Bc, fv, bb, r_lo, r_hi, obj_np, rec_np, SO, RO, OO, toss, rec)
            n_l = 0
            for q in range(r_lo, lo):
                if not flag[cur[q]]:
                    left[n_l] = cur[q]
                    n_l += 1
            n_s = 0
            for q in range(lo, hi + 1):
                if not flag[cur[q]]:
                    sub[n_s] = cur[q]
                    n_s += 1
            n_rt = 0
            for q in range(hi + 1, r_hi + 1):
                if not flag[cur[q]]:
                    right[n_rt] = cur[q]
                    n_rt += 1
            for q in range(n_r):
                flag[removed[q]] = False
            for q in range(n_r - 1, 0, -1):  # shuffle
                r = _randint(st, q + 1)
                removed[q], removed[r] = removed[r], removed[q]
            last = cur[r_lo - 1] if r_lo > 0 else -1
            vin = Fc[r_lo - 1] if r_lo > 0 else np.zeros(1)
            if n_l > 0:
                forward_from(last, vin, left, n_l, Fl, El, obj_np, rec_np, SO, RO, OO, toss, rec)
                last = left[n_l - 1]
                vin = Fl[n_l - 1]
            nxt = cur[r_hi + 1] if r_hi + 1 < n else -1
            Bn = Bc[r_hi + 1] if r_hi + 1 < n else Bc[0]
            if n_rt > 0:
                backward_tail(right, n_rt, Bl, nxt, Bn, obj_np, rec_np, SO, RO, OO, toss, rec)
                nxt = right[0]
                Bn = Bl[0]
            fw = 0  # the window's tables: F valid below fw, B from bw (none yet)
            bw = n_s
            for q in range(n_r):
                p, new_cost = _reinsert(removed[q], sub, n_s, fw, bw, last, vin, nxt, Bn, F, E, B, e, x, x2,
                                        one, D, lb, obj_np, rec_np, SO, RO, OO, toss, rec)
                if p < 0:  # no finite place: the move is dropped
                    new_cost = np.inf
                    break
                n_s = _insert(sub, n_s, p, one, 1)
                # rows before p keep their exit costs, rows after it their costs-to-go (one row on)
                for r in range(n_s - 1, p, -1):
                    B[r, :] = B[r - 1, :]
                fw = p
                bw = p + 1
            # the new content of cur[r_lo..r_hi]: left, the recreated window, right
            for q in range(n_s - 1, -1, -1):
                sub[n_l + q] = sub[q]
            for q in range(n_l):
                sub[q] = left[q]
            for q in range(n_rt):
                sub[n_l + n_s + q] = right[q]
            lo = r_lo
            hi = r_hi
        elif op < 0.9:
            # or-opt: move a block of 1..3 jobs (maybe reversed) to its cheapest other place nearby
            L = 1 + _randint(st, min(3, n - 1))
            a = _randint(st, n - L + 1)
            for q in range(L):
                blk[q] = cur[a + q]
            if L > 1 and _rand(st) < 0.3:
                for q in range(L // 2):
                    blk[q], blk[L - 1 - q] = blk[L - 1 - q], blk[q]
            lo = max(0, a - span)
            hi = min(n - 1, a + L - 1 + span)
            if _rand(st) < 0.5:  # or next to a near neighbour of its first job, wherever that is
                c = near[blk[0], _randint(st, K)]
                if c >= 0:
                    lo = max(0, min(lo, pos[c] - 2))
                    hi = min(n - 1, max(hi, pos[c] + 2))
            fv, bb = _ensure(cur, n, Fc, Ec, Bc, fv, bb, lo, hi, obj_np, rec_np, SO, RO, OO, toss, rec)
            n_s = 0
            for q in range(lo, hi + 1):
                if q < a or q >= a + L:
                    sub[n_s] = cur[q]
                    n_s += 1
            last = cur[lo - 1] if lo > 0 else -1
            vin = Fc[lo - 1] if lo > 0 else np.zeros(1)
            nxt = cur[hi + 1] if hi + 1 < n else -1
            Bn = Bc[hi + 1] if hi + 1 < n else Bc[0]
            skip = a - lo if blk[0] == cur[a] else -1  # the block's own place
            p, new_cost = _window_insert(blk, L, skip, sub, n_s, last, vin, nxt, Bn, F, E, B, e, x, x2, D, lb,
                                         obj_np, rec_np, SO, RO, OO, toss, rec)
            if p >= 0:
                _insert(sub, n_s, p, blk, L)
        else:
            # swap a job with one of its near neighbours (priced over the positions between them)
            s = _randint(st, n)
            c = near[s, _randint(st, K)]
            if c >= 0:
                lo = min(pos[s], pos[c])
                hi = max(pos[s], pos[c])
                fv, bb = _ensure(cur, n, Fc, Ec, Bc, fv, bb, lo, hi, obj_np, rec_np, SO, RO, OO, toss, rec)
                m = hi - lo + 1
                sub[:m] = cur[lo: hi + 1]
                sub[0], sub[m - 1] = sub[m - 1], sub[0]
                last = cur[lo - 1] if lo > 0 else -1
                vin = Fc[lo - 1] if lo > 0 else np.zeros(1)
                forward_from(last, vin, sub, m, Fl, El, obj_np, rec_np, SO, RO, OO, toss, rec)
                if hi + 1 < n:
                    new_cost = join(sub[m - 1], Fl[m - 1], cur[hi + 1], Bc[hi + 1], obj_np, RO, OO, toss, rec)
                else:
                    new_cost = join(sub[m - 1], Fl[m - 1], -1, Fl[m - 1], obj_np, RO, OO, toss, rec)
        if new_cost == np.inf:
            continue
        d = new_cost - scal[0]
        if d <= 0.0 or _rand(st) < np.exp(-d / max(T, 1e-12)):
            for q in range(lo, hi + 1):
                cur[q] = sub[q - lo]
                pos[cur[q]] = q
            fv = min(fv, lo)
            bb = max(bb, hi + 1)
            scal[0] = new_cost
            if new_cost < scal[1] - 1e-9:
                best[:] = cur
                scal[1] = new_cost
                n_better += 1
    return n_better


def job_distances(sm) -> np.ndarray:
    """f8[n, n]: the least port-to-port cost from where job i ends to object j (static model; the
    diagonal is i's own block): a lower bound on any leg i -> j, which ``run_lns`` prices against."""
    n = len(sm.obj_np)
    d = np.empty((n, n))
    for i in range(n):
        d[i] = (sm.OO[i] if sm.toss[i] else sm.RO[sm.rec[i]]).min(axis=(1, 2))
    return d


def neighbours(sm, k: int, dmin: np.ndarray | None = None) -> np.ndarray:
    """int64[n, k]: for each job, the jobs whose object is nearest to where it ends (static model;
    ``dmin``: its ``job_distances``, when already at hand)."""
    n = len(sm.obj_np)
    k = max(1, min(k, n - 1))
    d = (job_distances(sm) if dmin is None else dmin).copy()
    d[np.arange(n), np.arange(n)] = np.inf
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
