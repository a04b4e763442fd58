"""pomcp's leaf model on the one MCTS engine (``tidyplan.search.tree``): macros on belief particles.

Edges are *macro actions* with labels that keep their meaning between decisions: ``k < n`` is
"do job k" (known object id ``k``, or the ``k - n_known``-th object a particle reveals, which is
the id it would get when really found), ``n + b`` is "go look at region b" (drive to block
``b``'s representative cell). The tree is open loop over macro sequences (node payloads are
empty); the state lives in the model's scratch, one particle per iteration:

* ``begin``: draw a particle exactly from the belief (``tidyplan.model.belief.sample_layout``),
  reset the scratch (seen mask, job states, robot cell);
* ``step``: apply the macro to the particle and return its travel seconds: a job drives to the
  object's nearest reach cell (static distances), and for a place object on to its receptacle's
  (for a known object priced on the known floor, the other known objects blocking: the
  controller's ``lfield``; a known place object whose receptacle cannot be reached once lifted is
  no macro at the root, ``st0`` 3, and is left to the leaf estimate);
  a look drives to the region's cell. Cells seen at each end point are marked, and particle objects
  on them become known jobs; with ``path_k > 0`` also the sight of every ``path_k``-th cell of a
  static shortest path (``_walk``: descending the all-pairs table; for ``path_k = 1`` it marks
  only what each step adds, ``tidyplan.planners.pomcp.sight``). A job that is not available on
  this particle (not revealed, or done) falls back to the nearest available job, else the nearest
  look (the open-loop reading of "do the next object found");
* ``leaf_value``: a clairvoyant estimate on the particle: nearest-neighbour order (SPEC 6's rule
  on static distances) over every object left, the unseen ones at their particle cells, plus
  ``c_explore`` seconds per object still unseen (what finding it costs beyond driving to it), plus
  ``c_tour`` times a nearest-neighbour tour over the region cells still seeing wanted unseen cells.

Handling seconds are the same for every plan (SPEC 4), so only travel is counted.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from tidyplan.model.belief import sample_layout
from tidyplan.planners.pomcp.sight import step_dir
from tidyplan.search.tree import leaf_model, set_candidates, sort_candidates

SQRT2 = np.sqrt(2.0)


class BeliefMacros(NamedTuple):
    """Arrays and constants of one decision's search (see the module docstring)."""

    w: int
    h: int
    reach: int
    s: float  # seconds per cell
    row: np.ndarray  # int64[C]: row of a cell in D, -1 where nobody stands
    D: np.ndarray  # float32[S, S]: static cells between stand cells; (1, 1) = use octile
    hasD: bool
    soff: np.ndarray  # sight CSR (tidyplan.model.observe.SightTable)
    sdata: np.ndarray
    srow: np.ndarray
    has_sight: bool
    doff: np.ndarray  # what a step adds to the sight (tidyplan.planners.pomcp.sight.step_gains)
    ddata: np.ndarray
    has_steps: bool
    radius: int
    want0: np.ndarray  # bool[C]: cells worth seeing a priori (observable, could hold an object)
    root_seen: np.ndarray
    seen: np.ndarray  # scratch
    pool: np.ndarray  # int64[P]: support of the unseen objects
    p_toss: float
    n_rec: int
    n: int
    nk: int
    u: int
    root_cell: int
    rec_cell: np.ndarray
    st0: np.ndarray  # int8[n]: 0 unseen, 1 on the floor, 2 done, 3 on the floor but its place leg blocked now
    st: np.ndarray  # scratch
    scell: np.ndarray
    stoss: np.ndarray
    srec: np.ndarray
    hcell: np.ndarray  # int64[u]: this iteration's particle
    htoss: np.ndarray
    hrec: np.ndarray
    hfound: np.ndarray
    hat: np.ndarray  # int64[C]: this particle's object index on a cell (-1: none)
    path_k: int  # sight marked every path_k cells along a macro's path (0: end points only)
    c_tour: float
    tacts: np.ndarray  # scratch int64[B]
    cur: np.ndarray  # int64[2]: robot cell, objects revealed
    rep: np.ndarray  # int64[B]: region cells (-1: none)
    rmax: int
    c_explore: float
    rollout: bool  # leaf value: the base policy's rollout (True) or leaf_estimate alone
    tour_leaf: bool  # leaf value: the tour rollout (``leaf_tour``; over ``rollout``)
    cover: np.ndarray  # int64[V]: the episode's cover viewpoints (``leaf_tour``'s looks)
    acts: np.ndarray  # scratch int64[K]
    keys: np.ndarray  # scratch f8[K]
    rng: np.ndarray
    paired: bool  # the k-th simulation of every root child runs on particle k of the set below
    pcell: np.ndarray  # int64[P, u]: the decision's particle set, rows drawn so far (>= 1; unused unless paired)
    ptoss: np.ndarray  # bool[P, u]
    prec: np.ndarray  # int64[P, u]
    control: bool  # with paired: the control variate (each return less its particle's root estimate)
    pbase: np.ndarray  # f8[P]: each particle's root estimate less the mean over the set in use
    pn: np.ndarray  # int64[1]: particles of the set in use (those with a baseline, with control)
    pidx: np.ndarray  # int64[1] scratch: this iteration's particle in the set (-1: a fresh draw)
    lfield: np.ndarray  # float32[L, C]: per known place object, cells to its receptacle's reach on the known floor
    lrow: np.ndarray  # int64[n]: a slot's row in lfield (-1: its place leg is priced on the static map)


