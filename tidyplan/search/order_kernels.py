"""Jitted kernels of the exact order evaluation: chained, early-stopping multi-source Dijkstra legs.

A *leg* drives from a set of source cells (the robot may stand on any of them, each with its own
arrival cost) to the *ports* of a target item: the enterable cells within ``reach`` of it. Its
result is the arrival cost at every port, so the next leg starts from all of them at once and the
approach cells of an order are chosen jointly, not greedily.

Why not ``tidyplan.model.paths.dijkstra`` for every leg: it settles the whole grid and allocates its
workspace per call. A leg only needs the costs at the target's ports, which are final as soon as
they are settled, so ``leg`` runs the same kernel (``paths.dial``) stopped there, on a reused
workspace of which it resets only the cells it touched. On a 200x200 floor a
whole order of 150 jobs evaluates in a few tens of milliseconds instead of about a second. The
exact evaluation (``chain``) drives its legs with ``leg_astar`` (A* towards the one target item,
same results, far fewer cells on large floors: ``paths.dial`` in its A* mode); the static model
and the DP keep ``leg``, whose fields serve many targets at once. On large floors its A* bound
also takes landmark fields (``landmarks``: static distances from the receptacles' ports and a
few far cells), which know the walls the octile bound ignores. Tests check these kernels
against a chain of ``tidyplan.model.paths.dijkstra`` legs (``evaluate.reference_cost``).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from tidyplan.model.paths import DX, DY, MOVE_LEN, dial, flood, make_work, octile, reset  # noqa: F401 (flood: re-exported)

#: Cells beyond a target's ports that ``leg_box`` searches around it (its box has half-side reach + this).
BOX_MARGIN = 2
#: Relative tolerance of ``leg_box``'s test that its attained costs meet its lower bounds (floating
#: sums of 1 and sqrt 2 in another order differ by far less; true differences by far more).
BOX_TOL = 1e-9


@nb.njit(cache=True)
def ports_of(free, comp, w, h, reach, t, out):
    """Write the enterable cells reaching item cell ``t`` (and in the start's static component) to
    ``out``, ascending; return how many."""
    tx = t % w
    ty = t // w
    k = 0
    for y in range(max(0, ty - reach), min(h - 1, ty + reach) + 1):
        for x in range(max(0, tx - reach), min(w - 1, tx + reach) + 1):
            c = y * w + x
            if free[c] and comp[c]:
                out[k] = c
                k += 1
    return k


@nb.njit(cache=True)
def leg(free, w, h, src_c, src_v, n_src, ports, n_ports, out_v, dist, settled, is_port, parent, lastb, touched,
        buckets):
    """Multi-source Dijkstra from ``src_c[:n_src]`` (initial costs ``src_v``, any order) under mask
    ``free``, stopped once every port is settled (all of them when ``n_ports`` is 0): the project's
    one Dijkstra kernel (``tidyplan.model.paths.dial``) on a reused workspace (``make_work``).
    Writes the port costs (cells, inf if unreached) to ``out_v[:n_ports]`` and returns the number of
    touched cells; ``touched[:k]`` lists them and ``parent`` holds their predecessors (-1 at a
    source) until ``reset`` is called."""
    # sources in ascending cost (stable); each is injected when its bucket comes up
    sc = src_c[:n_src].copy()
    sv = src_v[:n_src].copy()
    for i in range(1, n_src):
        j = i
        while j > 0 and sv[j] < sv[j - 1]:
            sv[j], sv[j - 1] = sv[j - 1], sv[j]
            sc[j], sc[j - 1] = sc[j - 1], sc[j]
            j -= 1
    ns = n_src
    while ns > 0 and sv[ns - 1] == np.inf:
        ns -= 1
    return dial(free, w, h, sc, sv, ns, ports, n_ports, out_v, dist, settled, is_port, parent, lastb, touched,
                buckets)


@nb.njit(cache=True)
def leg_astar(free, w, h, src_c, src_v, n_src, ports, n_ports, tcell, out_v, dist, settled, is_port, parent,
              touched, first=False, lm=None):
    """``leg`` towards one item (cell ``tcell``, ports ``ports[:n_ports]``, n_ports > 0), as A*.

    The heuristic ``max(0, octile(x, tcell) - r)``, r the largest octile distance from the item to
    one of its ports, is consistent (octile distance is a lower bound of every 8-connected path and
    changes by at most one move's length per move), so every settled cell has its exact distance
    and the port costs equal ``leg``'s; only far fewer cells are touched on open floors (a leg
    across a 1000x1000 floor settles a band along its path, not a disc). Same outputs and
    workspace protocol as ``leg`` (``reset`` afterwards; ``lastb`` and buckets are not used): the
    A* mode of the same kernel, ``paths.dial``.

    Ties of f = g + h are broken towards the target (key ``g + h (1 + paths.TIE)``): on an open grid
    every cell of a whole parallelogram lies on some octile-shortest path, and without the
    tie-break A* would settle all of them. The tilt is below any true difference of f (sums of 1
    and sqrt 2 along paths of up to 10^4 cells differ by more than 2e-5), so the order by f, and
    with it exactness, is kept.

    With ``lm`` (landmark fields, ``landmarks.landmark_fields``; ``chain`` always passes them, with
    no column on small floors, where the bound stays the octile one) the bound is
    ``paths.port_bound`` instead: the least octile distance
    to a port not settled yet, or the landmark bound where larger; each settled port is dropped
    from it (the queue is re-keyed), so the search aims at the ports still open.

    With ``first`` the leg stops at the first port settled (only it gets a finite cost): the
    cheapest way to *some* port, not the costs at all of them, for a quick plan (``chain``'s
    ``quick``) that is valid but chooses approach cells greedily. Settling every port is what
    costs on open floors: the far ports lie behind the item, and every cell of the octile
    parallelogram towards it is cheaper.
    """
    return dial(free, w, h, src_c, src_v, n_src, ports, n_ports, out_v, dist, settled, is_port, parent,
                np.empty(0, dtype=np.int64), touched, np.empty((0, 0), dtype=np.int32), tcell, first, lm)


#: Octile-shortest walks ``leg_box`` tries per rim cell (``walk``'s modes).
SHAPES = 3


@nb.njit(cache=True)
def walk(free, w, a, b, mode, out):
    """A greedy octile-shortest walk from cell ``a`` to cell ``b``: every step is one of the two
    moves that keep it octile-shortest (the diagonal and the straight one towards ``b``), the
    preferred one where it is legal under ``free`` (no corner cutting), else the other (a
    single object in the way costs no detour). ``mode`` 0 prefers straight moves, 1 diagonal
    ones, 2 the one that keeps the walk nearest the straight line. Returns the number of cells
    written to ``out`` (those after ``a``, ``b`` last), or -1 where both moves are blocked."""
    x = a % w
    y = a // w
    bx = b % w
    by = b // w
    sx = 1 if bx > x else (-1 if bx < x else 0)
    sy = 1 if by > y else (-1 if by < y else 0)
    dx = abs(bx - x)
    dy = abs(by - y)
    nd = min(dx, dy)
    ns = max(dx, dy) - nd
    tx = sx if dx > dy else 0
    ty = sy if dy > dx else 0
    rd = nd
    rs = ns
    n = 0
    while rd + rs > 0:
        if rd == 0:
            pref_diag = False
        elif rs == 0:
            pref_diag = True
        elif mode == 0:
            pref_diag = False
        elif mode == 1:
            pref_diag = True
        else:
            pref_diag = rd * ns >= rs * nd
        moved = False
        for attempt in range(2):
            diag = pref_diag if attempt == 0 else not pref_diag
            if (diag and rd == 0) or (not diag and rs == 0):
                continue
            mx = sx if diag else tx
            my = sy if diag else ty
            c = (y + my) * w + x + mx
            if not free[c]:
                continue
            if diag and (not free[y * w + x + mx] or not free[(y + my) * w + x]):
                continue
            x += mx
            y += my
            out[n] = c
            n += 1
            if diag:
                rd -= 1
            else:
                rs -= 1
            moved = True
            break
        if not moved:
            return -1
    return n


@nb.njit(cache=True)
def _box_dijkstra(free, w, x0, y0, bw, bh, val, par, track, done):
    """Dijkstra inside the box of ``bw`` x ``bh`` cells at (x0, y0) from the costs ``val`` (box
    indexed, inf where not a seed), in place; with ``track`` each reached cell's parent (a grid cell)
    goes to ``par``. A box is a few dozen cells: a linear scan beats a heap."""
    S = bw * bh
    for i in range(S):
        done[i] = False
    while True:
        bi = -1
        bv = np.inf
        for i in range(S):
            if not done[i] and val[i] < bv:
                bv = val[i]
                bi = i
        if bi < 0:
            break
        done[bi] = True
        bx = bi % bw
        by = bi // bw
        c = (y0 + by) * w + x0 + bx
        for d in range(8):
            dx = DX[d]
            dy = DY[d]
            nx = bx + dx
            ny = by + dy
            if nx < 0 or ny < 0 or nx >= bw or ny >= bh:
                continue
            j = ny * bw + nx
            if done[j]:
                continue
            t = c + dy * w + dx
            if not free[t]:
                continue
            if dx != 0 and dy != 0:
                if not free[c + dx] or not free[c + dy * w]:
                    continue
            nd = bv + MOVE_LEN[d]
            if nd < val[j]:
                val[j] = nd
                if track:
                    par[j] = c


@nb.njit(cache=True)
def leg_box(free, w, h, reach, src_c, src_v, n_src, ports, n_ports, tcell, out_v, dist, parent, touched, first,
            lo_v, up_v, up_p, done, wbuf, record, walks, nw):
    """``leg`` towards one item decided without a search where it can be: (touched cells, work), or
    (-1, work) when undecided (the caller then runs ``leg_astar``).

    Every path into the box around the item (half-side reach + ``BOX_MARGIN``) enters it through a
    cell of its rim. A rim cell's cost is at least the least source cost plus octile distance (a
    lower bound), and exactly that where an octile-shortest ``walk`` from a source attaining it is
    legal. Two Dijkstras inside the box, one seeded with the bounds
    and one with the attained costs (sources inside the box seed both), bound every port's cost
    from below and from above by a real path; where they meet at every port (with ``first``: at the
    cheapest port) the attained costs are the exact ones. Sparse clutter on a large open floor
    leaves most legs decided this way, for a few hundred cell reads instead of an A* band.
    Recorded like ``leg_astar`` (``touched``, ``dist``, ``parent``; ``reset`` afterwards); with
    ``record`` the walk of each rim seed a port's path starts from is appended to ``walks`` at
    ``nw`` as [source, length, cells] and the seed's parent is ``-3 - offset`` (``backtrack`` walks
    it back). Returns (touched or -1, work, walks, nw)."""
    R = reach + BOX_MARGIN
    tx = tcell % w
    ty = tcell // w
    x0 = max(0, tx - R)
    x1 = min(w - 1, tx + R)
    y0 = max(0, ty - R)
    y1 = min(h - 1, ty + R)
    bw = x1 - x0 + 1
    bh = y1 - y0 + 1
    S = bw * bh
    for i in range(S):
        lo_v[i] = np.inf
        up_v[i] = np.inf
        up_p[i] = -2
    for k in range(n_src):
        c = src_c[k]
        x = c % w
        y = c // w
        if x0 <= x <= x1 and y0 <= y <= y1:
            i = (y - y0) * bw + (x - x0)
            if src_v[k] < up_v[i]:
                lo_v[i] = src_v[k]
                up_v[i] = src_v[k]
                up_p[i] = -1
    work = 0
    for y in range(y0, y1 + 1):
        for x in range(x0, x1 + 1):
            if not (x == x0 or x == x1 or y == y0 or y == y1):
                continue
            c = y * w + x
            if not free[c]:
                continue
            i = (y - y0) * bw + (x - x0)
            best = np.inf
            for k in range(n_src):
                v = src_v[k] + octile(w, src_c[k], c)
                if v < best:
                    best = v
            if best < lo_v[i]:
                lo_v[i] = best
            if up_p[i] == -1:
                continue
            tol = BOX_TOL * (1.0 + best)
            for k in range(n_src):
                v = src_v[k] + octile(w, src_c[k], c)
                if v > best + tol:
                    continue
                for mode in range(SHAPES):
                    work += 1 + np.int64(v - src_v[k]) // 8
                    if walk(free, w, src_c[k], c, mode, wbuf) >= 0:
                        up_v[i] = v
                        up_p[i] = -3 - (SHAPES * src_c[k] + mode)
                        break
                if up_p[i] != -2:
                    break
    _box_dijkstra(free, w, x0, y0, bw, bh, lo_v, up_p, False, done)
    _box_dijkstra(free, w, x0, y0, bw, bh, up_v, up_p, True, done)
    work += 2 * S
    ok = True
    lo_min = np.inf
    up_min = np.inf
    for i in range(n_ports):
        p = ports[i]
        j = (p // w - y0) * bw + (p % w - x0)
        u = up_v[j]
        lo = lo_v[j]
        out_v[i] = u
        lo_min = min(lo_min, lo)
        up_min = min(up_min, u)
        if u > lo + BOX_TOL * (1.0 + lo):
            ok = False
    if first:
        ok = up_min <= lo_min + BOX_TOL * (1.0 + lo_min) and up_min < np.inf
    if not ok:
        return -1, work, walks, nw
    if record:  # the walks of the rim seeds that some port's path starts with: [source, length, cells]
        for i in range(S):
            done[i] = False  # now: the seed's walk is stored
        for i in range(n_ports):
            p = ports[i]
            j = (p // w - y0) * bw + (p % w - x0)
            if up_v[j] == np.inf:
                continue
            while up_p[j] >= 0:
                q = up_p[j]
                j = (q // w - y0) * bw + (q % w - x0)
            if up_p[j] <= -3 and not done[j]:
                code = -3 - up_p[j]
                src = code // SHAPES
                if nw + 2 + len(wbuf) > len(walks):
                    walks = _grown(walks, nw + 2 + len(wbuf))
                walks[nw] = src
                nk = walk(free, w, src, (y0 + j // bw) * w + x0 + j % bw, code % SHAPES, walks[nw + 2:])
                walks[nw + 1] = nk
                up_p[j] = -3 - nw
                done[j] = True
                nw += 2 + nk
    nt = 0
    for j in range(S):
        if up_v[j] < np.inf:
            c = (y0 + j // bw) * w + x0 + j % bw
            dist[c] = up_v[j]
            parent[c] = up_p[j]
            touched[nt] = c
            nt += 1
    return nt, work, walks, nw


@nb.njit(cache=True)
def _record(rec_c, rec_p, nrec, touched, parent, nt):
    """Append a leg's touched cells and their parents to the record buffers (grown as needed)."""
    if nrec + nt > len(rec_c):
        nc = max(2 * len(rec_c), nrec + nt)
        a = np.empty(nc, dtype=np.int64)
        a[:nrec] = rec_c[:nrec]
        b = np.empty(nc, dtype=np.int64)
        b[:nrec] = rec_p[:nrec]
        rec_c, rec_p = a, b
    for i in range(nt):
        c = touched[i]
        rec_c[nrec] = c
        rec_p[nrec] = parent[c]
        nrec += 1
    return rec_c, rec_p, nrec


