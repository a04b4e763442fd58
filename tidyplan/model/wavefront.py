"""A Dijkstra search that stops after any bucket and resumes: the exact prefix of ``paths.dial``.

The greedy baseline (SPEC section 6) needs, per decision, the travel distances to the reaching
cells of the *nearest* objects and a receptacle, and the shortest path that ``paths.dial`` would
pick among equal ones. Both are decided once the search has settled every cell a little beyond
the nearest target, so a full distance field per decision (what it paid before) is wasted work.

A wave runs ``dial``'s single-source search (Dial's bucket queue, buckets one cell wide, cells
of a bucket last-in first-out, moves relaxed in the order N NE E SE S SW W NW) one bucket at a
time. Every operation is ``dial``'s in the same order, so each settled cell has the same distance
(the same float) and the same parent as in a full ``dial`` field from that source: a path read
off a wave is the path ``paths.path_to`` gives on the full field. After bucket ``B`` is done
every cell closer than ``B + 1`` cells is settled and every other cell is at least ``B + 1``
away, which is what makes a partial search decide exactly.

It keeps less than ``dial`` per cell without changing what it does: the grid is padded with a
border of blocked cells (``pad``), so a move needs no bounds test; a cell's last bucket
(``dial``'s ``lastb``) is the integer part of its distance; and ``dial``'s settled flags are not
needed: a queue entry whose distance lies in an earlier bucket is stale (a cell enters each
bucket at most once), and a settled cell is never improved anyway (it is less than one cell
further than the cell being expanded, and every move is at least one cell long). So a wave is
its distances, parents and lists, and the mask it searches may change between searches (an
object lifted) with nothing to update. The workspace is allocated once per floor
(``make_wave``) and reused: ``wave_start`` undoes only the cells the previous search touched.

A wave can also be taken back to an earlier bucket (``wave_checkpoint``, ``wave_restore``): a
checkpoint keeps only the queue of then with its cells' tentative distances and parents, since
settled cells never change again. The baseline resumes the robot's search from a receptacle
there, once objects lifted since have opened cells it had not yet come near.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from tidyplan.model.paths import DX, DY

#: Slots of a wave's state vector ``st``.
CB, BN0, BN1, BN2, NT, DONE, LAST, PRUNED = range(8)
SQRT2 = 1.4142135623730951  # paths.MOVE_LEN of a diagonal move


def pad(mask: np.ndarray, w: int, h: int) -> np.ndarray:
    """bool[(w + 2) * (h + 2)]: ``mask`` (row-major, ``w`` wide) inside a border of False cells."""
    out = np.zeros((h + 2, w + 2), dtype=np.bool_)
    out[1:-1, 1:-1] = np.asarray(mask, dtype=np.bool_).reshape(h, w)
    return out.ravel()


@nb.njit(cache=True)
def pad_cell(c, w):
    """The padded index of cell ``c`` of a grid ``w`` wide (``pad``'s layout)."""
    return (c // w + 1) * (w + 2) + c % w + 1


@nb.njit(cache=True)
def make_wave(C):
    """A wave workspace for a padded grid of ``C`` cells: (dist, parent, touched, buckets, hits,
    st), the three lists grown by ``wave_bucket`` as a search needs them.

    ``parent`` is -1 at the source and -2 where unreached; ``touched[:st[NT]]`` lists the cells the
    search has reached; ``st[LAST]`` is the last bucket done and ``st[DONE]`` is 1 once the queue
    is empty (every reachable cell settled). Fixed cost 12 bytes per cell; the lists grow with
    the search."""
    cap = min(C, 4096)
    dist = np.full(C, np.inf)
    parent = np.full(C, -2, dtype=np.int32)
    touched = np.empty(cap, dtype=np.int32)
    buckets = np.empty((3, cap), dtype=np.int32)
    hits = np.empty(cap, dtype=np.int32)
    st = np.zeros(8, dtype=np.int64)
    st[DONE] = 1
    return dist, parent, touched, buckets, hits, st


@nb.njit(cache=True)
def wave_start(dist, parent, touched, buckets, st, source):
    """Clear the previous search's marks and queue ``source`` at distance 0 (as ``dial`` does:
    the source is settled whatever the mask says)."""
    for i in range(st[NT]):
        c = touched[i]
        dist[c] = np.inf
        parent[c] = -2
    dist[source] = 0.0
    parent[source] = -1
    touched[0] = source
    buckets[0, 0] = source
    st[CB] = 0
    st[BN0] = 1
    st[BN1] = 0
    st[BN2] = 0
    st[NT] = 1
    st[DONE] = 0
    st[LAST] = -1
    st[PRUNED] = 0


@nb.njit(cache=True)
def wave_add_source(dist, parent, touched, buckets, st, source):
    """Queue one more source at distance 0, after ``wave_start``; returns (touched, buckets), grown
    if full. A search from several sources is ``dial``'s from them (given in this order)."""
    C = len(dist)
    touched = _with_room(touched, min(C, st[NT] + 1), C)
    buckets = _with_room_rows(buckets, min(C, st[BN0] + 1), C)
    if dist[source] == np.inf:
        dist[source] = 0.0
        parent[source] = -1
        touched[st[NT]] = source
        st[NT] += 1
        buckets[0, st[BN0]] = source
        st[BN0] += 1
    return touched, buckets


@nb.njit(cache=True)
def _with_room(a, n, cap):
    """``a`` (1-D) if it holds ``n`` items, else a copy with room for min(2 n, cap)."""
    if n <= len(a):
        return a
    b = np.empty(min(2 * n, cap), dtype=a.dtype)
    b[:len(a)] = a
    return b


@nb.njit(cache=True)
def _with_room_rows(a, n, cap):
    """``a`` (3 rows) if each holds ``n`` items, else a copy with room for min(2 n, cap) columns."""
    if n <= a.shape[1]:
        return a
    b = np.empty((3, min(2 * n, cap)), dtype=a.dtype)
    b[:, :a.shape[1]] = a
    return b


@nb.njit(cache=True)
def wave_bucket(free, W, dist, parent, touched, buckets, hits, st, watch, cone_cell=-1, cone_bound=0):
    """Settle every cell of the current bucket (relaxing its moves under the padded mask ``free``,
    ``W`` wide), then move to the next bucket. Settled cells with ``watch[c] != 0`` are listed in
    ``hits``. Returns (how many hits, touched, buckets, hits): the lists, grown beforehand when the
    bucket might fill them (a settled cell pushes at most 8 cells). Sets ``st[LAST]`` to the bucket
    done, ``st[DONE]`` when nothing is left.

    With ``cone_cell >= 0`` the search is restricted to the cone ``R`` of cells ``c`` with
    ``bucket(c) + chebyshev(c, cone_cell) <= cone_bound``: a cell outside is never queued (and
    ``st[PRUNED]`` counts it). Inside ``R`` the search is still exactly ``dial``'s: a cell's
    distance, its parent and its place in its bucket's order come only from neighbours that relax
    it into its own bucket, and such a neighbour lies at least one bucket lower and at most one
    cell (Chebyshev) further from ``cone_cell``, so it is in ``R`` too. A target item on
    ``cone_cell`` with reach ``r``: every reaching cell in a bucket ``<= cone_bound - r`` is in
    ``R``, and so is every cell of a shortest path to it (``baseline_kernels`` uses this for the
    legs to receptacles)."""
    C = len(dist)
    bn0 = st[BN0]
    more = 8 * bn0
    touched = _with_room(touched, min(C, st[NT] + more), C)
    buckets = _with_room_rows(buckets, min(C, max(st[BN1], st[BN2]) + more), C)
    hits = _with_room(hits, bn0, C)
    nh = _settle_bucket(free, W, dist, parent, touched, buckets, hits, st, watch, cone_cell, cone_bound)
    return nh, touched, buckets, hits


@nb.njit(cache=True)
def _settle_bucket(free, W, dist, parent, touched, buckets, hits, st, watch, cone_cell, cone_bound):
    """``wave_bucket``'s work, on lists with room enough; returns the number of hits.

    The loop is ``paths.dial``'s single-source search, move for move: the same candidates in the
    same order (less settled cells, which the improvement test refuses anyway), the same strict
    improvement test, the same bucket pushes (``dial`` pushes a cell when its new bucket differs
    from its last one, the integer part of its old distance)."""
    cb = st[CB]
    bn0 = st[BN0]
    bn1 = st[BN1]
    bn2 = st[BN2]
    nt = st[NT]
    q0 = cb % 3
    q1 = (cb + 1) % 3
    q2 = (cb + 2) % 3
    nh = 0
    cone = cone_cell >= 0
    kx = cone_cell % W if cone else 0
    ky = cone_cell // W if cone else 0
    cx = 0
    cy = 0
    pruned = 0
    while bn0 > 0:
        bn0 -= 1
        c = np.int64(buckets[q0, bn0])
        k = dist[c]
        if np.int64(k) != cb:
            continue  # a stale entry: settled in an earlier bucket
        if watch[c] != 0:
            hits[nh] = c
            nh += 1
        if cone:
            cy = c // W
            cx = c - cy * W
        for d in range(8):  # N NE E SE S SW W NW
            if d == 0:
                t = c + W
            elif d == 1:
                t = c + W + 1
            elif d == 2:
                t = c + 1
            elif d == 3:
                t = c - W + 1
            elif d == 4:
                t = c - W
            elif d == 5:
                t = c - W - 1
            elif d == 6:
                t = c - 1
            else:
                t = c + W - 1
            if not free[t]:
                continue
            if d == 1 or d == 3 or d == 5 or d == 7:
                sx = 1 if d < 4 else -1
                sy = W if (d == 1 or d == 7) else -W
                if not free[c + sx] or not free[c + sy]:
                    continue
                nd = k + SQRT2
            else:
                nd = k + 1.0
            od = dist[t]
            if nd < od:
                b = np.int64(nd)  # cb + 1 or cb + 2
                if od == np.inf:
                    touched[nt] = t
                    nt += 1
                    ob = np.int64(-1)
                else:
                    ob = np.int64(od)
                dist[t] = nd
                parent[t] = c
                if ob != b:
                    if cone and b + max(abs(cx + DX[d] - kx), abs(cy + DY[d] - ky)) > cone_bound:
                        pruned += 1
                        continue
                    if b == cb + 1:
                        buckets[q1, bn1] = t
                        bn1 += 1
                    else:
                        buckets[q2, bn2] = t
                        bn2 += 1
    st[LAST] = cb
    st[PRUNED] += pruned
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
def append_path_moves(parent, W, end, out, n):
    """Append to ``out[n:]`` the move codes from the search's source to ``end`` along ``parent``
    (grid ``W`` wide; ``out`` grows by doubling when full); returns (out, new n)."""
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
        out[i] = _MOVE_OF[(c % W - p % W + 1) * 3 + (c // W - p // W) + 1]
        i -= 1
        c = p
    return out, n + k


#: Columns of a checkpoint row (``wave_checkpoint``): the state after a bucket, and where its
#: queued cells start in the frontier log.
CK_CB, CK_LAST, CK_DONE, CK_NT, CK_HITS, CK_FR, CK_N0, CK_N1 = range(8)


@nb.njit(cache=True)
def wave_checkpoint(dist, parent, buckets, st, ck, nck, frc, frd, frp, nfr, nhits):
    """Record the wave's state after a bucket so that ``wave_restore`` can go back to it: the
    queued entries of the next two buckets, in order, with their cells' tentative distances and
    parents (appended to the frontier log ``frc``/``frd``/``frp`` from ``nfr``), the counters, and
    ``nhits`` (the caller's hit log length). Cells settled by then never change again, and every
    reached cell not settled is queued, so this is all a later search needs to resume here.
    Returns (ck, nck, frc, frd, frp, nfr), grown when full."""
    n0 = st[BN0]
    n1 = st[BN1]
    q0 = st[CB] % 3
    q1 = (st[CB] + 1) % 3
    need = nfr + n0 + n1
    if need > len(frc):
        m = max(2 * len(frc), need)
        frc2 = np.empty(m, dtype=frc.dtype)
        frd2 = np.empty(m, dtype=frd.dtype)
        frp2 = np.empty(m, dtype=frp.dtype)
        frc2[:nfr] = frc[:nfr]
        frd2[:nfr] = frd[:nfr]
        frp2[:nfr] = frp[:nfr]
        frc, frd, frp = frc2, frd2, frp2
    if nck >= ck.shape[0]:
        ck2 = np.empty((2 * ck.shape[0] + 4, ck.shape[1]), dtype=ck.dtype)
        ck2[:nck] = ck[:nck]
        ck = ck2
    ck[nck, CK_CB] = st[CB]
    ck[nck, CK_LAST] = st[LAST]
    ck[nck, CK_DONE] = st[DONE]
    ck[nck, CK_NT] = st[NT]
    ck[nck, CK_HITS] = nhits
    ck[nck, CK_FR] = nfr
    ck[nck, CK_N0] = n0
    ck[nck, CK_N1] = n1
    for r in range(2):
        q = q0 if r == 0 else q1
        for i in range(n0 if r == 0 else n1):
            c = buckets[q, i]
            frc[nfr] = c
            frd[nfr] = dist[c]
            frp[nfr] = parent[c]
            nfr += 1
    return ck, nck + 1, frc, frd, frp, nfr


@nb.njit(cache=True)
def wave_restore(dist, parent, touched, buckets, st, ck, i, frc, frd, frp):
    """Put the wave back to checkpoint ``ck[i]`` (taken by ``wave_checkpoint`` on this wave, with
    no ``wave_start`` since): the cells reached after it are cleared, the queued ones get their
    distances and parents of then, and the queue its entries of then, in order. Returns buckets
    (grown if needed)."""
    nt = ck[i, CK_NT]
    for j in range(nt, st[NT]):
        c = touched[j]
        dist[c] = np.inf
        parent[c] = -2
    n0 = ck[i, CK_N0]
    n1 = ck[i, CK_N1]
    buckets = _with_room_rows(buckets, max(n0, n1), len(dist))
    cb = ck[i, CK_CB]
    q0 = cb % 3
    q1 = (cb + 1) % 3
    f = ck[i, CK_FR]
    for r in range(2):
        q = q0 if r == 0 else q1
        for j in range(n0 if r == 0 else n1):
            c = frc[f]
            buckets[q, j] = c
            dist[c] = frd[f]
            parent[c] = frp[f]
            f += 1
    st[CB] = cb
    st[BN0] = n0
    st[BN1] = n1
    st[BN2] = 0
    st[NT] = nt
    st[DONE] = ck[i, CK_DONE]
    st[LAST] = ck[i, CK_LAST]
    st[PRUNED] = 0
    return buckets
