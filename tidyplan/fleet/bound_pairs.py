"""The two-jobs term of the fleet bound (``tidyplan.fleet.bound``; issue 21 item 6).

Pigeonhole: among any ``k + 1`` objects, one robot does (picks) two of them, ``i`` and ``j``. Its
walk from its start does their events (picks, and deliveries for place objects) in some order
its basket allows, so the later of the two completions is at least the cheapest such order:
between consecutive events it drives at least the set-to-set static distance (cells reaching the
one item to cells reaching the next; other work in between only adds), and it spends both
objects' handling. So ``makespan >= min over i < j in X of pair(i, j)`` for every set ``X`` of
``k + 1`` objects, with ``pair(i, j)`` the least such time over the robots (and ``t_sum`` too: that
robot finishes no sooner). The set is chosen greedily (max-min dispersion); any set is valid.

The orders, ``i`` picked first (and the same with ``i`` and ``j`` swapped): two tosses ``Ti Tj``;
``Ti Pj Dj``; ``Pi Di Tj`` or, with a basket of two, ``Pi Tj Di`` (a toss needs a free slot);
``Pi Di Pj Dj`` or, with a basket of two, ``Pi Pj Di Dj`` and ``Pi Pj Dj Di``. With one robot
there is no set of two robots' worth: the term is 0 unless ``n > k``.
"""

from __future__ import annotations

import numpy as np


def pair_times(fw, tab) -> np.ndarray:
    """``[n, n]`` seconds: the least time any robot completes both objects ``i`` and ``j`` (see the
    module docstring); the diagonal is 0 (not a pair)."""
    wd = fw.world
    n = fw.n_objects
    toss = np.asarray(wd.obj_toss, dtype=bool)
    rec = np.asarray(wd.obj_rec, dtype=np.int64)
    hand = np.where(toss, wd.t_toss, 2 * wd.t_pick)
    OO = tab.obj_obj
    to_own = tab.obj_rec[np.arange(n), rec]  # i's cells -> its own receptacle
    OR_j_mi = tab.obj_rec[:, rec].T  # [i, j]: j's cells -> i's receptacle
    RO = tab.rec_obj[rec, :]  # [i, j]: i's receptacle -> j's cells
    RR = tab.rec_rec[np.ix_(rec, rec)]  # [i, j]: i's receptacle -> j's
    ti, tj = toss[:, None], toss[None, :]
    inf = np.inf
    best = np.full((n, n), inf)
    for r in range(fw.n_robots):
        S = tab.start_obj[r][:, None]
        two = int(fw.capacity[r]) >= 2
        # i picked first; each case only where its kinds match
        both_toss = np.where(ti & tj, S + OO, inf)
        toss_place = np.where(ti & ~tj, S + OO + to_own[None, :], inf)
        place_toss = np.where(~ti & tj, S + np.minimum(to_own[:, None] + RO,
                                                       OO + OR_j_mi if two else inf), inf)
        serial = to_own[:, None] + RO + to_own[None, :]
        if two:
            joint = np.minimum(OO + OR_j_mi + RR, OO + to_own[None, :] + RR.T)
            place_place = np.where(~ti & ~tj, S + np.minimum(serial, joint), inf)
        else:
            place_place = np.where(~ti & ~tj, S + serial, inf)
        first = np.minimum.reduce([both_toss, toss_place, place_toss, place_place])
        cells = np.minimum(first, first.T)
        best = np.minimum(best, cells * float(fw.s_per_cell[r]))
    out = best + hand[:, None] + hand[None, :]
    np.fill_diagonal(out, 0.0)
    return out


def two_jobs_bound(fw, tab) -> float:
    """The pigeonhole term (s): the largest ``min pair`` over greedily chosen sets of ``k + 1``
    objects; 0 when there are at most ``k`` objects."""
    n, k = fw.n_objects, fw.n_robots
    if n <= k:
        return 0.0
    P = pair_times(fw, tab)
    P = np.where(np.isfinite(P), P, 0.0)
    big = P + np.diag(np.full(n, np.inf))
    best = 0.0
    for first in range(n):  # greedy max-min dispersion from every first object
        chosen = [first]
        closest = big[first].copy()
        for _ in range(k):
            closest[chosen] = -np.inf
            j = int(np.argmax(closest))
            chosen.append(j)
            closest = np.minimum(closest, big[j])
        best = max(best, float(np.min(big[np.ix_(chosen, chosen)])))
    return best
