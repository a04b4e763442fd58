"""The port-level GTSP as an LP: its arcs (``PortGraph``), the LP back ends and ``PortLP`` (the
working arc set, subtour cut rows, pricing and the Lagrangian bounds of any duals).

Every plan is a path from the start through one *entry port* of each job (where its object is
picked) and, for a place job, one *exit port* at its receptacle; a toss job exits where it
entered. The variables (0 <= x <= 1) are the arcs start -> entry port, exit port -> entry port of
another job, entry -> exit port inside a place job (the carry) and exit port -> the end; the rows
are flow conservation at every port node, one unit out of the start, each job entered once, and
subtour cuts. ``port_bound`` runs the cut loop on it and ``port_bound_exact`` branch-and-bound;
both import this module and it imports neither, so the bound's modules form no import cycle.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from tidyplan.search.port_model import StaticModel


@dataclass
class PortGraph:
    """The port-level GTSP of a static port model (cells). n jobs, P ports at most.

    C[i, j, a, b]: exit port a of job i -> entry port b of job j (inf: no such arc, i == j);
    S[j, b]: start -> entry port b of j; K[j, b, q]: entry b -> exit q inside a place job j (the
    carry leg); ``ne``/``nx``: entry / exit ports per job.
    """

    n: int
    P: int
    C: np.ndarray
    S: np.ndarray
    K: np.ndarray
    toss: np.ndarray
    ne: np.ndarray
    nx: np.ndarray


def port_graph(sm: StaticModel) -> PortGraph:
    """The GTSP arcs of ``sm`` (its matrices reshaped; nothing is recomputed)."""
    n, P = sm.SO.shape
    toss = np.asarray(sm.toss, dtype=bool)
    C = np.empty((n, n, P, P))
    K = np.full((n, P, P), np.inf)
    nx = np.empty(n, dtype=np.int64)
    for i in range(n):
        if toss[i]:
            C[i] = sm.OO[i]
            nx[i] = sm.obj_np[i]
        else:
            r = int(sm.rec[i])
            C[i] = sm.RO[r]              # RO[r, j, q, b]: receptacle port q -> port b of j
            K[i] = sm.RO[r, i].T          # K[i, b, q] = RO[r, i, q, b]
            nx[i] = sm.rec_np[r]
    C[np.arange(n), np.arange(n)] = np.inf
    return PortGraph(n, P, C, np.array(sm.SO, dtype=float), K, toss, np.asarray(sm.obj_np, dtype=np.int64), nx)


# ----------------------------------------------------------------------------- LP back ends
_FORK_SAFE = False


def highs_fork_safe() -> None:
    """Stop HiGHS's process-wide thread pool before every ``fork``, once registered: a child forked
    while it lives inherits it without its threads, and its first MIP (which runs tasks on it)
    spins forever (``tidyplan run``'s worker pool, forked after the warm-up solved LPs and MIPs).
    The parent starts a new pool at its next solve."""
    global _FORK_SAFE
    if _FORK_SAFE or not hasattr(os, "register_at_fork"):
        return
    import highspy

    os.register_at_fork(before=lambda: highspy.Highs.resetGlobalScheduler(True))
    _FORK_SAFE = True


class _HighsLP:
    """An LP kept in ``highspy``: rows and columns are added, each solve warm-starts."""

    name = "highspy"

    def __init__(self):
        import highspy

        highs_fork_safe()
        self.h = highspy.Highs()
        self.h.silent()
        self.h.setOptionValue("output_flag", False)
        self.h.setOptionValue("presolve", "off")        # keep the basis: every solve warm-starts
        self.h.setOptionValue("solver", "simplex")
        self.inf = highspy.kHighsInf
        self.ncol = 0

    def add_rows(self, lower, upper, starts, idx, vals) -> None:
        lower = np.asarray(lower, dtype=float)
        upper = np.where(np.isinf(upper), self.inf, np.asarray(upper, dtype=float))
        self.h.addRows(len(lower), lower, upper, len(idx), np.asarray(starts, dtype=np.int32),
                       np.asarray(idx, dtype=np.int32), np.asarray(vals, dtype=float))

    def add_cols(self, cost, starts, idx, vals) -> None:
        k = len(cost)
        self.h.addCols(k, np.asarray(cost, dtype=float), np.zeros(k), np.ones(k), len(idx),
                       np.asarray(starts, dtype=np.int32), np.asarray(idx, dtype=np.int32),
                       np.asarray(vals, dtype=float))
        self.ncol += k

    def solve(self, seconds: float) -> Optional[tuple[np.ndarray, np.ndarray, float]]:
        import highspy

        # HiGHS checks time_limit against its run clock, which adds up over the runs of one Highs
        # object: the limit of this run is what it has used so far plus ``seconds``
        self.h.setOptionValue("time_limit", max(1e-3, float(seconds)) + self.h.getRunTime())
        self.h.run()
        if self.h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return None
        sol = self.h.getSolution()
        return (np.asarray(sol.col_value), np.asarray(sol.row_dual), self.h.getInfo().objective_function_value)

    def last_duals(self) -> Optional[np.ndarray]:
        """The row duals where the last solve stopped early (any duals give a valid Lagrangian bound)."""
        sol = self.h.getSolution()
        if not sol.dual_valid:
            return None
        d = np.asarray(sol.row_dual, dtype=float)
        return d if len(d) == self.h.getNumRow() and np.isfinite(d).all() else None


class _ScipyLP:
    """The same LP rebuilt for ``scipy.optimize.linprog(method="highs")`` at every solve."""

    name = "scipy"

    def __init__(self):
        self.rows_lo: list[float] = []
        self.rows_hi: list[float] = []
        self.cost: list[float] = []
        self.entries: list[tuple[int, int, float]] = []  # (row, col, value)
        self.ncol = 0

    def add_rows(self, lower, upper, starts, idx, vals) -> None:
        r0 = len(self.rows_lo)
        self.rows_lo += list(map(float, lower))
        self.rows_hi += list(map(float, upper))
        st = list(starts) + [len(idx)]
        for k in range(len(lower)):
            for t in range(st[k], st[k + 1]):
                self.entries.append((r0 + k, int(idx[t]), float(vals[t])))

    def add_cols(self, cost, starts, idx, vals) -> None:
        c0 = self.ncol
        st = list(starts) + [len(idx)]
        for k in range(len(cost)):
            for t in range(st[k], st[k + 1]):
                self.entries.append((int(idx[t]), c0 + k, float(vals[t])))
        self.cost += list(map(float, cost))
        self.ncol += len(cost)

    def solve(self, seconds: float) -> Optional[tuple[np.ndarray, np.ndarray, float]]:
        from scipy.optimize import linprog
        from scipy.sparse import csr_matrix

        e = np.array(self.entries, dtype=float).reshape(-1, 3)
        A = csr_matrix((e[:, 2], (e[:, 0].astype(int), e[:, 1].astype(int))), shape=(len(self.rows_lo), self.ncol))
        lo, hi = np.array(self.rows_lo), np.array(self.rows_hi)
        eq = lo == hi
        res = linprog(np.array(self.cost), A_ub=-A[~eq] if (~eq).any() else None,
                      b_ub=-lo[~eq] if (~eq).any() else None, A_eq=A[eq], b_eq=lo[eq], bounds=(0, 1),
                      method="highs", options={"time_limit": max(1e-3, float(seconds))})
        if res.status != 0:
            return None
        duals = np.zeros(len(lo))
        duals[eq] = res.eqlin.marginals
        if (~eq).any():
            duals[~eq] = -res.ineqlin.marginals
        return np.asarray(res.x), duals, float(res.fun)

    def last_duals(self) -> Optional[np.ndarray]:
        """SciPy keeps no duals of a stopped solve."""
        return None


def lp_backend(prefer: str = "auto"):
    """The LP back end: ``highspy`` when installed (or asked), else SciPy's HiGHS."""
    if prefer in ("auto", "highspy"):
        try:
            return _HighsLP()
        except ImportError:
            if prefer == "highspy":
                raise
    return _ScipyLP()


# ----------------------------------------------------------------------------- the bound
@dataclass
class BoundResult:
    """A certified lower bound on the travel (cells) of every plan, and how it was reached."""

    lower_bound: float
    method: str
    lp_value: Optional[float] = None      # the LP optimum over the full arc set, if the loop converged
    converged: bool = False               # no arc prices negative and no subtour cut is violated
    rounds: int = 0
    cuts: int = 0
    columns: int = 0
    seconds: float = 0.0
    history: list = field(default_factory=list)  # (seconds since start, bound) after each round
    order: Optional[list] = None          # exact stage: an optimal order of the static model, or (with
                                          # exact evaluations) the exactly cheapest order it found
    static_optimum: Optional[float] = None
    proven: bool = False                  # the exact stage finished: the bound is the optimum of what it
                                          # bounds (the static model; with exact evaluations, every plan)
    order_travel: Optional[float] = None  # the exact travel of ``order``, when the exact stage evaluated it
    orders_evaluated: int = 0             # orders the exact stage evaluated exactly (and then excluded)


class PortLP:
    """The port-level GTSP LP with its working arc set, cuts and duals (see the module docstring)."""

    def __init__(self, g: PortGraph, backend: str = "auto"):
        self.g = g
        n, P = g.n, g.P
        self.lp = lp_backend(backend)
        self.backend = self.lp.name
        valid_e = np.arange(P)[None, :] < g.ne[:, None]          # (n, P) entry ports
        valid_x = np.arange(P)[None, :] < g.nx[:, None]          # (n, P) exit ports
        self.valid_e, self.valid_x = valid_e, valid_x
        # rows: 0 start, 1..n job entered once, then conservation at entry nodes of place jobs and
        # at exit nodes (a toss job's entry node is its exit node)
        er = np.full((n, P), -1, dtype=np.int64)
        xr = np.full((n, P), -1, dtype=np.int64)
        r = 1 + n
        for j in range(n):
            if not g.toss[j]:
                for b in range(g.ne[j]):
                    er[j, b] = r
                    r += 1
        for i in range(n):
            for a in range(g.nx[i]):
                xr[i, a] = r
                r += 1
            if g.toss[i]:
                er[i, : g.ne[i]] = xr[i, : g.ne[i]]
        self.er, self.xr, self.n_base = er, xr, r
        lo = np.zeros(r)
        lo[: 1 + n] = 1.0
        self.lp.add_rows(lo, lo.copy(), np.zeros(r, dtype=np.int64), [], [])
        self.cut_sets: list[np.ndarray] = []                      # bool[n] per cut row
        self.in_lp = np.zeros((n, n, P, P), dtype=bool)
        # column bookkeeping: kind 0 start (j, b), 1 carry (j, b, q), 2 end (i, a), 3 inter (i, j, a, b)
        self.col_kind: list[np.ndarray] = []
        self.col_i: list[np.ndarray] = []
        self.col_j: list[np.ndarray] = []
        self.col_a: list[np.ndarray] = []
        self.col_b: list[np.ndarray] = []
        jj, bb = np.nonzero(valid_e & np.isfinite(g.S))
        self._add(0, -np.ones_like(jj), jj, np.zeros_like(jj), bb)
        if (~g.toss).any():
            jj, bb, qq = np.nonzero(np.isfinite(g.K) & ~g.toss[:, None, None])
            self._add(1, jj, jj, qq, bb)
        ii, aa = np.nonzero(valid_x)
        self._add(2, ii, -np.ones_like(ii), aa, np.zeros_like(ii))

    # -- columns ----------------------------------------------------------------------------------
    def _add(self, kind: int, i, j, a, b) -> None:
        """Add columns of one kind (arrays of job / port indices)."""
        i, j, a, b = (np.asarray(v, dtype=np.int64) for v in (i, j, a, b))
        k = len(i)
        if k == 0:
            return
        g = self.g
        rows: list[np.ndarray] = []
        vals: list[np.ndarray] = []
        if kind == 0:
            cost = g.S[j, b]
            rows = [np.zeros(k, dtype=np.int64), 1 + j, self.er[j, b]]
            vals = [np.ones(k)] * 3
        elif kind == 1:
            cost = g.K[j, b, a]                      # a holds the exit port q
            rows = [self.er[j, b], self.xr[j, a]]
            vals = [-np.ones(k), np.ones(k)]
        elif kind == 2:
            cost = np.zeros(k)
            rows = [self.xr[i, a]]
            vals = [-np.ones(k)]
        else:
            cost = g.C[i, j, a, b]
            rows = [1 + j, self.er[j, b], self.xr[i, a]]
            vals = [np.ones(k), np.ones(k), -np.ones(k)]
            self.in_lp[i, j, a, b] = True
        R = np.concatenate(rows)                                      # (entries,) row per entry
        V = np.concatenate(vals)
        Cl = np.tile(np.arange(k), len(rows))                        # its column (local)
        if kind in (0, 3) and self.cut_sets:
            A = np.array(self.cut_sets)                               # (ncut, n)
            cross = A[:, j] & (True if kind == 0 else ~A[:, np.maximum(i, 0)])
            cc, col = np.nonzero(cross)
            R = np.concatenate([R, self.n_base + cc])
            V = np.concatenate([V, np.ones(len(cc))])
            Cl = np.concatenate([Cl, col])
        srt = np.argsort(Cl, kind="stable")
        starts = np.concatenate([[0], np.cumsum(np.bincount(Cl, minlength=k))[:-1]])
        self.lp.add_cols(cost, starts, R[srt], V[srt])
        for lst, v in ((self.col_kind, np.full(k, kind)), (self.col_i, i), (self.col_j, j), (self.col_a, a),
                       (self.col_b, b)):
            lst.append(v)

    def add_inter(self, i, j, a, b) -> int:
        """Add inter-job arcs not yet in the working set; returns how many were new."""
        i, j, a, b = (np.asarray(v, dtype=np.int64) for v in (i, j, a, b))
        keep = ~self.in_lp[i, j, a, b] & np.isfinite(self.g.C[i, j, a, b])
        if keep.any():
            flat = np.unique(np.ravel_multi_index((i[keep], j[keep], a[keep], b[keep]), self.in_lp.shape))
            self._add(3, *np.unravel_index(flat, self.in_lp.shape))
        return int(keep.sum())

    def seed_arcs(self, per_exit: int, order: Optional[Sequence[int]] = None) -> None:
        """The first working set: the ``per_exit`` cheapest arcs of every exit port, and every port
        pair between consecutive jobs of ``order`` (so the LP is feasible from the start)."""
        g = self.g
        n, P = g.n, g.P
        flat = np.transpose(g.C, (0, 2, 1, 3)).reshape(n, P, n * P)          # [i, a, (j, b)]
        k = min(per_exit, n * P - 1)
        if k > 0 and n > 1:
            part = np.argpartition(flat, k - 1, axis=2)[:, :, :k]
            ii, aa, tt = np.nonzero(np.ones_like(part, dtype=bool))
            sel = part[ii, aa, tt]
            m = self.valid_x[ii, aa]
            self.add_inter(ii[m], sel[m] // P, aa[m], sel[m] % P)
        if order is None:
            order = _nearest_order(g)
        if len(order) > 1:
            o = np.asarray(order, dtype=np.int64)
            pi, aa, bb = np.meshgrid(np.arange(len(o) - 1), np.arange(P), np.arange(P), indexing="ij")
            self.add_inter(o[:-1][pi.ravel()], o[1:][pi.ravel()], aa.ravel(), bb.ravel())

    def add_cuts(self, sets: list[np.ndarray]) -> None:
        """Subtour cuts: each job set is entered at least once (start arcs and arcs from outside)."""
        if not sets:
            return
        kind = np.concatenate(self.col_kind)
        ci = np.concatenate(self.col_i)
        cj = np.concatenate(self.col_j)
        starts, idx = [], []
        for S in sets:
            cross = ((kind == 0) & S[np.maximum(cj, 0)]) | ((kind == 3) & S[np.maximum(cj, 0)] & ~S[np.maximum(ci, 0)])
            starts.append(len(idx))
            idx += np.nonzero(cross)[0].tolist()
        k = len(sets)
        self.lp.add_rows(np.ones(k), np.full(k, np.inf), starts, idx, np.ones(len(idx)))
        self.cut_sets += [np.asarray(S, dtype=bool) for S in sets]

    # -- pricing and the bound --------------------------------------------------------------------
    def reduced_costs(self, duals: np.ndarray):
        """(rc of inter arcs [n, n, P, P], of start arcs [n, P], of carries [n, P, P], of ends [n, P],
        (pi_start + mu.1, pi_in)) for any duals (mu clipped at 0)."""
        g = self.g
        n = g.n
        pi = np.asarray(duals, dtype=float)
        mu = np.maximum(pi[self.n_base:], 0.0)
        epi = np.where(self.er >= 0, pi[np.maximum(self.er, 0)], 0.0)
        xpi = np.where(self.xr >= 0, pi[np.maximum(self.xr, 0)], 0.0)
        pin = pi[1:1 + n]
        if len(mu):
            A = np.array(self.cut_sets, dtype=float)
            D = ((1.0 - A).T * mu) @ A          # D[i, j]: cuts entering a set with j and without i
            Ds = mu @ A
        else:
            D = np.zeros((n, n))
            Ds = np.zeros(n)
        rc = g.C - (pin[None, :, None, None] + epi[None, :, None, :] - xpi[:, None, :, None] + D[:, :, None, None])
        rs = np.where(self.valid_e, g.S - pi[0] - pin[:, None] - epi - Ds[:, None], np.inf)
        rk = g.K + epi[:, :, None] - xpi[:, None, :]
        re = np.where(self.valid_x, xpi, np.inf)
        return rc, rs, rk, re, (pi[0] + mu.sum(), pin)

    def lagrangian(self, parts) -> float:
        """A lower bound for any duals: the Lagrangian that keeps "each job entered once" and
        0 <= x <= 1, and dualizes the rest (start, conservation, cuts): pi_start + mu.1 + for each
        job its cheapest entering arc's reduced cost without pi_in + every negative carry and end."""
        rc, rs, rk, re, const = parts
        n = self.g.n
        pin = const[1]
        into = np.minimum(rc.min(axis=(0, 2, 3)), rs.min(axis=1)) + pin    # per job j
        neg = sum(float(np.minimum(x[np.isfinite(x)], 0.0).sum()) for x in (rk, re))
        return const[0] + float(into.sum()) + neg

    def lagrangian_assignment(self, parts) -> float:
        """A lower bound for any duals, at least ``lagrangian``'s: the same dualized rows, but the
        subproblem keeps more rows that every plan satisfies (each job entered once and left once,
        the start left once, the end entered once, each place job carried once): a job-level
        assignment (SciPy's ``linear_sum_assignment``) on the cheapest reduced cost of each job pair,
        plus each place job's cheapest carry. Falls back to ``lagrangian`` if the assignment has no
        finite solution."""
        from scipy.optimize import linear_sum_assignment

        rc, rs, rk, re, const = parts
        g = self.g
        n = g.n
        pin = const[1]
        W = np.empty((n + 1, n + 1))              # rows: start, jobs; columns: jobs, end
        W[0, :n] = rs.min(axis=1) + pin
        W[0, n] = np.inf                          # n >= 1: the start does not go to the end
        W[1:, :n] = rc.min(axis=(2, 3)) + pin[None, :]
        W[1:, n] = re.min(axis=1)
        fin = np.isfinite(W)
        big = 1.0 + 4.0 * (np.abs(W[fin]).sum() if fin.any() else 0.0)
        r, c = linear_sum_assignment(np.where(fin, W, big))
        if not fin[r, c].all():
            return self.lagrangian(parts)
        carry = 0.0
        if (~g.toss).any():
            kmin = rk[~g.toss].min(axis=(1, 2))
            if not np.isfinite(kmin).all():
                return self.lagrangian(parts)
            carry = float(kmin.sum())
        return float(const[0]) + float(W[r, c].sum()) + carry

    def job_flows(self, x: np.ndarray) -> np.ndarray:
        """y[i, j]: flow from job i (n: the start) into job j, summed over ports."""
        n = self.g.n
        kind = np.concatenate(self.col_kind)
        ci = np.concatenate(self.col_i)
        cj = np.concatenate(self.col_j)
        y = np.zeros((n + 1, n + 1))
        m = kind == 3
        np.add.at(y, (ci[m], cj[m]), x[m])
        m = kind == 0
        np.add.at(y, (np.full(m.sum(), n), cj[m]), x[m])
        return y


def _nearest_order(g: PortGraph) -> list[int]:
    """Nearest neighbour on set-to-set distances: only a feasible first working set."""
    n = g.n
    d = g.C.min(axis=(2, 3))
    left = set(range(n))
    cur = int(np.argmin(g.S.min(axis=1)))
    order = [cur]
    left.discard(cur)
    while left:
        rest = np.array(sorted(left))
        cur = int(rest[np.argmin(d[cur, rest])])
        order.append(cur)
        left.discard(cur)
    return order
