"""The SPEC baseline's loop (section 6) in one jitted kernel, on partial searches.

Each decision runs a ``wavefront`` search from the robot one bucket (one cell of distance) at a
time and stops as soon as the nearest object is decided, instead of a full distance field:

- A settled cell that reaches an object on the floor updates that object's best reaching cell
  (seconds rounded to 1e-9, then smallest x, then y: the tie rule of ``paths.nearest_reach_cells``).
- After bucket ``B`` every unsettled cell is at least ``B + 1`` cells away, so its key is at least
  ``K = round((B + 1) * s_per_cell, 9)``. An object whose best key is below ``K`` is final, and is
  ahead of every object not yet final; those are tried in (key, index) order, the SPEC order.
- A place object is taken only if its receptacle can be reached once it is lifted: a second search
  from its reaching cell, under the floor with it lifted, stops once the receptacle's best reaching
  cell is decided the same way. That search is the leg to the receptacle when the object is taken.
  It is confined to the cone towards the receptacle (``wavefront.wave_bucket``), sized from the
  leg's length on the static floor, so it settles a band along the leg rather than a disc.

Both searches settle cells exactly as a full ``paths.dial`` field from the same source would
(``wavefront`` says why), so every decision, every reaching cell and every path is the one the
full-field baseline (one field per decision) picks.

After a place the robot stands on a receptacle's reaching cell, whose surroundings the earlier
decisions have cleared, so a fresh search from there settles a disc that grows with every
object done (on 1000x1000 with 1000 objects 126 floors' worth of cells in all). The last search
from each such cell is kept (``_resume``) and the next one from there resumes it at its last
checkpoint that no object lifted since can have changed: the objects lifted lie at the edge of
the old disc, so only the ring beyond is searched again (12 floors' worth). What is left of a
large plan's time is the legs to the receptacles (50 floors' worth there): the cone of a
diagonal leg is wide (Chebyshev distances), and no narrower region keeps ``dial``'s order.

Everything here is in ``wavefront.pad``'s padded coordinates (``W = w + 2``); only move codes and
object indices leave the kernel.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from tidyplan.model.actions import PICK0, PLACE
from numba.typed import List

from tidyplan.model.wavefront import (CK_FR, CK_HITS, CK_LAST, CK_N0, CK_N1, DONE, LAST, NT, PRUNED, SQRT2,
                                     append_path_moves, make_wave, pad_cell, wave_add_source, wave_bucket,
                                     wave_checkpoint, wave_restore, wave_start)

#: ``baseline_kernel`` status: every object done / no object can be reached.
OK, STUCK = 0, 1


@nb.njit(cache=True)
def _add_near(near, W, w, h, reach, c, delta):
    """Add ``delta`` to ``near`` on every grid cell within Chebyshev ``reach`` of padded cell ``c``."""
    x0 = c % W
    y0 = c // W
    for y in range(max(1, y0 - reach), min(h, y0 + reach) + 1):
        for x in range(max(1, x0 - reach), min(w, x0 + reach) + 1):
            near[y * W + x] += delta


@nb.njit(cache=True)
def _before(key, x, y, bkey, bx, by):
    """SPEC section 6's order of reaching cells: less rounded time, then smaller x, then smaller y."""
    return key < bkey or (key == bkey and (x < bx or (x == bx and y < by)))


@nb.njit(cache=True)
def _final_below(st, s):
    """The rounded time below which a search's findings are final: every cell not settled yet is
    at least ``st[LAST] + 1`` cells away (everything is final once the search is done)."""
    return np.inf if st[DONE] != 0 else np.round((st[LAST] + 1) * s, 9)


@nb.njit(cache=True)
def _push(actions, na, code):
    """Append ``code`` to ``actions[:na]`` (doubling the array when full); returns (actions, na + 1)."""
    if na >= len(actions):
        a2 = np.empty(2 * len(actions), dtype=actions.dtype)
        a2[:na] = actions[:na]
        actions = a2
    actions[na] = code
    return actions, na + 1


