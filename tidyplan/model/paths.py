"""Travel distances on the 8-connected grid (SPEC section 2), numba-jitted.

Moves are N NE E SE S SW W NW (N = (0, +1)); an orthogonal move is 1 cell long, a diagonal one
sqrt(2), and a diagonal move needs both orthogonal cells it passes to be enterable (no corner
cutting). Distances here are in *cells*; multiply by ``World.s_per_cell`` for seconds.

Why a hand-written Dijkstra and not networkx or scipy.sparse.csgraph: the grid graph changes with
every set of objects on the floor, and building a graph object per floor state costs more than the
search itself. A jitted binary-heap Dijkstra over the implicit grid needs no graph at all and settles
millions of cells per second; tests cross-check it against networkx.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Optional

import numba as nb
import numpy as np

SQRT2 = float(np.sqrt(2.0))
MOVE_NAMES = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")
DX = np.array([0, 1, 1, 1, 0, -1, -1, -1], dtype=np.int64)
DY = np.array([1, 1, 0, -1, -1, -1, 0, 1], dtype=np.int64)
MOVE_LEN = np.array([1.0 if (dx == 0 or dy == 0) else SQRT2 for dx, dy in zip(DX, DY)], dtype=np.float64)
INF = np.inf
TIE = 1e-10  # A* tie-break towards the target (see ``dial`` and ``order_kernels.leg_astar``)


@nb.njit(cache=True, inline="always")
def move_target(free, w, h, c, d):
    """Cell reached from ``c`` by move ``d``, or -1 if the move is illegal under mask ``free``."""
    x = c % w
    y = c // w
    nx = x + DX[d]
    ny = y + DY[d]
    if nx < 0 or ny < 0 or nx >= w or ny >= h:
        return -1
    t = ny * w + nx
    if not free[t]:
        return -1
    if DX[d] != 0 and DY[d] != 0:
        if not free[y * w + nx] or not free[ny * w + x]:
            return -1
    return t


@nb.njit(cache=True, inline="always")
def octile(w, a, b):
    """Octile distance (cells) between cells ``a`` and ``b``: the length of the shortest 8-connected
    path on an open floor, a lower bound of every legal path."""
    dx = abs(a % w - b % w)
    dy = abs(a // w - b // w)
    lo = min(dx, dy)
    return (max(dx, dy) - lo) + lo * 1.4142135623730951


@nb.njit(cache=True)
def heap_push_fixed(hk, hv, n, k, v):
    """Push (k, v) on the binary min-heap ``hk/hv[:n]`` (room for one more); returns n + 1."""
    i = n
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= k:
            break
        hk[i] = hk[p]
        hv[i] = hv[p]
        i = p
    hk[i] = k
    hv[i] = v
    return n + 1


@nb.njit(cache=True)
def heap_push(hk, hv, n, k, v):
    """Push (k, v) on the min-heap ``hk/hv[:n]``, doubling the arrays when full; returns
    (hk, hv, n + 1) (the arrays may be new). The one heap of the project's A* and Dijkstra kernels."""
    if n >= len(hk):
        hk2 = np.empty(2 * len(hk), dtype=hk.dtype)
        hv2 = np.empty(2 * len(hv), dtype=hv.dtype)
        hk2[:n] = hk[:n]
        hv2[:n] = hv[:n]
        hk, hv = hk2, hv2
    return hk, hv, heap_push_fixed(hk, hv, n, k, v)


@nb.njit(cache=True)
def heap_pop(hk, hv, n):
    """Pop the minimum of the min-heap ``hk/hv[:n]`` (n > 0); returns (key, value, n - 1)."""
    top_k = hk[0]
    top_v = hv[0]
    n -= 1
    if n > 0:
        sift_down(hk, hv, n, 0, hk[n], hv[n])
    return top_k, top_v, n


@nb.njit(cache=True)
def sift_down(hk, hv, n, i, k, v):
    """Put (k, v) at slot ``i`` of the min-heap ``hk/hv[:n]`` and sift it down to its place."""
    while True:
        l = 2 * i + 1
        if l >= n:
            break
        r = l + 1
        m = r if (r < n and hk[r] < hk[l]) else l
        if hk[m] >= k:
            break
        hk[i] = hk[m]
        hv[i] = hv[m]
        i = m
    hk[i] = k
    hv[i] = v


