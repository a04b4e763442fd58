"""Cuts that tighten the fleet bound's route LP (``tidyplan.fleet.bound.route_lp``; issue 21).

The route LP allows subtours: cycles of picks (and delivery visits) that no robot ever drives to,
and runs of picks that hold more than a basket. Two families of valid inequalities remove them,
found on the LP's solution ``x`` (one value per arc) and added as rows until none is violated:

- **connectivity** (generalised subtour elimination): every pick lies on a robot's walk, which
  starts at a robot's start. So any node set ``S`` holding a pick and no start is entered:
  ``x(arcs into S) >= 1``. Found exactly, by a max flow from the starts to each pick on the
  arcs' values (a flow below 1 has a minimum cut ``S`` that violates it).
- **rounded capacity**: a set ``S`` of picks only (no visit, no start) is left once per maximal
  run of the walks inside it; no object is delivered inside ``S``, so a run picks at most
  ``c_max`` place objects of ``S``: ``x(arcs out of S) >= ceil(place(S) / c_max)``. Per receptacle
  ``m`` the same holds for a set of picks and visits of *other* receptacles and ``m``'s objects in
  it (they cannot be delivered inside it). Found heuristically: connected components of the arcs
  with ``x`` above a few thresholds.

Both hold for every plan's walks (collisions ignored, static floor), so the LP's optimum with any
of these rows is still at most the cells of any plan's walks.
"""

from __future__ import annotations

import math

import numpy as np

#: rows of one separation round at most (the most violated first)
MAX_CUTS_PER_ROUND = 60
_TOL = 1e-6


def violated_cuts(x: np.ndarray, tail: np.ndarray, head: np.ndarray, n_nodes: int, picks: np.ndarray,
                  starts: np.ndarray, end: int, place_rec: np.ndarray, visit_rec: np.ndarray, c_max: int
                  ) -> list[tuple[np.ndarray, float]]:
    """Cuts violated by ``x``, each ``(arc columns, rhs)`` meaning ``sum(x[columns]) >= rhs``.

    Nodes ``0..n_nodes-1``: the picks first (``picks``), then the visits, ``starts`` and the
    ``end`` (every walk's last arc goes there). ``place_rec[v]`` (one per node) is the receptacle of
    pick ``v``'s place object (-1: a toss or not a pick); ``visit_rec[v]`` the receptacle of
    visit ``v`` (-1: not a visit)."""
    cuts = _connectivity_cuts(x, tail, head, n_nodes, picks, starts, end)
    cuts += _capacity_cuts(x, tail, head, n_nodes, picks, place_rec, visit_rec, c_max)
    cuts += _delivery_cuts(x, tail, head, n_nodes, place_rec, visit_rec, c_max)
    seen, out = set(), []
    for cols, rhs in sorted(cuts, key=lambda c: float(np.sum(x[c[0]])) - c[1]):
        key = cols.tobytes()
        if key not in seen:
            seen.add(key)
            out.append((cols, rhs))
    return out[:MAX_CUTS_PER_ROUND]


def _crossing(in_s: np.ndarray, tail: np.ndarray, head: np.ndarray, into: bool) -> np.ndarray:
    return np.flatnonzero(~in_s[tail] & in_s[head]) if into else np.flatnonzero(in_s[tail] & ~in_s[head])