@nb.njit(cache=True)
def _static_lengths(static, W, w, h, reach, rcell, dist, parent, touched, buckets, hits, st, out):
    """Fill ``out`` with the travel distance from every cell to the nearest cell reaching the item
    on ``rcell`` on the static floor (``static``: no object blocks), a lower bound of every leg
    to it; uses (and leaves to ``wave_start`` to clear) the wave given. Returns its lists."""
    x0 = rcell % W
    y0 = rcell // W
    first = True
    for y in range(max(1, y0 - reach), min(h, y0 + reach) + 1):
        for x in range(max(1, x0 - reach), min(w, x0 + reach) + 1):
            c = y * W + x
            if not static[c]:
                continue
            if first:
                wave_start(dist, parent, touched, buckets, st, c)
                first = False
            else:
                touched, buckets = wave_add_source(dist, parent, touched, buckets, st, c)
    out[:] = np.inf
    if first:
        return touched, buckets, hits
    none = np.zeros(len(static), dtype=np.uint8)
    while st[DONE] == 0:
        _, touched, buckets, hits = wave_bucket(static, W, dist, parent, touched, buckets, hits, st, none, -1, 0)
    for i in range(st[NT]):
        c = touched[i]
        out[c] = dist[c]
    return touched, buckets, hits


@nb.njit(cache=True)
def _receptacle_leg(free, W, w, h, reach, s, rcell, source, lower, dist, parent, touched, buckets, hits, st, ports):
    """Search from ``source`` until the best cell reaching the item on ``rcell`` is decided (least
    rounded seconds, then smallest x, then y). Returns (that cell or -1 when none can be reached,
    touched, buckets, hits: the wave's lists, maybe grown); the wave then holds the path to it.

    The search is confined to ``wavefront``'s cone towards ``rcell`` with room for the reaching
    cells up to bucket ``bmax``: it decides exactly as the whole search would at any bucket up to
    ``bmax``. ``bmax`` starts 2 above a lower bound of the leg (``lower``: its length on the
    static floor, or the octile distance) and doubles its slack until the leg is decided within
    it, or until nothing was left out (then the search was the whole one)."""
    _add_near(ports, W, w, h, reach, rcell, 1)
    dx = abs(source % W - rcell % W)
    dy = abs(source // W - rcell // W)
    base = np.int64(max(dx, dy) + (SQRT2 - 1.0) * min(dx, dy)) - reach
    if np.isfinite(lower):
        base = max(base, np.int64(lower))
    slack = 2
    while True:
        bmax = base + slack
        wave_start(dist, parent, touched, buckets, st, source)
        best = -1
        bkey = np.inf
        bx = 0
        by = 0
        while True:
            nh, touched, buckets, hits = wave_bucket(free, W, dist, parent, touched, buckets, hits, st, ports,
                                                     rcell, bmax + reach + 1)
            for i in range(nh):
                c = np.int64(hits[i])
                if not free[c]:
                    continue
                key = np.round(dist[c] * s, 9)
                if _before(key, c % W, c // W, bkey, bx, by):
                    best = c
                    bkey = key
                    bx = c % W
                    by = c // W
            if st[LAST] > bmax or (st[DONE] != 0 and st[PRUNED] > 0):
                break  # not decided within the cone: widen it
            if st[DONE] != 0 or bkey < _final_below(st, s):
                _add_near(ports, W, w, h, reach, rcell, -1)
                return best, touched, buckets, hits
        slack *= 2


#: A kept search checkpoints after every ``CK_EVERY`` buckets (and where it stops): a resumed
#: search redoes at most this many buckets more than it must.
CK_EVERY = 8
#: Columns of a kept search's bookkeeping: checkpoints, frontier log and hit log lengths, how many
#: objects had been lifted when it last stopped, its source cell, when it was last used.
_NCK, _NFR, _NHIT, _LIFTED, _SRC, _USED = range(6)


@nb.njit(cache=True)
def _scan_hits(hits, nh, free, dist, W, w, h, reach, s, obj_at, on_floor, seen, seen_list, n_seen, pending, n_pend,
               bkey, bx, by, bc):
    """Update the best reaching cell of every object on the floor within reach of the settled
    cells ``hits[:nh]``; objects seen for the first time join ``pending``. Returns (n_seen, n_pend)."""
    for i in range(nh):
        c = np.int64(hits[i])
        if not free[c]:
            continue
        key = np.round(dist[c] * s, 9)
        x = c % W
        y = c // W
        for oy in range(max(1, y - reach), min(h, y + reach) + 1):
            for ox in range(max(1, x - reach), min(w, x + reach) + 1):
                j = obj_at[oy * W + ox]
                if j < 0 or not on_floor[j]:
                    continue
                if not seen[j]:
                    seen[j] = True
                    seen_list[n_seen] = j
                    n_seen += 1
                    pending[n_pend] = j
                    n_pend += 1
                elif not _before(key, x, y, bkey[j], bx[j], by[j]):
                    continue
                bkey[j] = key
                bx[j] = x
                by[j] = y
                bc[j] = c
    return n_seen, n_pend


@nb.njit(cache=True)
def _resume(dist, parent, touched, st, ck, mt, order, no, ocell, W):
    """Whether the kept search (``dist`` ... ``st`` as it stopped, checkpoints ``ck``, bookkeeping
    ``mt``) can resume at one of its checkpoints on today's floor; if so ``mt`` is cut back to the
    latest usable one (the caller restores it).

    The floor differs from the kept search's only by the objects lifted since (``order[mt[_LIFTED]:no]``):
    their cells are open now. A cell's move is relaxed differently only if the cell lies next to an
    opened one (the move's target or a corner it cuts is that cell), so a search from scratch does
    everything the kept one did up to the first bucket ``B0`` where it settles such a cell; the
    kept search settled it in the same bucket (the two agree until then). Every checkpoint after
    a bucket below ``B0`` is a state of the search from scratch."""
    nck = mt[_NCK]
    if nck == 0:
        return False
    b0 = st[LAST] + 1
    for i in range(mt[_LIFTED], no):
        o = ocell[order[i]]
        for dy in range(-1, 2):
            for dx in range(-1, 2):
                d = dist[o + dy * W + dx]
                if d < np.inf:
                    b0 = min(b0, np.int64(d))
    i = nck - 1
    while i >= 0 and ck[i, CK_LAST] > b0 - 1:
        i -= 1
    if i < 0:
        return False
    mt[_NCK] = i + 1
    mt[_NFR] = ck[i, CK_FR] + ck[i, CK_N0] + ck[i, CK_N1]
    mt[_NHIT] = ck[i, CK_HITS]
    return True


@nb.njit(cache=True)
def _keep_checkpoint(dist, parent, buckets, st, ck_l, frc_l, frd_l, frp_l, meta, k):
    """Append a checkpoint of kept search ``k`` (``wavefront.wave_checkpoint``) to its logs."""
    ck, nck, frc, frd, frp, nfr = wave_checkpoint(dist, parent, buckets, st, ck_l[k], meta[k, _NCK], frc_l[k],
                                                  frd_l[k], frp_l[k], meta[k, _NFR], meta[k, _NHIT])
    ck_l[k] = ck
    frc_l[k] = frc
    frd_l[k] = frd
    frp_l[k] = frp
    meta[k, _NCK] = nck
    meta[k, _NFR] = nfr



@nb.njit(cache=True)
def baseline_kernel(free_grid, static, w, h, reach, s, obj_cell, obj_toss, obj_rec, rec_cell, on_floor, cell,
                    n_lower, n_keep):
    """The baseline from ``cell`` with the objects of ``on_floor`` left and the gripper empty;
    ``free_grid`` is the padded enterable mask under ``on_floor`` and ``static`` the one with no
    object (``wavefront.pad``), cells are grid indices. ``free_grid`` and ``on_floor`` are updated
    as it goes. The static lengths to at most ``n_lower`` receptacles are kept at a time (4 bytes
    a cell each; the least recently used is dropped).

    The robot's search from a receptacle's reaching cell (after a place) is kept for the next
    search from there, in ``n_keep`` slots (the least recently used is dropped), which resumes it
    at its last checkpoint that the objects lifted since cannot have changed (``_resume``).

    Returns (actions, n_actions, order, n_order, status, n_resumed): status ``STUCK`` when no
    object left can be reached (the actions so far are then incomplete); ``n_resumed`` counts the
    searches that resumed a kept one."""
    W = w + 2
    free = free_grid
    C = len(free)
    n = len(obj_cell)
    ocell = np.empty(n, dtype=np.int64)
    obj_at = np.full(C, -1, dtype=np.int32)
    for i in range(n):
        ocell[i] = pad_cell(obj_cell[i], w)
        obj_at[ocell[i]] = i
    rcell = np.empty(len(rec_cell), dtype=np.int64)
    for i in range(len(rec_cell)):
        rcell[i] = pad_cell(rec_cell[i], w)
    abuckets = np.empty((3, min(C, 4096)), dtype=np.int32)  # the robot's searches' queue and hits
    ahits = np.empty(min(C, 4096), dtype=np.int32)
    bdist, bparent, btouched, bbuckets, bhits, bst = make_wave(C)  # to a receptacle
    m = len(rec_cell)
    n_lower = max(1, min(m, n_lower))
    lower = np.empty((n_lower, C), dtype=np.float32)  # static lengths to a receptacle, by slot
    slot_of = np.full(m, -1, dtype=np.int64)
    rec_in = np.full(n_lower, -1, dtype=np.int64)
    used_at = np.zeros(n_lower, dtype=np.int64)
    near = np.zeros(C, dtype=np.uint16)  # on-floor objects within reach of each cell
    ports = np.zeros(C, dtype=np.uint8)  # the cells reaching the receptacle searched for
    n_left = 0
    for i in range(n):
        if on_floor[i]:
            n_left += 1
            _add_near(near, W, w, h, reach, ocell[i], 1)
    bkey = np.full(n, np.inf)
    bx = np.zeros(n, dtype=np.int64)
    by = np.zeros(n, dtype=np.int64)
    bc = np.full(n, -1, dtype=np.int64)
    seen = np.zeros(n, dtype=np.bool_)
    seen_list = np.empty(n, dtype=np.int64)
    pending = np.empty(n, dtype=np.int64)
    ready = np.empty(n, dtype=np.int64)
    actions = np.empty(1024, dtype=np.int64)
    na = 0
    order = np.empty(n_left, dtype=np.int64)
    no = 0
    cur = pad_cell(cell, w)
    # the robot's searches: slot k < n_keep keeps the last search from one cell (a receptacle's
    # reaching cell, where the robot is after a place) with its checkpoints; slot n_keep is scratch
    K = n_keep
    # (a slot's 16 bytes a cell are allocated when it is first used)
    sdist = List()
    sparent = List()
    stouched = List()
    for k in range(K + 1):
        sdist.append(np.full(1, np.inf))
        sparent.append(np.full(1, -2, dtype=np.int32))
        stouched.append(np.empty(1, dtype=np.int32))
    sdist[K] = np.full(C, np.inf)
    sparent[K] = np.full(C, -2, dtype=np.int32)
    stouched[K] = np.empty(C, dtype=np.int32)
    sst = np.zeros((K + 1, 8), dtype=np.int64)
    ck_l = List()
    frc_l = List()
    frd_l = List()
    frp_l = List()
    hit_l = List()
    for k in range(K + 1):  # (one more than used: the lists' type)
        ck_l.append(np.empty((16, 8), dtype=np.int64))
        frc_l.append(np.empty(1024, dtype=np.int32))
        frd_l.append(np.empty(1024, dtype=np.float64))
        frp_l.append(np.empty(1024, dtype=np.int32))
        hit_l.append(np.empty(1024, dtype=np.int32))
    meta = np.zeros((K, 6), dtype=np.int64)  # _NCK, _NFR, _NHIT, _LIFTED, _SRC, _USED
    meta[:, _SRC] = -1
    n_resumed = 0
    keep = False  # whether the robot stands where a kept search may start (after a place)
    while n_left > 0:
        k = K
        resumed = False
        if keep:
            k = -1
            for q in range(K):
                if meta[q, _SRC] == cur:
                    k = q
            if k < 0:
                k = np.argmin(meta[:, _USED])
                meta[k, _SRC] = cur
                if len(sdist[k]) < C:
                    sdist[k] = np.full(C, np.inf)
                    sparent[k] = np.full(C, -2, dtype=np.int32)
                    stouched[k] = np.empty(C, dtype=np.int32)
            else:
                resumed = _resume(sdist[k], sparent[k], stouched[k], sst[k], ck_l[k], meta[k], order, no, ocell, W)
            meta[k, _USED] = no + 1
        adist = sdist[k]
        aparent = sparent[k]
        atouched = stouched[k]
        ast = sst[k]
        if resumed:
            n_resumed += 1
            abuckets = wave_restore(adist, aparent, atouched, abuckets, ast, ck_l[k], meta[k, _NCK] - 1, frc_l[k],
                                    frd_l[k], frp_l[k])
        else:
            wave_start(adist, aparent, atouched, abuckets, ast, cur)
            if k < K:
                meta[k, _NCK] = 0
                meta[k, _NHIT] = 0
                meta[k, _NFR] = 0
        n_seen = 0
        n_pend = 0
        chosen = -1
        rec_end = -1
        while chosen < 0:
            if resumed:  # the hits up to the checkpoint, as if found again
                hl = hit_l[k]
                n_seen, n_pend = _scan_hits(hl, meta[k, _NHIT], free, adist, W, w, h, reach, s, obj_at, on_floor, seen,
                                            seen_list, n_seen, pending, n_pend, bkey, bx, by, bc)
                resumed = False
            else:
                nh, atouched, abuckets, ahits = wave_bucket(free, W, adist, aparent, atouched, abuckets, ahits, ast, near)
                n_seen, n_pend = _scan_hits(ahits, nh, free, adist, W, w, h, reach, s, obj_at, on_floor, seen,
                                            seen_list, n_seen, pending, n_pend, bkey, bx, by, bc)
                if k < K:
                    hl = hit_l[k]
                    nhit = meta[k, _NHIT]
                    if nhit + nh > len(hl):
                        h2 = np.empty(max(2 * len(hl), nhit + nh), dtype=np.int32)
                        h2[:nhit] = hl[:nhit]
                        hl = h2
                        hit_l[k] = hl
                    hl[nhit:nhit + nh] = ahits[:nh]
                    meta[k, _NHIT] = nhit + nh
                    if ast[LAST] % CK_EVERY == CK_EVERY - 1 or ast[DONE] != 0:
                        _keep_checkpoint(adist, aparent, abuckets, ast, ck_l, frc_l, frd_l, frp_l, meta, k)
            done = ast[DONE] != 0
            limit = _final_below(ast, s)
            # the objects now final, in (key, index) order; the rest wait for the next bucket
            n_ready = 0
            kept = 0
            for i in range(n_pend):
                j = pending[i]
                if bkey[j] < limit:
                    ready[n_ready] = j
                    n_ready += 1
                else:
                    pending[kept] = j
                    kept += 1
            n_pend = kept
            if n_ready > 0:
                rj = np.sort(ready[:n_ready])
                for r in np.argsort(bkey[rj], kind="mergesort"):
                    j = rj[r]
                    if obj_toss[j]:
                        chosen = j
                        break
                    oc = ocell[j]
                    rk = obj_rec[j]
                    if slot_of[rk] < 0:
                        sl = np.argmin(used_at)
                        if rec_in[sl] >= 0:
                            slot_of[rec_in[sl]] = -1
                        rec_in[sl] = rk
                        slot_of[rk] = sl
                        btouched, bbuckets, bhits = _static_lengths(static, W, w, h, reach, rcell[rk], bdist, bparent,
                                                                    btouched, bbuckets, bhits, bst, lower[sl])
                    used_at[slot_of[rk]] = no + 1
                    free[oc] = True  # lifted, for the search to its receptacle
                    rec_end, btouched, bbuckets, bhits = _receptacle_leg(
                        free, W, w, h, reach, s, rcell[rk], bc[j], lower[slot_of[rk], bc[j]], bdist, bparent,
                        btouched, bbuckets, bhits, bst, ports)
                    if rec_end >= 0:
                        chosen = j
                        break
                    free[oc] = False  # its receptacle is out of reach even once it is lifted: later
            if chosen < 0 and done:
                return actions, na, order, no, STUCK, n_resumed
        if k < K:
            if meta[k, _NCK] == 0 or ck_l[k][meta[k, _NCK] - 1, CK_LAST] != ast[LAST]:
                _keep_checkpoint(adist, aparent, abuckets, ast, ck_l, frc_l, frd_l, frp_l, meta, k)
            meta[k, _LIFTED] = no
        for i in range(n_seen):
            seen[seen_list[i]] = False
            bkey[seen_list[i]] = np.inf
        actions, na = append_path_moves(aparent, W, bc[chosen], actions, na)
        actions, na = _push(actions, na, PICK0 + chosen)
        order[no] = chosen
        no += 1
        on_floor[chosen] = False
        n_left -= 1
        oc = ocell[chosen]
        free[oc] = True
        _add_near(near, W, w, h, reach, oc, -1)
        cur = bc[chosen]
        if not obj_toss[chosen]:
            actions, na = append_path_moves(bparent, W, rec_end, actions, na)
            actions, na = _push(actions, na, PLACE)
            cur = rec_end
        keep = K > 0 and not obj_toss[chosen]
    return actions, na, order, no, OK, n_resumed