@nb.njit(cache=True)
def heapify(hk, hv, n):
    """Restore the min-heap order of ``hk/hv[:n]`` after its keys changed (bottom-up sift-down)."""
    for i in range((n >> 1) - 1, -1, -1):
        sift_down(hk, hv, n, i, hk[i], hv[i])


@nb.njit(cache=True, inline="always")
def _listed(a, n, x):
    """Whether ``x`` is among ``a[:n]``."""
    for i in range(n):
        if a[i] == x:
            return True
    return False


@nb.njit(cache=True)
def port_ranges(lm, rp, n, lo, hi):
    """Each landmark's least (``lo``) and greatest (``hi``) static distance to the ports ``rp[:n]``."""
    for j in range(lm.shape[1]):
        lo[j] = np.inf
        hi[j] = -np.inf
        for i in range(n):
            v = lm[rp[i], j]
            lo[j] = min(lo[j], v)
            hi[j] = max(hi[j], v)


@nb.njit(cache=True, inline="always")
def port_bound(lm, w, t, rp, n, lo, hi):
    """A lower bound of the drive from cell ``t`` to the nearest of the ports ``rp[:n]`` (n > 0):
    the larger of the least octile distance to one and the landmark bound from ``port_ranges``
    (``landmarks`` says why). Consistent: a minimum, then a maximum, of consistent bounds."""
    hv = np.inf
    for i in range(n):
        hv = min(hv, octile(w, t, rp[i]))
    for j in range(lm.shape[1]):
        v = lm[t, j]
        hv = max(hv, lo[j] - v, v - hi[j])
    return hv


@nb.njit(cache=True)
def make_work(C):
    """A Dijkstra workspace for a grid of ``C`` cells (dist = inf, flags cleared), reused across
    legs: (dist, settled, is_port, parent, lastb, touched, buckets); ``reset`` clears a leg's marks."""
    dist = np.full(C, np.inf)
    settled = np.zeros(C, dtype=np.bool_)
    is_port = np.zeros(C, dtype=np.bool_)
    parent = np.full(C, -2, dtype=np.int64)
    lastb = np.full(C, -1, dtype=np.int64)
    touched = np.empty(C, dtype=np.int64)
    buckets = np.empty((3, C), dtype=np.int32)
    return dist, settled, is_port, parent, lastb, touched, buckets


@nb.njit(cache=True)
def reset(dist, settled, parent, lastb, touched, nt):
    """Undo a leg's marks on the ``nt`` touched cells."""
    for i in range(nt):
        c = touched[i]
        dist[c] = np.inf
        settled[c] = False
        parent[c] = -2
        lastb[c] = -1