def _connectivity_cuts(x, tail, head, n_nodes, picks, starts, end):
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import maximum_flow

    scale = 1_000_000
    use = np.flatnonzero(x > _TOL)
    src = n_nodes  # a source feeding every start without limit
    big = scale * (len(starts) + 1)
    rows = np.concatenate([tail[use], np.full(len(starts), src)])
    cols = np.concatenate([head[use], starts])
    caps = np.concatenate([np.floor(x[use] * scale).astype(np.int64), np.full(len(starts), big)])
    cap = csr_matrix((caps.astype(np.int32), (rows, cols)), shape=(n_nodes + 1, n_nodes + 1))
    cap.sum_duplicates()
    cuts = []
    covered = np.zeros(n_nodes, dtype=bool)
    for p in picks:
        if covered[p]:
            continue
        got = maximum_flow(cap, src, int(p))
        if got.flow_value >= scale * (1 - 1e-4):
            continue
        residual = (cap - got.flow).tocsr()
        residual.data[residual.data < 0] = 0
        residual.eliminate_zeros()
        reach = _reachable(residual, src, n_nodes + 1)
        in_s = ~reach[:n_nodes]
        in_s[starts] = False
        in_s[end] = False
        arcs = _crossing(in_s, tail, head, into=True)
        if float(np.sum(x[arcs])) < 1 - _TOL:
            cuts.append((arcs, 1.0))
            covered |= in_s
    return cuts


def _delivery_cuts(x, tail, head, n_nodes, place_rec, visit_rec, c_max):
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import maximum_flow

    scale = 1_000_000
    use = np.flatnonzero(x > _TOL)
    sink = n_nodes
    cuts = []
    for m in sorted(set(place_rec[place_rec >= 0].tolist())):
        ends = np.flatnonzero(visit_rec == m)
        rows = np.concatenate([tail[use], ends])
        cols = np.concatenate([head[use], np.full(len(ends), sink)])
        caps = np.concatenate([np.floor(x[use] * scale), np.full(len(ends), scale * len(ends))]).astype(np.int32)
        cap = csr_matrix((caps, (rows, cols)), shape=(n_nodes + 1, n_nodes + 1))
        cap.sum_duplicates()
        covered = np.zeros(n_nodes, dtype=bool)
        for p in np.flatnonzero(place_rec == m):
            if covered[p]:
                continue
            got = maximum_flow(cap, int(p), sink)
            if got.flow_value >= scale * (1 - 1e-4):
                continue
            residual = (cap - got.flow).tocsr()
            residual.data[residual.data < 0] = 0
            residual.eliminate_zeros()
            in_s = _reachable(residual, int(p), n_nodes + 1)[:n_nodes]
            need = math.ceil(int(np.sum(in_s & (place_rec == m))) / c_max)
            arcs = _crossing(in_s, tail, head, into=False)
            if float(np.sum(x[arcs])) < need - _TOL:
                cuts.append((arcs, float(need)))
                covered |= in_s
    return cuts


def _reachable(g, s: int, n: int) -> np.ndarray:
    from scipy.sparse.csgraph import breadth_first_order

    seen = np.zeros(n, dtype=bool)
    seen[breadth_first_order(g, s, directed=True, return_predecessors=False)] = True
    return seen


def _capacity_cuts(x, tail, head, n_nodes, picks, place_rec, visit_rec, c_max):
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    is_pick = np.zeros(n_nodes, dtype=bool)
    is_pick[picks] = True
    pr, vr = place_rec, visit_rec
    groups = [(is_pick, None)] + [(is_pick | ((vr >= 0) & (vr != m)), int(m)) for m in sorted(set(vr[vr >= 0]))]
    cuts = []
    for allowed, m in groups:
        for thr in (_TOL, 0.3, 0.6):
            keep = (x > thr) & allowed[tail] & allowed[head]
            g = coo_matrix((np.ones(int(keep.sum())), (tail[keep], head[keep])), shape=(n_nodes, n_nodes))
            _, label = connected_components(g, directed=False)
            for comp in np.unique(label[allowed]):
                in_s = (label == comp) & allowed
                count = int(np.sum(in_s & (pr >= 0))) if m is None else int(np.sum(in_s & (pr == m)))
                if count == 0:
                    continue
                need = math.ceil(count / c_max)
                arcs = _crossing(in_s, tail, head, into=False)
                if float(np.sum(x[arcs])) < need - _TOL:
                    cuts.append((arcs, float(need)))
    return cuts
