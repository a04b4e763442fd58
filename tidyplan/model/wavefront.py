"""A Dijkstra search that stops after any bucket and resumes: the exact prefix of ``paths.dial``.

The greedy baseline (SPEC section 6) needs, per decision, the travel distances to the reaching
cells of the *nearest* objects and a receptacle, and the shortest path that ``paths.dial`` would
pick among equal ones. Both are decided once the search has settled every cell a little beyond
the nearest target, so a full distance field per decision (what it paid before) is wasted work.

A ``Wave`` runs ``dial``'s single-source search (Dial's bucket queue, buckets one cell wide,
cells of a bucket last-in first-out, moves relaxed in the order N NE E SE S SW W NW) one bucket
at a time. Every operation is ``dial``'s in the same order, so each settled cell has the same
distance (the same float) and the same parent as in a full ``dial`` field from that source: a
path read off a wave is the path ``paths.path_to`` gives on the full field. After bucket ``B``
is done every cell closer than ``B + 1`` cells is settled and every other cell is at least
``B + 1`` away, which is what makes a partial search decide exactly.

The workspace is allocated once per floor (``make_wave``) and reused: ``wave_start`` undoes only
the cells the previous search touched.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from tidyplan.model.paths import DX, DY, MOVE_LEN

#: Slots of a wave's state vector ``st``.
CB, BN0, BN1, BN2, NT, DONE, LAST = range(7)


@nb.njit(cache=True)
def make_wave(C):
    """A wave workspace for ``C`` cells: (dist, settled, parent, lastb, touched, buckets, st).

    ``parent`` is -1 at the source and -2 where unreached; ``touched[:st[NT]]`` lists the cells
    the search has reached; ``st[LAST]`` is the last bucket done and ``st[DONE]`` is 1 once the
    queue is empty (every reachable cell settled)."""
    dist = np.full(C, np.inf)
    settled = np.zeros(C, dtype=np.bool_)
    parent = np.full(C, -2, dtype=np.int32)
    lastb = np.full(C, -1, dtype=np.int32)
    touched = np.empty(C, dtype=np.int32)
    buckets = np.empty((3, C), dtype=np.int32)
    st = np.zeros(7, dtype=np.int64)
    return dist, settled, parent, lastb, touched, buckets, st


@nb.njit(cache=True)
def wave_start(dist, settled, parent, lastb, touched, buckets, st, source):
    """Clear the previous search's marks and queue ``source`` at distance 0 (as ``dial`` does)."""
    for i in range(st[NT]):
        c = touched[i]
        dist[c] = np.inf
        settled[c] = False
        parent[c] = -2
        lastb[c] = -1
    dist[source] = 0.0
    parent[source] = -1
    lastb[source] = 0
    touched[0] = source
    buckets[0, 0] = source
    st[CB] = 0
    st[BN0] = 1
    st[BN1] = 0
    st[BN2] = 0
    st[NT] = 1
    st[DONE] = 0
    st[LAST] = -1


@nb.njit(cache=True)
def wave_bucket(free, w, h, dist, settled, parent, lastb, touched, buckets, st, watch, hits):
    """Settle every cell of the current bucket (relaxing its moves under mask ``free``), then
    move to the next bucket. Settled cells with ``watch[c] != 0`` are listed in ``hits``; returns
    how many. Sets ``st[LAST]`` to the bucket done, and ``st[DONE]`` when nothing is left.

    The loop body is ``paths.dial``'s (without its sources and its A* branch), line for line."""
    cb = st[CB]
    bn0 = st[BN0]
    bn1 = st[BN1]
    bn2 = st[BN2]
    nt = st[NT]
    nh = 0
    while bn0 > 0:
        bn0 -= 1
        c = np.int64(buckets[cb % 3, bn0])
        if settled[c]:
            continue
        settled[c] = True
        if watch[c] != 0:
            hits[nh] = c
            nh += 1
        k = dist[c]
        x = c % w
        y = (c - x) // w
        for d in range(8):
            dx = DX[d]
            dy = DY[d]
            nx = x + dx
            ny = y + dy
            if nx < 0 or ny < 0 or nx >= w or ny >= h:
                continue
            t = c + dy * w + dx
            if settled[t] or not free[t]:
                continue
            if dx != 0 and dy != 0:
                if not free[c + dx] or not free[c + dy * w]:
                    continue
            nd = k + MOVE_LEN[d]
            if nd < dist[t]:
                if dist[t] == np.inf:
                    touched[nt] = t
                    nt += 1
                dist[t] = nd
                parent[t] = c
                b = np.int64(nd)  # cb + 1 or cb + 2
                if lastb[t] != b:
                    lastb[t] = b
                    if b == cb + 1:
                        buckets[b % 3, bn1] = t
                        bn1 += 1
                    else:
                        buckets[b % 3, bn2] = t
                        bn2 += 1
    st[LAST] = cb
    if bn1 == 0 and bn2 == 0:
        st[DONE] = 1
    else:
        cb += 1
        bn0 = bn1
        bn1 = bn2
        bn2 = 0
    st[CB] = cb
    st[BN0] = bn0
    st[BN1] = bn1
    st[BN2] = bn2
    st[NT] = nt
    return nh


#: Move code by (dx + 1) * 3 + (dy + 1); -1 where no move.
_MOVE_OF = np.full(9, -1, dtype=np.int64)
for _d in range(8):
    _MOVE_OF[(int(DX[_d]) + 1) * 3 + int(DY[_d]) + 1] = _d


@nb.njit(cache=True)
def append_path_moves(parent, w, end, out, n):
    """Append to ``out[n:]`` the move codes from the search's source to ``end`` along ``parent``
    (the arrays grow by doubling when full); returns (out, new n)."""
    k = 0
    c = end
    while parent[c] >= 0:
        k += 1
        c = parent[c]
    if n + k > len(out):
        out2 = np.empty(max(2 * len(out), n + k), dtype=out.dtype)
        out2[:n] = out[:n]
        out = out2
    i = n + k - 1
    c = end
    while parent[c] >= 0:
        p = parent[c]
        out[i] = _MOVE_OF[(c % w - p % w + 1) * 3 + (c // w - p // w) + 1]
        i -= 1
        c = p
    return out, n + k