@nb.njit(cache=True)
def dial(free, w, h, sc, sv, ns, ports, n_ports, out_v, dist, settled, is_port, parent, lastb, touched, buckets,
         tcell=None, first=False, lm=None):
    """The project's one Dijkstra kernel: multi-source, sources ``sc[:ns]`` with initial costs
    ``sv`` in ascending order (finite), under mask ``free``, stopped once every port
    ``ports[:n_ports]`` is settled (all reachable cells when ``n_ports`` is 0). Writes the port costs
    (inf if unreached) to ``out_v[:n_ports]`` and returns the number of cells reached (all of them
    settled when it ran to the end); ``dist``/``parent`` hold them (``parent`` -1 at a source, -2
    where unreached), and ``touched[:k]`` lists them when ``touched`` is not empty. ``is_port``
    (all False, C long) flags the ports while it runs.

    The queue is Dial's bucket queue with buckets one cell wide: every move is at least one cell
    long, so every cell in the lowest bucket is final (no heap order needed), and a relaxation
    lands one or two buckets ahead, so three buckets in a ring suffice. Each cell sits at most
    once in a bucket, so a bucket holds at most C cells. Cells of one bucket come out last-in
    first-out, which fixes the parents where shortest paths tie.

    Given ``tcell``, it is A* towards the item on cell ``tcell`` instead
    (``order_kernels.leg_astar`` says why it is exact): the sources in any order, the queue a
    binary heap keyed by ``g + h (1 + TIE)``, h = max(0, octile(cell, tcell) - r), r the largest
    octile distance from the item to a port; with ``first`` it stops at the first port settled.
    Given ``lm`` too with L > 0 columns (float64[C, L]: static distances from L landmarks,
    ``tidyplan.search.landmarks``), h is ``port_bound`` over the ports not settled yet (the
    least octile distance to one, or the landmark bound where larger), and each settled port
    is dropped from it, the queue re-keyed (``heapify``): every settled cell still has its
    exact distance (the bound stays consistent, and a re-keyed queue is A* from the settled
    set), and the search aims at the ports still open.
    Both searches are one loop because its settle-and-relax body is the hot part: a helper
    function taking the arrays, even inlined, pays reference counting per call (2.5-4x here). The
    ``tcell is None`` tests are decided when numba compiles (dead-branch pruning on the argument's
    type), so each search runs without the other's branches.
    The move rule is ``move_target``'s without its two divisions per move. The sources enter
    through the same relaxation as the moves (as the candidates of "cell" -1), each when its
    bucket comes up (all at once for A*).
    """
    track = len(touched) > 0
    remaining = 0
    r = 0.0
    for i in range(n_ports):
        p = ports[i]
        if not is_port[p]:
            is_port[p] = True
            remaining += 1
        if tcell is not None:
            r = max(r, octile(w, p, tcell))
    L = 0
    if lm is not None:
        L = lm.shape[1]
    alt = L > 0  # landmarks given: aim at the ports not settled yet (else the plain octile bound)
    rp = np.empty(remaining if alt else 0, dtype=np.int64)  # the ports not settled yet
    lo = np.empty(L)
    hi = np.empty(L)
    if lm is not None and alt:
        k = 0
        for i in range(n_ports):
            p = ports[i]
            if is_port[p] and k < remaining and not _listed(rp, k, p):
                rp[k] = p
                k += 1
        port_ranges(lm, rp, len(rp), lo, hi)
    hk = np.empty(0 if tcell is None else 1024, dtype=np.float64)
    hc = np.empty(0 if tcell is None else 1024, dtype=np.int64)
    nh = 0
    nt = 0
    si = 0
    bn0 = 0
    bn1 = 0
    bn2 = 0
    cb = np.int64(sv[0]) if ns > 0 and tcell is None else np.int64(0)
    k = 0.0
    x = 0
    y = 0
    c = np.int64(-1)  # the cell to expand; -1: the sources due
    while True:
        if c < 0:
            ne = ns
            if tcell is None:
                ne = si
                while ne < ns and np.int64(sv[ne]) <= cb:
                    ne += 1
            n_cand = ne - si
        else:
            k = dist[c]
            x = c % w
            y = (c - x) // w
            n_cand = 8
        for d in range(n_cand):
            if c < 0:
                t = sc[si]
                nd = sv[si]
                si += 1
            else:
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
                    if track:
                        touched[nt] = t
                    nt += 1
                dist[t] = nd
                parent[t] = c
                if tcell is not None:
                    if lm is not None and alt:
                        hv = port_bound(lm, w, t, rp, remaining, lo, hi)
                    else:
                        hv = max(octile(w, t, tcell) - r, 0.0)
                    hk, hc, nh = heap_push(hk, hc, nh, nd + hv * (1.0 + TIE), t)
                else:
                    b = np.int64(nd)  # cb for a source, cb + 1 or cb + 2 after a move
                    if lastb[t] != b:
                        lastb[t] = b
                        if b == cb:
                            buckets[b % 3, bn0] = t
                            bn0 += 1
                        elif b == cb + 1:
                            buckets[b % 3, bn1] = t
                            bn1 += 1
                        else:
                            buckets[b % 3, bn2] = t
                            bn2 += 1
        # the next cell to settle (after a new bucket's due sources)
        if tcell is not None:
            if nh == 0:
                break
            _, c, nh = heap_pop(hk, hc, nh)
        elif bn0 > 0:
            bn0 -= 1
            c = np.int64(buckets[cb % 3, bn0])
        elif bn1 > 0 or bn2 > 0:
            cb += 1
            bn0 = bn1
            bn1 = bn2
            bn2 = 0
            c = np.int64(-1)
            continue
        elif si < ns:
            cb = np.int64(sv[si])
            c = np.int64(-1)
            continue
        else:
            break
        if settled[c]:
            c = np.int64(-1)
            continue
        settled[c] = True
        if is_port[c]:
            remaining -= 1
            if remaining == 0 or first:
                break
            if lm is not None and alt:  # aim at the ports left: drop this one, re-key the queue
                for i in range(remaining + 1):
                    if rp[i] == c:
                        rp[i] = rp[remaining]
                        break
                port_ranges(lm, rp, remaining, lo, hi)
                for i in range(nh):
                    hk[i] = dist[hc[i]] + port_bound(lm, w, hc[i], rp, remaining, lo, hi) * (1.0 + TIE)
                heapify(hk, hc, nh)
    for i in range(n_ports):
        p = ports[i]
        out_v[i] = dist[p] if settled[p] else np.inf
        is_port[p] = False
    return nt



