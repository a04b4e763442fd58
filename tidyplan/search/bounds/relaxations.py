"""The relaxations of the bound library: certified lower bounds on the travel still to drive.

Two families, both on static distances (objects do not block; ``static`` and ``cost_to_go``):

* over the *job matrix* of the static port model (ordering, ortools, lkh; below): assignment,
  spanning arborescence and incoming arcs, for any number of jobs;
* *Held-Karp over jobs* (``relaxed_table``, ``held_karp_step``): the exact optimum of the
  no-blocking relaxation over (remaining set, robot cell after a job), for few jobs, from any
  robot cell: rtdp's ``relaxed`` cost-to-go.

The job-matrix bound:

Every leg of every plan is at least the static-floor distance between the *sets* of ports it joins
(objects only add blocking and remove ports; ``static.StaticModel`` entries are exact static
distances or lower bounds of them). So the travel of any plan is at least

    sum over place jobs j of carry(j)  +  the cheapest Hamiltonian path from the start over the
    jobs, with arc i -> j costing the set-to-set distance from where i ends to where j starts,

and the Hamiltonian path is bounded below by relaxations solved exactly:

* the assignment relaxation (every job gets one predecessor, every node at most one successor;
  subtours allowed), by ``scipy.optimize.linear_sum_assignment`` when SciPy is installed. It is the
  strong one here: a receptacle cannot feed many jobs at once, as it can in an arborescence.
* the spanning arborescence rooted at the start (every job keeps one incoming arc), by Edmonds'
  algorithm (``networkx.minimum_spanning_arborescence``), when SciPy is missing and n is small
  (networkx's pure-Python Edmonds takes seconds beyond about 60 jobs);
* always: the start's cheapest arc plus the n - 1 cheapest incoming arcs of the jobs.

The bound is the largest of those computed, plus the handling time every plan owes.

``octile_job_model`` gives the same job matrix from octile distances between the items' ports: the
shortest path on an open floor, so a lower bound of every static leg (walls only lengthen it), at
no field's cost (but n^2 P^2 octile distances); ordering's bound without a static port model uses
the cheaper box-octile matrix of ``octile_bound`` instead.
"""

from __future__ import annotations

import networkx as nx
import numba as nb
import numpy as np

from tidyplan.model.paths import octile
from tidyplan.search.bounds.ports import port_sets
from tidyplan.search.bounds.static import StaticModel


