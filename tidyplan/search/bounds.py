"""Certified lower bound on ``t_total`` from the static port model.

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
"""

from __future__ import annotations

import networkx as nx
import numpy as np

from tidyplan.search.port_model import StaticModel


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