def padded(free: np.ndarray, w: int, h: int) -> tuple[np.ndarray, int]:
    """(mask on the grid framed by one blocked cell each side, raveled; its row width w + 2):
    ``full_field``'s floor, whose moves then need no bounds test. Cell (x, y) is (y + 1)(w + 2) + x + 1."""
    fp = np.zeros((h + 2, w + 2), dtype=np.bool_)
    fp[1:-1, 1:-1] = np.asarray(free, dtype=np.bool_).reshape(h, w)
    return fp.ravel(), w + 2


@nb.njit(cache=True)
def grid_field(fp, W, src, target, n_target, max_d, dist, lastb, buckets, settled, touched):
    """A Dial field from one cell ``src`` of the padded mask ``fp`` (``padded``), stopped once the
    ``n_target`` cells flagged in ``target`` are settled (never when it is 0) or before the first
    bucket past ``max_d`` (inf: no limit). Returns (cells touched, frontier): every cell it did
    not settle is at least ``frontier`` away (inf when it ran out of cells: they are unreachable).

    Workspace over the padded cells, as ``make_work`` leaves it: ``dist`` inf, ``lastb`` -1,
    ``settled`` False, ``buckets`` int32[3, len(fp)]; ``touched[:k]`` lists the cells reached
    (``dist``/``settled`` hold them) until ``clear_field`` undoes them.

    The same search as ``dial`` without a source list, parents or A* mode and without bounds
    tests (the frame blocks): about twice as fast per cell, which is what the static port model's
    one field per receptacle port costs on a million-cell floor. A cell is stale in a bucket when
    its distance has since dropped into an earlier one (it was expanded there). Cells of one
    bucket come out in no order, so the frontier is the bucket's floor, not the last distance.
    """
    off = np.array([W, W + 1, 1, 1 - W, -W, -W - 1, -1, W - 1])
    cor_x = np.array([0, 1, 0, 1, 0, -1, 0, -1])  # a diagonal move's corner cells: c + dx, c + dy W
    cor_y = np.array([0, W, 0, -W, 0, -W, 0, W])
    dist[src] = 0.0
    lastb[src] = 0
    buckets[0, 0] = src
    touched[0] = src
    nt = 1
    remaining = n_target
    cb = np.int64(0)
    n0 = 1
    n1 = 0
    n2 = 0
    while True:
        if n0 == 0:
            if n1 == 0 and n2 == 0:
                return nt, np.inf
            cb += 1
            if cb > max_d:
                return nt, float(cb)
            n0 = n1
            n1 = n2
            n2 = 0
            continue
        n0 -= 1
        c = np.int64(buckets[cb % 3, n0])
        k = dist[c]
        if np.int64(k) != cb:
            continue  # stale: expanded from an earlier bucket
        settled[c] = True
        if target[c]:
            remaining -= 1
            if remaining == 0:
                return nt, float(cb)
        for d in range(8):
            t = c + off[d]
            if not fp[t]:
                continue
            nd = k + MOVE_LEN[d]
            if nd < dist[t]:
                if d & 1 and (not fp[c + cor_x[d]] or not fp[c + cor_y[d]]):
                    continue
                if dist[t] == np.inf:
                    touched[nt] = t
                    nt += 1
                dist[t] = nd
                b = np.int64(nd)  # cb + 1 or cb + 2
                if lastb[t] != b:
                    lastb[t] = b
                    if b == cb + 1:
                        buckets[b % 3, n1] = t
                        n1 += 1
                    else:
                        buckets[b % 3, n2] = t
                        n2 += 1