# ----------------------------------------------------------------------------- distances
@nb.njit(cache=True)
def _pair(D, row, w, s, hasD, a, b):
    """Seconds between cells ``a`` and ``b``: the all-pairs table where both have a row, else octile."""
    if hasD:
        ra = row[a]
        rb = row[b]
        if ra >= 0 and rb >= 0:
            return D[ra, rb] * s
    dx = abs(a % w - b % w)
    dy = abs(a // w - b // w)
    lo = min(dx, dy)
    return ((max(dx, dy) - lo) + SQRT2 * lo) * s


@nb.njit(cache=True)
def _reach(D, row, w, h, reach, s, hasD, p, target):
    """(seconds, end cell) from ``p`` to the nearest stand cell reaching ``target`` (``_pair``)."""
    tx = target % w
    ty = target // w
    best = np.inf
    end = -1
    for y in range(max(0, ty - reach), min(h - 1, ty + reach) + 1):
        for x in range(max(0, tx - reach), min(w - 1, tx + reach) + 1):
            q = y * w + x
            if q == target or row[q] < 0:
                continue
            d = _pair(D, row, w, s, hasD, p, q)
            if d < best:
                best = d
                end = q
    if end < 0:
        return _pair(D, row, w, s, hasD, p, target), p
    return best, end


@nb.njit(cache=True)
def _dist(M, a, b):
    return _pair(M.D, M.row, M.w, M.s, M.hasD, a, b)


@nb.njit(cache=True)
def _go(M, p, target):
    """(seconds, end cell) from ``p`` to the nearest stand cell reaching ``target``."""
    return _reach(M.D, M.row, M.w, M.h, M.reach, M.s, M.hasD, p, target)


# ----------------------------------------------------------------------------- sight on the particle
# A call that passes the model (a named tuple of some 60 fields, arrays flattened into arguments)
# costs about a third of a microsecond, as does every inlined one (its arguments copied, each
# array's reference count touched): the hot loops below therefore test a cell in place and call
# ``_found`` only for a particle object, and price distances on the bare arrays (``_pair``,
# ``_reach``).
@nb.njit(cache=True)
def _found(M, c):
    """Particle object on cell ``c`` (just seen) becomes the next known job, unless found already."""
    i = M.hat[c]
    if not M.hfound[i]:
        k = M.nk + M.cur[1]
        M.cur[1] += 1
        M.hfound[i] = True
        M.scell[k] = M.hcell[i]
        M.stoss[k] = M.htoss[i]
        M.srec[k] = M.hrec[i]
        M.st[k] = 1


@nb.njit(cache=True)
def _see(M, c):
    """Mark cell ``c`` seen; a particle object on it becomes the next known job."""
    if not M.seen[c]:
        M.seen[c] = True
        if M.hat[c] >= 0:
            _found(M, c)


@nb.njit(cache=True)
def _reveal(M, p):
    seen, hat = M.seen, M.hat
    if M.has_sight and M.srow[p] >= 0:
        r = M.srow[p]
        sdata = M.sdata
        for j in range(M.soff[r], M.soff[r + 1]):
            c = sdata[j]
            if not seen[c]:
                seen[c] = True
                if hat[c] >= 0:
                    _found(M, c)
    else:  # no table row: the square of the radius, occlusion ignored
        px = p % M.w
        py = p // M.w
        for y in range(max(0, py - M.radius), min(M.h - 1, py + M.radius) + 1):
            for x in range(max(0, px - M.radius), min(M.w - 1, px + M.radius) + 1):
                c = y * M.w + x
                if not seen[c]:
                    seen[c] = True
                    if hat[c] >= 0:
                        _found(M, c)


@nb.njit(cache=True)
def _descend(M, p, rb):
    """The next cell from ``p`` on a static shortest path to the stand cell of row ``rb`` (the
    neighbour that lowers the all-pairs distance most; -1 where none does)."""
    px = p % M.w
    py = p // M.w
    here = M.D[rb, M.row[p]]
    best = np.inf
    nq = -1
    for dy in range(-1, 2):
        for dx in range(-1, 2):
            x = px + dx
            y = py + dy
            if (dx == 0 and dy == 0) or x < 0 or y < 0 or x >= M.w or y >= M.h:
                continue
            q = y * M.w + x
            rq = M.row[q]
            if rq < 0:
                continue
            dq = M.D[rb, rq]
            if dq < here:
                key = dq + (SQRT2 if dx != 0 and dy != 0 else 1.0)
                if key < best:
                    best = key
                    nq = q
    return nq


@nb.njit(cache=True)
def _step_sight(M, p, q):
    """Mark what the step ``p -> q`` adds to the sight (``step_gains``; all of ``q``'s sight
    where either cell has no table row)."""
    r = M.srow[p]
    if r >= 0 and M.srow[q] >= 0:
        d = step_dir(M.w, p, q)
        for j in range(M.doff[r * 8 + d], M.doff[r * 8 + d + 1]):
            _see(M, M.ddata[j])
    else:
        _reveal(M, q)


@nb.njit(cache=True)
def _walk(M, a, b):
    """Drive ``a -> b`` on the particle's sight: mark the sight of every ``path_k``-th cell of a
    static shortest path (descending the all-pairs table; a straight line when there is none),
    and of ``b``. ``path_k = 0``: ``b`` only (end-point sight). ``path_k = 1`` with the step
    table marks the same cells step by step, only what each step adds (``_step_sight``): that
    needs ``a``'s own sight seen already, which holds in the simulation (every macro ends by
    marking its end cell's sight, and the root cell's is seen in truth)."""
    if M.path_k > 0 and a != b:
        if M.hasD and M.row[a] >= 0 and M.row[b] >= 0:
            by_step = M.path_k == 1 and M.has_steps
            rb = M.row[b]
            p = a
            n = 0
            lim = 4 * (M.w + M.h)
            while p != b and n < lim:
                q = _descend(M, p, rb)
                if q < 0:
                    break
                n += 1
                if by_step:
                    _step_sight(M, p, q)
                elif n % M.path_k == 0 and q != b:
                    _reveal(M, q)
                p = q
            if by_step and p == b:
                return
        else:
            ax = a % M.w
            ay = a // M.w
            dx = b % M.w - ax
            dy = b // M.w - ay
            steps = max(abs(dx), abs(dy))
            for t in range(M.path_k, steps, M.path_k):
                q = int(ay + round(dy * t / steps)) * M.w + int(ax + round(dx * t / steps))
                if M.row[q] >= 0:
                    _reveal(M, q)
    _reveal(M, b)


@nb.njit(cache=True)
def _sees(soff, sdata, srow, want0, seen, has_sight, w, h, radius, p):
    """Wanted unseen cells in the sight of ``p`` (``_gain`` on the bare arrays)."""
    g = 0
    if has_sight and srow[p] >= 0:
        r = srow[p]
        for j in range(soff[r], soff[r + 1]):
            c = sdata[j]
            if want0[c] and not seen[c]:
                g += 1
    else:
        px = p % w
        py = p // w
        for y in range(max(0, py - radius), min(h - 1, py + radius) + 1):
            for x in range(max(0, px - radius), min(w - 1, px + radius) + 1):
                c = y * w + x
                if want0[c] and not seen[c]:
                    g += 1
    return g


@nb.njit(cache=True)
def _gain(M, p):
    """Wanted unseen cells (this iteration) in the sight of ``p``."""
    return _sees(M.soff, M.sdata, M.srow, M.want0, M.seen, M.has_sight, M.w, M.h, M.radius, p)


@nb.njit(cache=True)
def _gains(M, out):
    """``out[b]``: the wanted unseen cells region ``b``'s cell sees (0 where it has none)."""
    soff, sdata, srow, want0, seen, rep = M.soff, M.sdata, M.srow, M.want0, M.seen, M.rep
    for b in range(len(rep)):
        out[b] = _sees(soff, sdata, srow, want0, seen, M.has_sight, M.w, M.h, M.radius, rep[b]) if rep[b] >= 0 else 0


@nb.njit(cache=True)
def _any_gain(M):
    """Whether some region's cell still sees a wanted unseen cell."""
    soff, sdata, srow, want0, seen, rep = M.soff, M.sdata, M.srow, M.want0, M.seen, M.rep
    for b in range(len(rep)):
        if rep[b] >= 0 and _sees(soff, sdata, srow, want0, seen, M.has_sight, M.w, M.h, M.radius, rep[b]) > 0:
            return True
    return False


# ----------------------------------------------------------------------------- macros
@nb.njit(cache=True)
def _place(M, k, e):
    """(seconds, end cell) of carrying place object ``k`` from ``e`` to its receptacle: the end
    cell by static travel, the seconds on the known floor where the controller gave a field (a
    known object: the other known objects block), else static."""
    c2, e2 = _go(M, e, M.rec_cell[M.srec[k]])
    if M.lrow[k] >= 0:
        d = M.lfield[M.lrow[k], e]
        if d < np.inf and d * M.s > c2 + 1e-6:  # longer than static: known objects are in the way
            c2 = d * M.s
    return c2, e2


@nb.njit(cache=True)
def _job(M, k):
    c, e = _go(M, M.cur[0], M.scell[k])
    M.st[k] = 2
    _walk(M, M.cur[0], e)
    M.cur[0] = e
    if not M.stoss[k]:
        c2, e2 = _place(M, k, e)
        c += c2
        _walk(M, e, e2)
        M.cur[0] = e2
    return c


@nb.njit(cache=True)
def _look(M, b):
    p = M.rep[b]
    c = _dist(M, M.cur[0], p)
    _walk(M, M.cur[0], p)
    M.cur[0] = p
    return c


@nb.njit(cache=True)
def _first_min(keys):
    """Index of the least finite key (the first on ties; -1: none is finite)."""
    if len(keys) == 0:
        return -1
    i = np.argmin(keys)
    return i if keys[i] < np.inf else -1


@nb.njit(cache=True)
def _nearest_job(M):
    """The nearest available job (the first on ties; -1: none)."""
    keys = np.full(M.n, np.inf)
    D, row, st, scell, p = M.D, M.row, M.st, M.scell, M.cur[0]
    for k in range(M.n):
        if st[k] == 1:
            keys[k], _ = _reach(D, row, M.w, M.h, M.reach, M.s, M.hasD, p, scell[k])
    return _first_min(keys)


@nb.njit(cache=True)
def _look_keys(M, per_cell):
    """Per region: the drive to its cell, or with ``per_cell`` the drive and the look's seconds per
    wanted unseen cell it sees; inf where it sees none."""
    keys = np.full(len(M.rep), np.inf)
    _gains(M, M.tacts)
    D, row, rep, p = M.D, M.row, M.rep, M.cur[0]
    for b in range(len(rep)):
        g = M.tacts[b]
        if g > 0:
            dd = _pair(D, row, M.w, M.s, M.hasD, p, rep[b])
            keys[b] = (dd + M.s) / g if per_cell else dd
    return keys


@nb.njit(cache=True)
def _step(M, T, u, d):
    if M.paired and d == 0:  # still the root's state: load this child's next particle
        k = T.N[u] % M.pn[0]
        M.pidx[0] = k
        _load(M, k)
    return _macro(M, T.action[u])


@nb.njit(cache=True)
def _macro(M, a):
    """Apply macro ``a`` to the particle in the scratch; its travel seconds."""
    if a < M.n:
        if M.st[a] == 1:
            return _job(M, a)
        k = _nearest_job(M)
        if k >= 0:
            return _job(M, k)
        bb = _first_min(_look_keys(M, False))
        return _look(M, bb) if bb >= 0 else 0.0
    b = a - M.n
    if M.rep[b] >= 0:
        return _look(M, b)
    return 0.0


@nb.njit(cache=True)
def _load(M, k):
    """Make particle ``k`` of the decision's set this iteration's particle (before its first macro:
    nothing of it is revealed yet)."""
    for i in range(M.u):
        M.hat[M.hcell[i]] = -1
    M.hcell[:] = M.pcell[k]
    M.htoss[:] = M.ptoss[k]
    M.hrec[:] = M.prec[k]
    for i in range(M.u):
        M.hat[M.hcell[i]] = i


@nb.njit(cache=True)
def sample_rows(pool, u, p_toss, n_rec, rng, cells, toss, rec, lo, hi):
    """Rows ``lo..hi-1`` of a particle set, each drawn exactly from the belief (``sample_layout``;
    drawing a set in pieces gives the rows one call would, on the same ``pool`` and stream)."""
    for k in range(lo, hi):
        sample_layout(pool, u, p_toss, n_rec, rng, cells[k], toss[k], rec[k])


# ----------------------------------------------------------------------------- engine hooks
@nb.njit(cache=True)
def _begin(M, T):
    M.seen[:] = M.root_seen
    M.st[:] = M.st0
    for i in range(M.u):  # the last particle's marks
        M.hat[M.hcell[i]] = -1
    sample_layout(M.pool, M.u, M.p_toss, M.n_rec, M.rng, M.hcell, M.htoss, M.hrec)
    for i in range(M.u):
        M.hat[M.hcell[i]] = i
    M.hfound[:] = False
    M.cur[0] = M.root_cell
    M.cur[1] = 0
    M.pidx[0] = -1
    return True


@nb.njit(cache=True)
def _terminal(M, T, v, d):
    left = False
    for k in range(M.n):
        if M.st[k] == 1:
            return False
        if M.st[k] == 0:
            left = True
    if not left or M.cur[1] >= M.u:
        return True
    return not _any_gain(M)  # only unseen objects left: a look must still see something


@nb.njit(cache=True)
def _init(M, T, v):
    set_candidates(T, v, M.acts, _candidates(M))


@nb.njit(cache=True)
def _candidates(M):
    """The macros listed at a node into ``M.acts`` (their count): the available jobs by distance,
    then the ``rmax`` looks with least seconds per wanted unseen cell."""
    m = 0
    D, row, acts, keys, p = M.D, M.row, M.acts, M.keys, M.cur[0]
    for k in range(M.n):
        if M.st[k] == 1:
            dd, _ = _reach(D, row, M.w, M.h, M.reach, M.s, M.hasD, p, M.scell[k])
            acts[m] = k
            keys[m] = dd
            m += 1
    nj = m
    if M.cur[1] < M.u:
        _gains(M, M.tacts)
        rep = M.rep
        for b in range(len(rep)):
            g = M.tacts[b]
            if g > 0:
                acts[m] = M.n + b
                keys[m] = (_pair(D, row, M.w, M.s, M.hasD, p, rep[b]) + M.s) / g
                m += 1
    # jobs by distance, then the rmax best looks by seconds per wanted cell
    sort_candidates(M.acts[:nj], M.keys[:nj], nj)
    sort_candidates(M.acts[nj:], M.keys[nj:], m - nj)
    return min(m, nj + M.rmax)


@nb.njit(cache=True)
def _expand(M, T, v, u):
    T.edge[u] = 0.0  # every second is sampled on the particle (esum)


@nb.njit(cache=True)
def _tour(M, p):
    """Seconds of a nearest-neighbour tour from ``p`` over the region cells that still see a
    wanted unseen cell on this particle (where the unseen area lies, not how much of it)."""
    m = 0
    _gains(M, M.tacts)
    for b in range(len(M.rep)):
        if M.tacts[b] > 0:
            M.tacts[m] = M.rep[b]
            m += 1
    total = 0.0
    D, row = M.D, M.row
    while m > 0:
        best = np.inf
        bj = 0
        for j in range(m):
            dd = _pair(D, row, M.w, M.s, M.hasD, p, M.tacts[j])
            if dd < best:
                best = dd
                bj = j
        total += best
        p = M.tacts[bj]
        M.tacts[bj] = M.tacts[m - 1]
        m -= 1
    return total


@nb.njit(cache=True)
def leaf_estimate(M):
    """Nearest-neighbour completion on the particle plus ``c_explore`` per unseen object, plus
    ``c_tour`` times the look tour (``_tour``) while some object is unseen."""
    p = M.cur[0]
    total = 0.0
    hidden = 0
    for i in range(M.u):
        if not M.hfound[i]:
            hidden += 1
    if hidden > 0 and M.c_tour > 0:
        total += M.c_tour * _tour(M, p)
    # mark every object left as "to do" in acts (known slots k, blocked ones too; hidden i as n + i)
    m = 0
    for k in range(M.n):
        if M.st[k] == 1 or M.st[k] == 3:
            M.acts[m] = k
            m += 1
    for i in range(M.u):
        if not M.hfound[i]:
            M.acts[m] = M.n + i
            m += 1
    D, row = M.D, M.row
    while m > 0:
        best = np.inf
        bj = 0
        be = p
        for j in range(m):
            a = M.acts[j]
            cell = M.scell[a] if a < M.n else M.hcell[a - M.n]
            dd, e = _reach(D, row, M.w, M.h, M.reach, M.s, M.hasD, p, cell)
            if dd < best:
                best = dd
                bj = j
                be = e
        a = M.acts[bj]
        total += best
        p = be
        toss = M.stoss[a] if a < M.n else M.htoss[a - M.n]
        if not toss:
            if a < M.n:
                c2, e2 = _place(M, a, p)
            else:
                c2, e2 = _reach(D, row, M.w, M.h, M.reach, M.s, M.hasD, p, M.rec_cell[M.hrec[a - M.n]])
            total += c2
            p = e2
        M.acts[bj] = M.acts[m - 1]
        m -= 1
    return total + M.c_explore * hidden


@nb.njit(cache=True)
def leaf_rollout(M):
    """The base policy on the particle: the nearest known job, else the look with least seconds
    per wanted cell, until nothing is left; what no look reveals is costed by ``leaf_estimate``."""
    total = 0.0
    while True:
        a = _base_macro(M)
        if a < 0:
            break
        total += _macro(M, a)
    return total + leaf_estimate(M)


@nb.njit(cache=True)
def _base_macro(M):
    """The base policy's macro on the particle: the nearest known job, else (while some object is
    unrevealed) the look with least seconds per wanted cell; -1 when neither is left."""
    k = _nearest_job(M)
    if k >= 0:
        return k
    if M.cur[1] >= M.u:
        return -1
    b = _first_min(_look_keys(M, True))
    return M.n + b if b >= 0 else -1


@nb.njit(cache=True)
def _cover_look(M):
    """Drive to the nearest cover viewpoint that still sees a wanted unseen cell on this particle
    (ties: the first listed); its travel seconds, -1 where none is left."""
    best = np.inf
    bv = -1
    D, row, p = M.D, M.row, M.cur[0]
    for v in M.cover:
        if _sees(M.soff, M.sdata, M.srow, M.want0, M.seen, M.has_sight, M.w, M.h, M.radius, v) > 0:
            dd = _pair(D, row, M.w, M.s, M.hasD, p, v)
            if dd < best:
                best = dd
                bv = v
    if bv < 0:
        return -1.0
    _walk(M, p, bv)
    M.cur[0] = bv
    return best


@nb.njit(cache=True)
def leaf_tour(M):
    """The tour-like base policy on the particle: the nearest known job, else (while some object is
    unrevealed) the nearest cover viewpoint still seeing a wanted unseen cell, until nothing is
    left; what no viewpoint reveals is costed by ``leaf_estimate``. Unlike the per-cell greedy look
    of ``leaf_rollout``, it sweeps the cover's viewpoints and so prices the corners a search leaves
    behind."""
    total = 0.0
    while True:
        k = _nearest_job(M)
        if k >= 0:
            total += _job(M, k)
            continue
        if M.cur[1] >= M.u:
            break
        c = _cover_look(M)
        if c < 0:
            break
        total += c
    return total + leaf_estimate(M)


@nb.njit(cache=True)
def _leaf_value(M):
    if M.tour_leaf:
        return leaf_tour(M)
    return leaf_rollout(M) if M.rollout else leaf_estimate(M)


@nb.njit(cache=True)
def _leaf(M, T, v, d):
    g = _leaf_value(M)
    if M.control and M.pidx[0] >= 0:  # the control variate: how much harder than the set's mean
        g -= M.pbase[M.pidx[0]]
    return g


leaf_model(BeliefMacros, begin=_begin, is_terminal=_terminal, init_node=_init, expand=_expand, step=_step,
           leaf_value=_leaf)


@nb.njit(cache=True)
def baselines(M, lo, hi):
    """Root estimates of particles ``lo..hi-1`` of the paired set into ``pbase`` (uncentred)."""
    for k in range(lo, hi):
        _begin(M, None)
        _load(M, k)
        M.pbase[k] = leaf_estimate(M)
    _begin(M, None)


@nb.njit(cache=True)
def root_estimate(M, n_particles):
    """Mean leaf estimate at the root over ``n_particles`` particles (the search's cost scale)."""
    s = 0.0
    for _ in range(n_particles):
        _begin(M, None)
        s += _leaf_value(M)
    return s / max(n_particles, 1)


# ----------------------------------------------------------------------------- the pomdp-py peer
@nb.njit(cache=True)
def load_state(M, k, cell, seen, st, found, n_found):
    """Make the scratch a search state of the ``pomdppy`` peer: particle ``k`` of the decision's
    set, the robot at ``cell``, the ``seen`` mask and job states ``st``, and ``found[:n_found]``
    the particle's objects revealed so far (their indices, in the order they became jobs)."""
    _load(M, k)
    M.hfound[:] = False
    for j in range(n_found):
        i = found[j]
        s = M.nk + j
        M.hfound[i] = True
        M.scell[s] = M.hcell[i]
        M.stoss[s] = M.htoss[i]
        M.srec[s] = M.hrec[i]
    M.seen[:] = seen
    M.st[:] = st
    M.cur[0] = cell
    M.cur[1] = n_found


@nb.njit(cache=True)
def macro_transition(M, k, cell, seen, st, found, n_found, a, out_seen, out_st, out_found):
    """One step of the peer's generative model: from the state (``load_state``'s arguments) apply
    macro ``a`` (-1: none) and write the next state to ``out_*``. Returns (travel seconds, robot
    cell, objects found, the base policy's macro there: -1 at the end, where nothing is left)."""
    load_state(M, k, cell, seen, st, found, n_found)
    cost = _macro(M, a) if a >= 0 else 0.0
    out_found[:n_found] = found[:n_found]
    for j in range(n_found, M.cur[1]):
        out_found[j] = M.hat[M.scell[M.nk + j]]
    out_seen[:] = M.seen
    out_st[:] = M.st
    base = -1 if _terminal(M, None, 0, 0) else _base_macro(M)
    return cost, M.cur[0], M.cur[1], base


@nb.njit(cache=True)
def macro_candidates(M, k, cell, seen, st, found, n_found, cands):
    """The candidate macros of a state of the peer (``_candidates``) into ``cands``; their count."""
    load_state(M, k, cell, seen, st, found, n_found)
    m = _candidates(M)
    cands[:m] = M.acts[:m]
    return m

__all__ = ["BeliefMacros", "leaf_estimate", "leaf_tour", "baselines", "root_estimate", "sample_rows", "load_state", "macro_transition", "macro_candidates"]
