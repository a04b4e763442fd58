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
and the DP keep ``leg``, whose fields serve many targets at once. Tests check these kernels
against a chain of ``tidyplan.model.paths.dijkstra`` legs (``evaluate.reference_cost``).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from tidyplan.model.paths import dial, flood, make_work, reset  # noqa: F401 (flood: re-exported)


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
              touched, first=False):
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

    With ``first`` the leg stops at the first port settled (only it gets a finite cost): the
    cheapest way to *some* port, not the costs at all of them, for a quick plan (``chain``'s
    ``quick``) that is valid but chooses approach cells greedily. Settling every port is what
    costs on open floors: the far ports lie behind the item, and every cell of the octile
    parallelogram towards it is cheaper.
    """
    return dial(free, w, h, src_c, src_v, n_src, ports, n_ports, out_v, dist, settled, is_port, parent,
                np.empty(0, dtype=np.int64), touched, np.empty((0, 0), dtype=np.int32), tcell, first)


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
          on_floor, start, carried, order, record, repair, quick=False, max_work=0):
    """Exact cost (cells of travel) of doing the jobs of ``order`` in turn from robot cell ``start``
    with objects ``on_floor`` blocking (and object ``carried`` in the gripper, placed first).

    Returns (cost, order, rec_cells, rec_parent, leg_off, leg_ports, leg_vals, port_off). Cost is
    inf when the order cannot be done. With ``repair``, a job that cannot be done when its turn
    comes is postponed: the first later job that can be done takes its place (the returned order
    is the one evaluated; with ``record`` too, the failed attempts' records are dropped). With ``record`` the touched cells of each leg and their parents are kept
    (leg ``k`` at ``leg_off[k]:leg_off[k+1]``), with each leg's ports and costs, so the caller can
    backtrack the plan; otherwise those arrays are empty. With ``quick`` every leg ends at the
    first port it settles (``leg_astar``'s ``first``): a valid plan for the order, fast on any
    floor, but not the cheapest one (its cost is an upper bound of the exact one).

    ``work`` (the last value returned) counts the cells the legs touched: the caller's measure of
    speed. With ``max_work`` > 0 the evaluation gives up once that many cells were touched and
    returns cost -1 (a budget's way to bound a call it cannot interrupt).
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
                if n_ports > 0:
                    nt = leg_astar(free, w, h, sc, sv, ns, ports, n_ports, tcell, vals, dist, settled, is_port,
                                   parent, touched, quick)
                else:
                    nt = 0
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
                            port_off[:1], work)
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
                            leg_vals[:npv], port_off[: nleg + 1], work)
                q += 1
        step += 1
    best = np.inf
    for i in range(n_src):
        if src_v[i] < best:
            best = src_v[i]
    return (best, order, rec_c[:nrec], rec_p[:nrec], leg_off[: nleg + 1], leg_ports[:npv], leg_vals[:npv],
            port_off[: nleg + 1], work)


@nb.njit(cache=True)
def backtrack(C, w, rec_c, rec_p, leg_off, leg_ports, leg_vals, port_off, n_legs):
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
            out[n + m] = c
            m += 1
            if par[c] < 0:
                break
            c = par[c]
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
