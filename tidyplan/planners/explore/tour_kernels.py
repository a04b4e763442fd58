"""The ``tour`` planner's kernel: an open asymmetric tour over jobs and viewpoints, by local search.

The nodes are fixed points: node ``k`` is entered at ``entry[k]`` and left from ``exit[k]`` (a
viewpoint: one cell; a toss job: its reach cell; a place job: its reach cell, left from its
receptacle's reach cell). ``cost[a, b]`` is the travel from ``a``'s exit to ``b``'s entry (row
``n``: from the robot), so a tour's cost is a sum over consecutive pairs and every move below is
priced in O(1): or-opt (a segment of 1..3 nodes moved elsewhere, kept or reversed) and 2-opt
(a segment reversed; prefix sums of the forward and backward legs price it).

Why not OR-Tools or LKH (both peers of ``ordering``): a decision's tour has tens of nodes and is
re-solved at every new sighting, thousands of times per study; their per-call set-up costs more
than this whole search, and the plain local optimum is re-planned as soon as anything is seen.
"""

from __future__ import annotations

import numba as nb
import numpy as np

#: Stands in for an unreachable leg, so that prices stay finite (inf - inf is nan).
FAR = 1e7


@nb.njit(cache=True)
def tour_cost(cost, order, n):
    """Travel of the open tour robot -> order[0] -> ... -> order[n-1]."""
    tot = 0.0
    prev = n
    for i in range(n):
        tot += cost[prev, order[i]]
        prev = order[i]
    return tot


@nb.njit(cache=True)
def nearest_order(cost, n):
    """Nearest-neighbour construction from the robot (ties: the lower node index)."""
    used = np.zeros(n, np.bool_)
    order = np.empty(n, np.int64)
    prev = n
    for i in range(n):
        best, bk = np.inf, -1
        for k in range(n):
            if not used[k] and cost[prev, k] < best:
                best, bk = cost[prev, k], k
        used[bk] = True
        order[i] = bk
        prev = bk
    return order


@nb.njit(cache=True)
def _leg(cost, order, n, i, j):
    """cost of the leg from position i to position j (i = -1: the robot; j = n: nothing, 0 s)."""
    if j >= n:
        return 0.0
    a = n if i < 0 else order[i]
    return cost[a, order[j]]


@nb.njit(cache=True)
def _or_opt(cost, order, n):
    """Apply the first improving segment move; True if one was found."""
    for L in range(1, 4):
        for i in range(0, n - L + 1):
            e = i + L - 1
            s0, s1 = order[i], order[e]
            inner_f = 0.0
            inner_b = 0.0
            for t in range(i, e):
                inner_f += cost[order[t], order[t + 1]]
                inner_b += cost[order[t + 1], order[t]]
            pa = n if i == 0 else order[i - 1]
            saved = cost[pa, s0]
            if e + 1 < n:
                saved += cost[s1, order[e + 1]] - cost[pa, order[e + 1]]
            for a in range(-1, n):  # re-insert after position a (-1: after the robot)
                if i - 1 <= a <= e:
                    continue
                x = n if a < 0 else order[a]
                fwd = cost[x, s0]
                rev = cost[x, s1] + inner_b - inner_f
                if a + 1 < n:
                    y = order[a + 1]
                    fwd += cost[s1, y] - cost[x, y]
                    rev += cost[s0, y] - cost[x, y]
                if min(fwd, rev) < saved - 1e-9:
                    seg = order[i:e + 1].copy()
                    if rev < fwd:
                        seg = seg[::-1].copy()
                    rest = np.concatenate((order[:i], order[e + 1:]))
                    at = a + 1 if a < i else a + 1 - L
                    order[:n] = np.concatenate((rest[:at], seg, rest[at:]))
                    return True
    return False


@nb.njit(cache=True)
def _two_opt(cost, order, n):
    """Apply the first improving segment reversal; True if one was found."""
    fw = np.zeros(n)
    bw = np.zeros(n)
    for t in range(1, n):
        fw[t] = fw[t - 1] + cost[order[t - 1], order[t]]
        bw[t] = bw[t - 1] + cost[order[t], order[t - 1]]
    for i in range(n - 1):
        pa = n if i == 0 else order[i - 1]
        for j in range(i + 1, n):
            nx = order[j + 1] if j + 1 < n else -1
            old = cost[pa, order[i]] + fw[j] - fw[i] + (cost[order[j], nx] if nx >= 0 else 0.0)
            new = cost[pa, order[j]] + bw[j] - bw[i] + (cost[order[i], nx] if nx >= 0 else 0.0)
            if new < old - 1e-9:
                order[i:j + 1] = order[i:j + 1][::-1].copy()
                return True
    return False


@nb.njit(cache=True)
def improve_pass(cost, order, n, max_moves):
    """Up to ``max_moves`` improving moves (or-opt first, then 2-opt); the number applied (fewer:
    a local optimum)."""
    done = 0
    while done < max_moves:
        if _or_opt(cost, order, n) or _two_opt(cost, order, n):
            done += 1
        else:
            break
    return done


__all__ = ["FAR", "improve_pass", "nearest_order", "tour_cost"]