def job_matrix(sm: StaticModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(start_to_job[n], job_to_job[n, n], carry[n]) set-to-set distances in cells."""
    n = len(sm.obj_np)
    start = sm.SO.min(axis=1)
    d = np.empty((n, n))
    carry = np.zeros(n)
    for i in range(n):
        if sm.toss[i]:
            d[i] = sm.OO[i].min(axis=(1, 2))
        else:
            d[i] = sm.RO[sm.rec[i]].min(axis=(1, 2))
            carry[i] = sm.RO[sm.rec[i], i].min()
    np.fill_diagonal(d, np.inf)
    return start, d, carry


@nb.njit(cache=True)
def _octile_sets(w, a_cells, a_n, b_cells, b_n, out):
    """out[i, j]: the least octile distance from a cell of set i of ``a`` to a cell of set j of ``b``
    (sets: rows of ``*_cells``, their first ``*_n`` entries)."""
    for i in range(a_cells.shape[0]):
        for j in range(b_cells.shape[0]):
            best = np.inf
            for a in range(a_n[i]):
                for b in range(b_n[j]):
                    d = octile(w, a_cells[i, a], b_cells[j, b])
                    if d < best:
                        best = d
            out[i, j] = best


def _padded(sets: list) -> tuple[np.ndarray, np.ndarray]:
    P = max(1, max((len(p) for p in sets), default=1))
    cells = np.zeros((len(sets), P), dtype=np.int64)
    for i, p in enumerate(sets):
        cells[i, : len(p)] = p
    return cells, np.array([len(p) for p in sets], dtype=np.int64)


def octile_job_model(world, comp: np.ndarray) -> StaticModel:
    """A one-port model whose entries are the least octile distances between the items' port sets
    (start -> object, receptacle <-> object, object -> object): each a lower bound of the static
    (and so of the real) leg, so ``lower_bound_cells`` on it is a certified bound. Memory n^2 + m n
    floats; time one pass over the port pairs (n^2 P^2 octile distances)."""
    n, m, w = world.n_objects, len(world.rec_cell), np.int64(world.width)
    op, rp = port_sets(world, comp)
    oc, on = _padded(op)
    rc, rn = _padded(rp)
    SO = np.empty((1, n))
    _octile_sets(w, np.array([[world.start]], dtype=np.int64), np.ones(1, dtype=np.int64), oc, on, SO)
    RO = np.empty((m, n))
    _octile_sets(w, rc, rn, oc, on, RO)
    OO = np.empty((n, n))
    _octile_sets(w, oc, on, oc, on, OO)
    one = np.ones(n, dtype=np.int64)
    return StaticModel(oc[:, :1].copy(), one, rc[:, :1].copy(), np.ones(m, dtype=np.int64), SO.reshape(n, 1),
                       RO.reshape(m, n, 1, 1), OO.reshape(n, n, 1, 1), world.obj_toss.copy(), world.obj_rec.copy(), 0)


def _arborescence(n: int, start: np.ndarray, d: np.ndarray, reverse: bool = False) -> float:
    g = nx.DiGraph()
    for j in range(n):
        g.add_edge(n, j, weight=float(start[j]))  # node n is the start
    for i in range(n):
        for j in range(n):
            if i != j and np.isfinite(d[i, j]):
                g.add_edge(i, j, weight=float(d[i, j]))
    arb = nx.minimum_spanning_arborescence(g, attr="weight", preserve_attrs=True)
    return float(sum(w for _, _, w in arb.edges(data="weight")))


def _assignment(n: int, start: np.ndarray, d: np.ndarray) -> float | None:
    try:
        from scipy.optimize import linear_sum_assignment
    except ImportError:  # pragma: no cover - SciPy is optional
        return None
    big = 1e9
    cost = np.full((n + 1, n + 1), big)
    cost[:n, :n] = np.where(np.isfinite(d), d, big)  # rows: job predecessors, cols: job successors
    cost[:n, n] = 0.0                                 # a job may be last
    cost[n, :n] = start                               # the start's one successor
    r, c = linear_sum_assignment(cost)
    v = float(cost[r, c].sum())
    return v if v < big / 2 else None


ARBORESCENCE_MAX_JOBS = 60


def lower_bound_cells(sm: StaticModel) -> tuple[float, str]:
    """(a certified lower bound on the travel in cells of every complete plan, the relaxation used)."""
    n = len(sm.obj_np)
    if n == 0:
        return 0.0, "none"
    start, d, carry = job_matrix(sm)
    inc = float(start.min()) + (float(np.sort(np.min(d, axis=0))[: n - 1].sum()) if n > 1 else 0.0)
    best, how = inc, "incoming arcs"
    ap = _assignment(n, start, d)
    if ap is not None and ap > best:
        best, how = ap, "assignment"
    if ap is None and n <= ARBORESCENCE_MAX_JOBS:
        try:
            arb = _arborescence(n, start, d, False)
            if arb > best:
                best, how = arb, "arborescence"
        except nx.NetworkXException:  # pragma: no cover - no arborescence (cannot happen when feasible)
            pass
    return float(carry.sum()) + best, how


# ----------------------------------------------------------------------------- Held-Karp over jobs
@nb.njit(cache=True, inline="always")
def held_karp_step(n, n_post, toss_mask, F, ent_row, ent_n, rec_row, rec_n, obj_rec, Gp, pidx, H, S, c):
    """The Held-Karp recurrence at (set ``S``, cell ``c``): the least over jobs b of S done first
    from ``c`` of their static travel plus ``H[S - b, where b ends]``. A toss ends on the entry
    cell it is picked from (``F[row, c]``), a place on a cell reaching its receptacle
    (``Gp[b, i, c]``: pick on the best entry cell, carry to the i-th receptacle cell)."""
    best = np.inf
    for b in range(n):
        if not (S >> b) & 1:
            continue
        rest = S & ~(np.int64(1) << b)
        if (toss_mask >> b) & 1:
            for i in range(ent_n[b]):
                row = ent_row[b, i]
                v = F[row, c] + H[rest * n_post + pidx[row]]
                if v < best:
                    best = v
        else:
            r = obj_rec[b]
            for i in range(rec_n[r]):
                v = Gp[b, i, c] + H[rest * n_post + pidx[rec_row[r, i]]]
                if v < best:
                    best = v
    return best


@nb.njit(cache=True)
def relaxed_table(n, n_post, toss_mask, F, ent_row, ent_n, rec_row, rec_n, obj_rec, Gp, pidx, post_cell, post_need,
                  H, s_lo, s_hi):
    """Held-Karp over (remaining floor set S, post cell p): least static travel to do every job of S
    starting on p. Job order is free; a toss ends on its entry cell, a place on a receptacle cell.
    ``post_need[p]``: -1 for a receptacle cell (always needed), else the mask of toss objects whose
    entry cell p is; H[S, p] is only ever read when one of them is done, so other entries stay 0.
    Fills the sets ``s_lo <= S < s_hi`` of ``H`` (zeros on entry): an entry only reads smaller
    sets, so a budgeted build fills the table in ascending chunks and may stop between them."""
    for S in range(max(s_lo, 1), s_hi):
        for p in range(n_post):
            if post_need[p] >= 0 and (post_need[p] & ~S) == 0:
                continue
            H[S * n_post + p] = held_karp_step(n, n_post, toss_mask, F, ent_row, ent_n, rec_row, rec_n, obj_rec, Gp,
                                               pidx, H, S, post_cell[p])