@nb.njit(cache=True)
def clear_field(dist, lastb, settled, touched, nt):
    """Undo ``grid_field``'s marks on its ``nt`` touched cells."""
    for i in range(nt):
        c = touched[i]
        dist[c] = np.inf
        lastb[c] = -1
        settled[c] = False


@nb.njit(cache=True)
def octile_path_free(free, w, a, b):
    """Whether one of the two octile-shortest paths from cell ``a`` to cell ``b`` (all diagonal
    moves first, or all straight moves first) is legal under mask ``free``. Then the driving
    distance is exactly ``octile(w, a, b)`` (a legal path of that length, and no path is shorter):
    a certificate that costs the path's length instead of a field."""
    ax = a % w
    ay = a // w
    dx = b % w - ax
    dy = b // w - ay
    sx = (dx > 0) - (dx < 0)
    sy = (dy > 0) - (dy < 0)
    nd = min(abs(dx), abs(dy))
    ns = max(abs(dx), abs(dy)) - nd
    tx = sx if abs(dx) >= abs(dy) else 0
    ty = 0 if abs(dx) >= abs(dy) else sy
    for order in range(2):
        x = ax
        y = ay
        ok = True
        for s in range(nd + ns):
            diag = s < nd if order == 0 else s >= ns
            mx = sx if diag else tx
            my = sy if diag else ty
            nx = x + mx
            ny = y + my
            if not free[ny * w + nx] or (diag and (not free[y * w + nx] or not free[ny * w + x])):
                ok = False
                break
            x = nx
            y = ny
        if ok:
            return True
    return False


@nb.njit(cache=True)
def dijkstra(free, w, h, sources, init, dist, parent):
    """Multi-source Dijkstra: ``dist[c]`` = min over sources s of ``init[s] + len(path s -> c)``.

    ``free`` is the enterable mask; sources need not be enterable themselves (a robot may stand
    anywhere it already is). ``parent[c]`` is the previous cell on a shortest path (-1 at sources,
    -2 where unreached). Fills ``dist``/``parent`` in place and returns the number of settled cells.
    A whole-grid run of ``dial`` (sources by ``np.argsort`` of their costs).
    """
    C = w * h
    for c in range(C):
        dist[c] = np.inf
        parent[c] = -2
    order = np.argsort(init)
    ns = 0
    for i in range(len(order)):
        if np.isfinite(init[order[i]]):
            ns += 1
    if ns == 0:
        return 0
    sc = np.empty(ns, dtype=np.int64)
    sv = np.empty(ns, dtype=np.float64)
    for i in range(ns):
        sc[i] = sources[order[i]]
        sv[i] = init[order[i]]
    none = np.empty(0, dtype=np.int64)
    return dial(free, w, h, sc, sv, ns, none, 0, np.empty(0), dist, np.zeros(C, dtype=np.bool_),
                np.zeros(C, dtype=np.bool_), parent, np.full(C, -1, dtype=np.int64), none,
                np.empty((3, C), dtype=np.int32))