@nb.njit(cache=True)
def chain(static_free, comp, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach,
          on_floor, start, carried, order, record, repair, quick=False, max_work=0, src0_c=None, src0_v=None,
          tr_c=None, tr_v=None, tr_n=None, lm=None):
    """Exact cost (cells of travel) of doing the jobs of ``order`` in turn from robot cell ``start``
    with objects ``on_floor`` blocking (and object ``carried`` in the gripper, placed first).

    Returns (cost, order, rec_cells, rec_parent, leg_off, leg_ports, leg_vals, port_off, walks, work)
    (``walks``: ``leg_box``'s recorded walks, for ``backtrack``). Each leg is decided by ``leg_box``
    where it can be, by ``leg_astar`` elsewhere (the same costs either way). Cost is
    inf when the order cannot be done. With ``repair``, a job that cannot be done when its turn
    comes is postponed: the first later job that can be done takes its place (the returned order
    is the one evaluated; with ``record`` too, the failed attempts' records are dropped). With ``record`` the touched cells of each leg and their parents are kept
    (leg ``k`` at ``leg_off[k]:leg_off[k+1]``), with each leg's ports and costs, so the caller can
    backtrack the plan; otherwise those arrays are empty. With ``quick`` every leg ends at the
    first port it settles (``leg_astar``'s ``first``): a valid plan for the order, fast on any
    floor, but not the cheapest one (its cost is an upper bound of the exact one).

    ``lm``: the A* legs' landmark fields (``leg_astar``), float64[C, L] with L = 0 for none.

    ``work`` (the last value returned) counts the cells the legs touched: the caller's measure of
    speed. With ``max_work`` > 0 the evaluation gives up once that many cells were touched and
    returns cost -1 (a budget's way to bound a call it cannot interrupt).

    Resuming (``OrderEvaluator.cost`` reuses the prefix an order shares with the last one): given
    ``src0_c``/``src0_v`` the first leg starts from those cells and costs instead of ``start``;
    given ``tr_c``/``tr_v``/``tr_n`` (rows for positions 0..len(order)) the sources before each job
    are written there (row ``k``: the robot's possible cells and costs before job ``k``, the last
    row after the last job).
    """
    C = w * h
    order = order.copy()
    free = static_free.copy()
    for i in range(len(obj_cell)):
        if on_floor[i]:
            free[obj_cell[i]] = False
    dist, settled, is_port, parent, lastb, touched, buckets = make_work(C)
    maxp = (2 * reach + 1) * (2 * reach + 1)
    src_c = np.empty(maxp + 1, dtype=np.int64)
    src_v = np.empty(maxp + 1, dtype=np.float64)
    mid_c = np.empty(maxp + 1, dtype=np.int64)
    mid_v = np.empty(maxp + 1, dtype=np.float64)
    ports = np.empty(maxp, dtype=np.int64)
    vals = np.empty(maxp, dtype=np.float64)
    box = (2 * (reach + BOX_MARGIN) + 1) ** 2
    lo_v = np.empty(box)
    up_v = np.empty(box)
    up_p = np.empty(box, dtype=np.int64)
    done = np.empty(box, dtype=np.bool_)
    wbuf = np.empty(max(w, h) + 1, dtype=np.int64)
    walks = np.empty(1024 if record else 1, dtype=np.int64)
    nw = 0
    if src0_c is not None:
        n_src = len(src0_c)
        src_c[:n_src] = src0_c
        src_v[:n_src] = src0_v
    else:
        src_c[0] = start
        src_v[0] = 0.0
        n_src = 1
    n_jobs = len(order)
    n_legs = n_jobs + 1
    for j in order:
        if not obj_toss[j]:
            n_legs += 1
    rec_c = np.empty(C if record else 1, dtype=np.int64)
    rec_p = np.empty(C if record else 1, dtype=np.int64)
    leg_off = np.zeros(n_legs + 1 if record else 1, dtype=np.int64)
    leg_ports = np.empty(n_legs * maxp if record else 1, dtype=np.int64)
    leg_vals = np.empty(n_legs * maxp if record else 1, dtype=np.float64)
    port_off = np.zeros(n_legs + 1 if record else 1, dtype=np.int64)
    nrec = 0
    nleg = 0
    npv = 0
    work = 0
    step = -1 if carried >= 0 else 0
    while step < n_jobs:
        if tr_n is not None and step >= 0:
            tr_n[step] = n_src
            tr_c[step, :n_src] = src_c[:n_src]
            tr_v[step, :n_src] = src_v[:n_src]
        q = step
        ok = False
        while not ok:
            s_nrec, s_nleg, s_npv = nrec, nleg, npv  # to drop the records of a job that fails
            # one job = the leg to its object (then pick) and, for a place object, the leg to its
            # receptacle (then place); the carried object's place comes first (q = -1)
            if q < 0:
                j = carried
            else:
                j = order[q]
            n_mid = 0
            for part in range(2):
                if q >= 0 and part == 0:
                    tcell = obj_cell[j]
                elif part == 1 and (q < 0 or obj_toss[j]):
                    break
                else:
                    tcell = rec_cell[obj_rec[j]]
                sc = src_c if part == 0 else mid_c
                sv = src_v if part == 0 else mid_v
                ns = n_src if part == 0 else n_mid
                n_ports = ports_of(free, comp, w, h, reach, tcell, ports)
                nt = 0
                if n_ports > 0:
                    nt, bwork, walks, nw = leg_box(free, w, h, reach, sc, sv, ns, ports, n_ports, tcell, vals, dist,
                                                   parent, touched, quick, lo_v, up_v, up_p, done, wbuf, record,
                                                   walks, nw)
                    work += bwork
                    if nt < 0:
                        nt = leg_astar(free, w, h, sc, sv, ns, ports, n_ports, tcell, vals, dist, settled, is_port,
                                       parent, touched, quick, lm)
                        work += nt
                n_mid = 0
                for i in range(n_ports):
                    if vals[i] < np.inf:
                        mid_c[n_mid] = ports[i]
                        mid_v[n_mid] = vals[i]
                        n_mid += 1
                if record and n_mid > 0:
                    rec_c, rec_p, nrec = _record(rec_c, rec_p, nrec, touched, parent, nt)
                    leg_off[nleg + 1] = nrec
                    for i in range(n_ports):
                        leg_ports[npv] = ports[i]
                        leg_vals[npv] = vals[i]
                        npv += 1
                    port_off[nleg + 1] = npv
                    nleg += 1
                reset(dist, settled, parent, lastb, touched, nt)
                if max_work > 0 and work > max_work:
                    return (-1.0, order, rec_c[:0], rec_p[:0], leg_off[:1], leg_ports[:0], leg_vals[:0],
                            port_off[:1], walks[:0], work)
                if n_mid == 0:
                    break
                if q >= 0 and part == 0:
                    free[obj_cell[j]] = True  # picked: its cell opens
            if n_mid > 0:
                ok = True
                for i in range(n_mid):
                    src_c[i] = mid_c[i]
                    src_v[i] = mid_v[i]
                n_src = n_mid
                if q > step:  # the job at q is done in the turn of the job at step
                    for i in range(q, step, -1):
                        order[i] = order[i - 1]
                    order[step] = j
            else:
                if q >= 0:
                    free[obj_cell[j]] = False  # undo a pick whose carry leg failed
                nrec, nleg, npv = s_nrec, s_nleg, s_npv
                if not repair or q < 0 or q + 1 >= n_jobs:
                    return (np.inf, order, rec_c[:nrec], rec_p[:nrec], leg_off[: nleg + 1], leg_ports[:npv],
                            leg_vals[:npv], port_off[: nleg + 1], walks[:nw], work)
                q += 1
        step += 1
    if tr_n is not None:
        tr_n[n_jobs] = n_src
        tr_c[n_jobs, :n_src] = src_c[:n_src]
        tr_v[n_jobs, :n_src] = src_v[:n_src]
    best = np.inf
    for i in range(n_src):
        if src_v[i] < best:
            best = src_v[i]
    return (best, order, rec_c[:nrec], rec_p[:nrec], leg_off[: nleg + 1], leg_ports[:npv], leg_vals[:npv],
            port_off[: nleg + 1], walks[:nw], work)


