"""Basket levels for the fleet bound's route LP (``tidyplan.fleet.bound.route_lp``; issue 21).

The carried load of ``route_lp`` couples each arc's flows to ``c_max`` times the arc's use, so a
fractional LP may carry a full basket on every arc it uses a third of the way. A capacity-indexed
formulation says how full the basket is on each arc: ``y[a, l]`` is arc ``a`` used with ``l``
place objects in the basket (``x[a] = sum_l y[a, l]``), and

- a walk starts and ends empty (start and end arcs at level 0);
- a place pick raises the level by one (its arcs in at ``l``, out at ``l + 1``, ``l < c_max``);
  a toss pick keeps it and needs a free slot (in and out at the same ``l < c_max``);
- a visit of receptacle ``m`` lowers the level by what it delivers, which is the flow of ``m``'s
  objects it absorbs, at least one per use (a visit delivers something);
- on every arc between picks and visits the flows together equal the level's load
  ``sum_l l * y[a, l]`` (the basket holds exactly the objects carried along it).

Every walk of a real plan gives such a solution (its arcs at the basket's fill), so the LP's
optimum is still at most the cells of any plan's walks.
"""

from __future__ import annotations

import numpy as np


def with_basket_levels(A_eq, b_eq, A_ub, b_ub, cost, tail, head, n, nq, k, c_max, toss, q_rec, inner, M):
    """``route_lp``'s LP with the carried load (columns: ``len(tail)`` arcs, then ``M`` flows on the
    ``inner`` arcs) extended by the levels of the module docstring: returns the new
    ``A_eq, b_eq, A_ub, b_ub, cost``. Nodes: picks ``0..n-1``, visits ``n..n+nq-1``, starts, end."""
    from scipy.sparse import coo_matrix, hstack, vstack

    ncol, a_n = len(tail), len(inner)
    C = int(c_max)
    end = n + nq + k
    t_pick, h_pick = tail < n, head < n
    t_visit, h_visit = (tail >= n) & (tail < n + nq), (head >= n) & (head < n + nq)
    t_start, h_end = (tail >= n + nq) & (tail < end), head == end
    t_place = t_pick & ~toss[np.minimum(tail, n - 1)]
    lv = np.arange(C + 1)[None, :]
    ok = np.ones((ncol, C + 1), dtype=bool)
    ok &= ~(t_start | h_end)[:, None] | (lv == 0)
    ok &= ~h_pick[:, None] | (lv <= C - 1)
    ok &= ~t_place[:, None] | (lv >= 1)
    ok &= ~h_visit[:, None] | (lv >= 1)
    ok &= ~t_visit[:, None] | (lv <= C - 1)
    arc, lev = np.nonzero(ok)
    ny = len(arc)
    y0 = ncol + M * a_n  # the first y column
    n_cols = y0 + ny

    def rows(r, c, v, n_rows):
        return coo_matrix((np.asarray(v, dtype=float), (np.asarray(r), np.asarray(c))), shape=(n_rows, n_cols))

    eq, eq_rhs, ub, ub_rhs = [], [], [], []
    # x[a] - sum_l y[a, l] = 0
    eq.append(rows(np.concatenate([np.arange(ncol), arc]), np.concatenate([np.arange(ncol), y0 + np.arange(ny)]),
                   np.concatenate([np.ones(ncol), -np.ones(ny)]), ncol))
    eq_rhs.append(np.zeros(ncol))
    # level conservation at picks: in at l, out at l + 1 (place) or l (toss)
    into_pick = h_pick[arc]
    out_pick = t_pick[arc]
    place_out = out_pick & ~toss[np.minimum(tail[arc], n - 1)]
    r_in = head[arc][into_pick] * (C + 1) + lev[into_pick]
    out_l = np.where(place_out, lev - 1, lev)[out_pick]
    r_out = tail[arc][out_pick] * (C + 1) + out_l
    eq.append(rows(np.concatenate([r_in, r_out]), y0 + np.concatenate([np.flatnonzero(into_pick),
                                                                       np.flatnonzero(out_pick)]),
                   np.concatenate([np.ones(len(r_in)), -np.ones(len(r_out))]), n * (C + 1)))
    eq_rhs.append(np.zeros(n * (C + 1)))
    # visits: load in - load out = what the visit absorbs of its receptacle's flow (>= its use)
    pos = {int(a): j for j, a in enumerate(inner)}
    into_q, out_q = h_visit[arc], t_visit[arc]
    rv = [head[arc][into_q] - n, tail[arc][out_q] - n]
    cv = [y0 + np.flatnonzero(into_q), y0 + np.flatnonzero(out_q)]
    vv = [lev[into_q].astype(float), -lev[out_q].astype(float)]
    recs = sorted(set(q_rec.tolist()))
    mi_of_q = np.searchsorted(recs, q_rec)
    ru, cu, vu = [], [], []
    for a in inner:
        j = pos[int(a)]
        for node, sign in ((head[a], 1.0), (tail[a], -1.0)):
            if n <= node < n + nq:
                q = node - n
                col = ncol + mi_of_q[q] * a_n + j
                rv.append([q]), cv.append([col]), vv.append([-sign])
                ru.append(q), cu.append(col), vu.append(-sign)
    for a in np.flatnonzero(h_visit):
        ru.append(head[a] - n), cu.append(a), vu.append(1.0)
    eq.append(rows(np.concatenate(rv), np.concatenate(cv), np.concatenate(vv), nq))
    eq_rhs.append(np.zeros(nq))
    ub.append(rows(ru, cu, vu, nq))
    ub_rhs.append(np.zeros(nq))
    # inner arcs: the flows together = the level's load
    inner_of = -np.ones(ncol, dtype=np.int64)
    inner_of[inner] = np.arange(a_n)
    iy = np.flatnonzero(inner_of[arc] >= 0)
    r6 = np.concatenate([np.tile(np.arange(a_n), M), inner_of[arc[iy]]])
    c6 = np.concatenate([ncol + np.arange(M * a_n), y0 + iy])
    v6 = np.concatenate([np.ones(M * a_n), -lev[iy].astype(float)])
    eq.append(rows(r6, c6, v6, a_n))
    eq_rhs.append(np.zeros(a_n))

    pad = coo_matrix((A_eq.shape[0], ny))
    A_eq2 = vstack([hstack([A_eq, pad]), *eq]).tocsr()
    A_ub2 = vstack([hstack([A_ub, coo_matrix((A_ub.shape[0], ny))]), *ub]).tocsr()
    return (A_eq2, np.concatenate([b_eq, *eq_rhs]), A_ub2, np.concatenate([b_ub, *ub_rhs]),
            np.concatenate([cost, np.zeros(ny)]))