@nb.njit(cache=True)
def flood(free, w, h, start):
    """bool[C]: the cells reachable from ``start`` by legal moves. A diagonal move is legal only
    when both cells it cuts past are free, so it can always be replaced by two straight moves: the
    component is the 4-connected one (four neighbours, no divisions per move; about ten times
    faster on large floors than expanding all eight moves)."""
    C = w * h
    seen = np.zeros(C, dtype=np.bool_)
    stack = np.empty(C + 1, dtype=np.int64)
    seen[start] = True
    stack[0] = start
    top = 1
    while top > 0:
        top -= 1
        c = stack[top]
        x = c % w
        if x > 0 and free[c - 1] and not seen[c - 1]:
            seen[c - 1] = True
            stack[top] = c - 1
            top += 1
        if x < w - 1 and free[c + 1] and not seen[c + 1]:
            seen[c + 1] = True
            stack[top] = c + 1
            top += 1
        if c >= w and free[c - w] and not seen[c - w]:
            seen[c - w] = True
            stack[top] = c - w
            top += 1
        if c + w < C and free[c + w] and not seen[c + w]:
            seen[c + w] = True
            stack[top] = c + w
            top += 1
    return seen


def reachable_mask(free: np.ndarray, w: int, h: int, start: int) -> np.ndarray:
    """bool[C]: cells reachable from ``start`` by legal moves."""
    return flood(free, np.int64(w), np.int64(h), np.int64(start))


def distance_field(
    free: np.ndarray, w: int, h: int, sources, init=None
) -> tuple[np.ndarray, np.ndarray]:
    """Shortest path lengths (cells) from ``sources`` (with optional initial costs) and parents."""
    src = np.atleast_1d(np.asarray(sources, dtype=np.int64))
    ini = np.zeros(len(src)) if init is None else np.atleast_1d(np.asarray(init, dtype=np.float64))
    dist = np.empty(w * h, dtype=np.float64)
    parent = np.empty(w * h, dtype=np.int64)
    dijkstra(free, w, h, src, ini, dist, parent)
    return dist, parent


def path_to(parent: np.ndarray, target: int) -> list[int]:
    """Cells from the field's source to ``target`` (both included), following ``parent``."""
    if parent[target] == -2:
        raise ValueError(f"cell {target} is not reached by this field")
    out = [int(target)]
    while parent[out[-1]] >= 0:
        out.append(int(parent[out[-1]]))
    out.reverse()
    return out