@nb.njit(cache=True)
def _grown(a, need):
    """``a`` copied into an array of at least ``need`` (and twice its) elements."""
    b = np.empty(max(need, 2 * len(a)), dtype=a.dtype)
    b[: len(a)] = a
    return b


@nb.njit(cache=True)
def backtrack(C, w, rec_c, rec_p, leg_off, leg_ports, leg_vals, port_off, walks, n_legs):
    """Cells driven by the recorded plan, leg by leg: returns (cells, cell_off), leg ``k`` being
    ``cells[cell_off[k]:cell_off[k+1]]`` from its source cell to its end cell."""
    a = port_off[n_legs - 1]
    b = port_off[n_legs]
    best = a
    for i in range(a, b):
        if leg_vals[i] < leg_vals[best]:
            best = i
    cell = leg_ports[best]
    par = np.full(C, -2, dtype=np.int64)
    out = np.empty(len(rec_c) + n_legs, dtype=np.int64)
    lens = np.zeros(n_legs, dtype=np.int64)
    n = 0
    for k in range(n_legs - 1, -1, -1):
        lo = leg_off[k]
        hi = leg_off[k + 1]
        for i in range(lo, hi):
            par[rec_c[i]] = rec_p[i]
        m = 0
        c = cell
        while True:
            if n + m + 1 > len(out):
                out = _grown(out, n + m + 1)
            out[n + m] = c
            m += 1
            p = par[c]
            if p >= 0:
                c = p
                continue
            if p <= -3:  # a rim seed of ``leg_box``: its recorded walk from its source, walked back
                o = -3 - p
                nk = walks[o + 1]
                if n + m + nk > len(out):
                    out = _grown(out, n + m + nk)
                for i in range(o + nk, o + 1, -1):  # the walk's cells before this one, then its source
                    out[n + m] = walks[i]
                    m += 1
                c = walks[o]
                out[n + m] = c
                m += 1
            break
        # reverse this leg in place
        for i in range(m // 2):
            out[n + i], out[n + m - 1 - i] = out[n + m - 1 - i], out[n + i]
        lens[k] = m
        n += m
        cell = c
        for i in range(lo, hi):
            par[rec_c[i]] = -2
    # legs were written last-first: reorder them first-last
    cells = np.empty(n, dtype=np.int64)
    cell_off = np.zeros(n_legs + 1, dtype=np.int64)
    for k in range(n_legs):
        cell_off[k + 1] = cell_off[k] + lens[k]
    pos = 0
    for k in range(n_legs - 1, -1, -1):
        m = lens[k]
        cells[cell_off[k]: cell_off[k] + m] = out[pos: pos + m]
        pos += m
    return cells, cell_off