def moves_along(cells: list[int], w: int) -> list[int]:
    """Move codes (0..7) that walk the given chain of adjacent cells."""
    lut = {(int(dx), int(dy)): d for d, (dx, dy) in enumerate(zip(DX, DY))}
    out = []
    for a, b in zip(cells, cells[1:]):
        out.append(lut[(b % w - a % w, b // w - a // w)])
    return out


class FieldCache:
    """LRU cache of distance fields keyed by (floor mask, sources): fields are reused across
    planners and legs because the blocking depends only on which objects lie on the floor.

    Bounded both in entries (``maxsize``) and in bytes (``max_bytes``, default 512 MiB): on a
    2000x2000 floor one field and its parents take 64 MB, so a count alone would let the cache
    grow to hundreds of gigabytes. The newest field is always kept."""

    def __init__(self, world, maxsize: int = 4096, max_bytes: int = 512 * 2**20):
        self.world = world
        self.maxsize = maxsize
        self.max_bytes = max_bytes
        self._fields: OrderedDict = OrderedDict()
        self.nbytes = 0
        self.hits = 0
        self.misses = 0

    def get(self, on_floor: np.ndarray, sources, init=None) -> tuple[np.ndarray, np.ndarray]:
        src = np.atleast_1d(np.asarray(sources, dtype=np.int64))
        key = (np.packbits(on_floor).tobytes(), src.tobytes(), None if init is None else np.asarray(init, dtype=np.float64).tobytes())
        hit = self._fields.get(key)
        if hit is not None:
            self.hits += 1
            self._fields.move_to_end(key)
            return hit
        self.misses += 1
        w = self.world
        res = distance_field(w.enterable(on_floor), w.width, w.height, src, init)
        self._fields[key] = res
        self.nbytes += _field_bytes(res)
        while len(self._fields) > 1 and (len(self._fields) > self.maxsize or self.nbytes > self.max_bytes):
            _, old = self._fields.popitem(last=False)
            self.nbytes -= _field_bytes(old)
        return res


def _field_bytes(res) -> int:
    return int(sum(getattr(a, "nbytes", 0) for a in res))


@nb.njit(cache=True)
def nearest_reach_cells(dist, free, targets, w, h, reach, s_per_cell):
    """For each target cell: the enterable cell within Chebyshev ``reach`` of it with the least
    distance in ``dist``; ties (seconds rounded to 1e-9, SPEC section 6): smallest x, then y.

    Returns (cells of travel, best cell), with (inf, -1) where no reach cell is reached.
    """
    n = len(targets)
    best_d = np.full(n, np.inf)
    best_c = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        t = targets[i]
        tx = t % w
        ty = t // w
        best_key = np.inf
        bx = 0
        by = 0
        for y in range(max(0, ty - reach), min(h - 1, ty + reach) + 1):
            for x in range(max(0, tx - reach), min(w - 1, tx + reach) + 1):
                c = y * w + x
                if not free[c]:
                    continue
                d = dist[c]
                if not np.isfinite(d):
                    continue
                key = np.round(d * s_per_cell, 9)
                if key < best_key or (key == best_key and (x < bx or (x == bx and y < by))):
                    best_key = key
                    bx = x
                    by = y
                    best_d[i] = d
                    best_c[i] = c
    return best_d, best_c


def nearest_reach_cell(world, dist: np.ndarray, target_cell: int, enterable: np.ndarray) -> tuple[float, Optional[int]]:
    """The cell reaching ``target_cell`` with the least distance in ``dist``; ties: smallest x, then y.

    Distances are compared as seconds rounded to 1e-9 (SPEC section 6). Returns (cells, cell) or
    (inf, None) when no reach cell is reached.
    """
    d, c = nearest_reach_cells(dist, enterable, np.array([target_cell], dtype=np.int64), world.width, world.height,
                               world.reach, world.s_per_cell)
    return (float(d[0]), int(c[0])) if c[0] >= 0 else (INF, None)


# ----------------------------------------------------------------------------- static all-pairs table
#: Most bytes ``static_pairs`` may build (float32 S x S); past it callers use one field per source.
ALL_PAIRS_BYTES = 64 * 2**20


def pairs_fit(n_cells: int) -> bool:
    """Does the all-pairs table of ``n_cells`` cells fit ``ALL_PAIRS_BYTES`` (4 bytes a pair)?"""
    return int(n_cells) ** 2 * 4 <= ALL_PAIRS_BYTES


@nb.njit(cache=True)
def all_pairs(free, w, h, cells):
    """float32[S, S]: shortest path lengths (cells) between every pair of ``cells`` under mask
    ``free`` (inf: unreachable); one whole-grid Dijkstra per source."""
    S = len(cells)
    out = np.empty((S, S), dtype=np.float32)
    dist = np.empty(w * h)
    parent = np.empty(w * h, dtype=np.int64)
    src = np.empty(1, dtype=np.int64)
    ini = np.zeros(1)
    for i in range(S):
        src[0] = cells[i]
        dijkstra(free, w, h, src, ini, dist, parent)
        for j in range(S):
            out[i, j] = dist[cells[j]]
    return out


_PAIRS: dict = {}


def static_pairs(free: np.ndarray, w: int, h: int, cells: np.ndarray) -> np.ndarray:
    """``all_pairs`` of one static map, kept for the last map asked: every random layout of a
    scenario shares its map, so the episodes after the first skip the table (~0.7 s on 50x50).
    Shared: a caller must not write to it."""
    key = (int(w), int(h), np.asarray(free, dtype=np.bool_).tobytes(), np.asarray(cells, dtype=np.int64).tobytes())
    hit = _PAIRS.get(key)
    if hit is None:
        _PAIRS.clear()
        hit = _PAIRS[key] = all_pairs(np.asarray(free, dtype=np.bool_), np.int64(w), np.int64(h),
                                      np.asarray(cells, dtype=np.int64))
    return hit
