"""The port Lagrangian: a port-level lower bound that scales to a thousand jobs, anytime.

The job-level assignment bound (``relaxations.lower_bound_cells``) lets a job be entered on one
port and left from another (a toss job's entry and exit are the same cell; a place job's carry
starts where it was entered): on large floors that decoupling is most of its gap. The port LP
(``tidyplan.search.port_bound``) closes it but holds n^2 P^2 arcs and solves an LP per round,
which stops scaling at a few hundred jobs.

Here the port-level GTSP path (``port_lp``'s model) is relaxed by Lagrange multipliers on *flow
conservation at every port node* only (the rows that tie a job's entry port to its exit port):

* a toss job j: one potential phi[j, b] per port (in = out at b);
* a place job j: phi[j, b] at entry port b (in = carry out), chi[j, q] at exit port q of its
  receptacle (carry in = out).

For any potentials the subproblem keeps every row a plan satisfies at the job level (each job
entered once and left once, the start left once, the end entered once, each place job carried
once): a job-level assignment on the cheapest *reduced* arc of each job pair
(``C[i, j, a, b] - pout[i, a] + pin[j, b]``), plus each place job's cheapest reduced carry. Every
plan's static travel is unchanged by the potentials (each port it uses is entered and left once),
so the subproblem's value is a lower bound for *any* potentials: zero potentials give the job-level
assignment bound, and subgradient ascent (Polyak steps against a known plan's cost) raises it
towards the port-level assignment LP.

Subtour cuts are dualized too (``PortLagrangian(cuts=True)``, the default): every plan enters each
job set S at least once (from the start or a job outside S), so for a multiplier lam_S >= 0 every
arc entering S may be lowered by lam_S if lam_S is added to the value; the subproblem stays one
assignment, and its value stays a bound for any potentials and any lam >= 0. The sets are the
cycles of the iterations' assignments (the jobs the start's path misses), and lam rises on the
same subgradient steps as the potentials (1 minus the arcs entering S), so the ascent heads for
the port LP with those cuts (the LP's optimum over them, ``port_bound``, is its limit).

Each iteration is one jitted pass over the model (n^2 P^2) and one assignment, warm-started from
the last one's potentials (``warm_assignment``, whose dual bound is valid whatever its solver
does); the best value so far is kept, so the bound is anytime and can only rise.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numba as nb
import numpy as np

from tidyplan.search.bounds.hungarian import assign_rows, dual_value, init_rows
from tidyplan.search.bounds.static import StaticModel

#: Relative safety margin subtracted from a bound's float sum.
SAFETY = 1e-10
#: The Polyak step's scale starts here and is halved after ``PATIENCE`` iterations without a new best.
THETA0 = 1.0
PATIENCE = 5
#: Below this step scale the ascent has converged as far as it will.
THETA_MIN = 1e-4
#: Cuts join once the step scale has been halved (below this share of ``THETA0``: the potentials near
#: their plateau first: on 1000 jobs cuts from the first step slowed the early ascent), or at once
#: when the potentials' subgradient is 0 (a port-consistent assignment with subtours).
CUTS_AFTER = 0.6
#: A cut whose multiplier has stayed 0 for this many iterations is dropped (a later cycle may add it again).
CUT_IDLE = 10


@nb.njit(cache=True)
def reduced_job_costs(obj_np, rec_np, SO, RO, OO, toss, rec, pin, pout, W, A, B):
    """The assignment matrix of the potentials: W[1 + i, j] the cheapest reduced arc from job i's
    exit ports to job j's entry ports (A, B: its exit and entry port), W[0, j] from the start,
    W[1 + i, n] job i to the end (the cheapest -pout), W[0, n] = inf; W[1 + i, i] = inf."""
    n = SO.shape[0]
    for j in range(n):
        best = np.inf
        bb = 0
        for b in range(obj_np[j]):
            v = SO[j, b] + pin[j, b]
            if v < best:
                best = v
                bb = b
        W[0, j] = best
        A[0, j] = 0
        B[0, j] = bb
    W[0, n] = np.inf
    for i in range(n):
        nx = obj_np[i] if toss[i] else rec_np[rec[i]]
        best = np.inf
        aa = 0
        for a in range(nx):
            if -pout[i, a] < best:
                best = -pout[i, a]
                aa = a
        W[i + 1, n] = best
        A[i + 1, n] = aa
        B[i + 1, n] = 0
        for j in range(n):
            if j == i:
                W[i + 1, j] = np.inf
                continue
            best = np.inf
            aa = 0
            bb = 0
            for a in range(nx):
                pa = pout[i, a]
                for b in range(obj_np[j]):
                    c = OO[i, j, a, b] if toss[i] else RO[rec[i], j, a, b]
                    v = c - pa + pin[j, b]
                    if v < best:
                        best = v
                        aa = a
                        bb = b
            W[i + 1, j] = best
            A[i + 1, j] = aa
            B[i + 1, j] = bb


@nb.njit(cache=True)
def reduced_carries(obj_np, rec_np, RO, toss, rec, pin, pout, cb, cq) -> float:
    """Sum over place jobs of the cheapest reduced carry ``RO[r, j, q, b] - pin[j, b] + pout[j, q]``
    (cb, cq: its entry and exit port)."""
    total = 0.0
    for j in range(len(obj_np)):
        if toss[j]:
            continue
        r = rec[j]
        best = np.inf
        for b in range(obj_np[j]):
            for q in range(rec_np[r]):
                v = RO[r, j, q, b] - pin[j, b] + pout[j, q]
                if v < best:
                    best = v
                    cb[j] = b
                    cq[j] = q
        total += best
    return total


@nb.njit(cache=True)
def warm_assignment(W, big, v):
    """The least assignment of the square ``W`` (inf: no arc, priced ``big`` here) by shortest
    augmenting paths (``hungarian``), warm-started from the column potentials ``v`` (updated in
    place: the next iteration's costs differ little, so most rows find a tight free column at once;
    5-8x faster than SciPy's cold solve at n = 1000). Returns (the column of each row, the dual
    bound): ``hungarian.dual_value``, a lower bound on every assignment over the finite arcs for
    *any* v, so the bound never rests on the solver's exactness (at the optimum it is the
    assignment's value)."""
    n = W.shape[0]
    u = np.zeros(n + 1)
    vv = np.zeros(n + 1)
    vv[1:] = v
    init_rows(W, big, u, vv)
    p = np.zeros(n + 1, dtype=np.int64)    # p[j]: the row (1-based) on column j; 0 none
    way = np.zeros(n + 1, dtype=np.int64)
    minv = np.empty(n + 1)
    used = np.zeros(n + 1, dtype=np.bool_)
    assign_rows(W, big, u, vv, p, way, minv, used, 1, n + 1)
    col = np.empty(n, dtype=np.int64)
    for j in range(1, n + 1):
        col[p[j] - 1] = j - 1
    v[:] = vv[1:]
    return col, dual_value(W, v)


def _assignment(W: np.ndarray, v: np.ndarray) -> Optional[tuple[float, np.ndarray, np.ndarray]]:
    """(a lower bound on the least assignment of ``W``, rows, columns of that assignment), warm-started
    from (and updating) the column potentials ``v``; None if no assignment is finite."""
    fin = np.isfinite(W)
    big = 1.0 + 4.0 * float(np.abs(W[fin]).sum()) if fin.any() else 1.0
    col, bound = warm_assignment(W, big, v)
    rows = np.arange(W.shape[0])
    if not fin[rows, col].all() or not math.isfinite(bound):
        return None
    return float(bound), rows, col


@dataclass
class LagrangianResult:
    """The port Lagrangian's best bound so far (cells) and how it got there."""

    lower_bound: float = -math.inf
    iterations: int = 0
    seconds: float = 0.0
    converged: bool = False              # the step scale fell below THETA_MIN, or the subgradient is 0
    history: list = field(default_factory=list)  # (seconds since the start, best bound) per new best

    @property
    def method(self) -> str:
        return f"port Lagrangian ({self.iterations} iterations{', converged' if self.converged else ''})"


def subtours(col: np.ndarray, n: int) -> list[np.ndarray]:
    """The job sets of the assignment's cycles (row r -> column ``col[r]``; row 0 the start, row
    1 + i job i, column j < n job j, column n the end): the jobs the start's path to the end misses.
    Each set is entered by no arc of the assignment, so its subtour cut is violated there."""
    succ = np.asarray(col)
    seen = np.zeros(n, dtype=bool)
    j = int(succ[0])
    while j < n and not seen[j]:  # the path from the start
        seen[j] = True
        j = int(succ[1 + j])
    out = []
    for j0 in range(n):
        if seen[j0]:
            continue
        cyc = []
        j = j0
        while not seen[j]:
            seen[j] = True
            cyc.append(j)
            j = int(succ[1 + j])
        out.append(np.array(sorted(cyc), dtype=np.int64))
    return out


class PortLagrangian:
    """Subgradient ascent on the port potentials of ``sm``, resumable: each ``run`` goes on from
    where the last stopped. ``ub``: a plan's static travel (cells), the Polyak step's target
    (any value above the bound works; a tighter one steps better), updatable with ``set_ub``.

    With ``cuts`` (the default) subtour cuts are dualized too: for a job set S, "S is entered at
    least once" (from the start or a job outside S) holds on every plan, so a multiplier
    ``lam_S >= 0`` may lower every arc entering S by ``lam_S`` if ``lam_S`` is added to the value.
    The sets are the cycles of each iteration's assignment (``subtours``); a cut whose multiplier
    stays 0 for ``CUT_IDLE`` iterations is dropped, and at most ``max_cuts`` are kept."""

    def __init__(self, sm: StaticModel, ub: float, *, clock: Callable[[], float] = time.perf_counter,
                 cuts: bool = True, max_cuts: int = 0):
        self.sm = sm
        self.clock = clock
        n, P = sm.SO.shape
        self.n = n
        self.cuts = cuts
        self.max_cuts = max_cuts or max(16, n // 2)
        self._sets = np.zeros((self.max_cuts, n))  # rows 0..k-1: the cuts (1.0 on each one's jobs)
        self._lam = np.zeros(self.max_cuts)
        self._idle = np.zeros(self.max_cuts, dtype=np.int64)  # iterations each multiplier has been 0
        self._k = 0
        self._keys: list[bytes] = []
        self.phi = np.zeros((n, P))   # entry potentials (a toss job's port nodes)
        self.chi = np.zeros((n, P))   # exit potentials of place jobs
        self.ub = float(ub)
        self.theta = THETA0
        self._stale = 0
        self._W = np.empty((n + 1, n + 1))
        self._A = np.zeros((n + 1, n + 1), dtype=np.int64)
        self._B = np.zeros((n + 1, n + 1), dtype=np.int64)
        self._cb = np.zeros(n, dtype=np.int64)
        self._cq = np.zeros(n, dtype=np.int64)
        self._v = np.zeros(n + 1)  # the assignment's column potentials, carried to the next iteration
        self.iter_s = 0.0  # the last iteration's seconds (the next one's price)
        self.res = LagrangianResult(0.0 if n == 0 else -math.inf, converged=n == 0)

    def set_ub(self, ub: float) -> None:
        """A better plan's static travel: a tighter Polyak target."""
        self.ub = min(self.ub, float(ub))

    def value(self) -> Optional[tuple[float, np.ndarray, np.ndarray]]:
        """(the subproblem's value at the current potentials, rows, columns of its assignment):
        a lower bound on every plan's static travel, for any potentials."""
        sm = self.sm
        toss = np.asarray(sm.toss, dtype=bool)
        pout = np.where(toss[:, None], self.phi, self.chi)
        reduced_job_costs(sm.obj_np, sm.rec_np, sm.SO, sm.RO, sm.OO, toss, sm.rec, self.phi, pout,
                          self._W, self._A, self._B)
        carry = reduced_carries(sm.obj_np, sm.rec_np, sm.RO, toss, sm.rec, self.phi, pout, self._cb, self._cq)
        lam_value = self._apply_cuts(self._W)
        ap = _assignment(self._W, self._v)
        if ap is None or not math.isfinite(carry):
            return None
        return ap[0] + carry + lam_value, ap[1], ap[2]

    @property
    def cut_sets(self) -> np.ndarray:
        """The dualized subtour cuts, one row per job set (1.0 on its jobs)."""
        return self._sets[: self._k]

    @property
    def lam(self) -> np.ndarray:
        """The cuts' multipliers (>= 0), one per row of ``cut_sets``."""
        return self._lam[: self._k]

    def _apply_cuts(self, W: np.ndarray) -> float:
        """Lower every arc entering a cut's set by its multiplier (in place); the multipliers' sum.
        Arc i -> j enters S when j is in S and i (the start: row 0) is not."""
        total = 0.0
        for k in np.nonzero(self.lam > 0)[0]:
            lam = float(self._lam[k])
            S = np.frombuffer(self._keys[k], dtype=np.int64)  # the set's jobs (its key)
            W[:, S] -= lam                       # every arc into S...
            W[np.ix_(1 + S, S)] += lam           # ...but those from inside S
            total += lam
        return total

    def _add_cuts(self, c: np.ndarray) -> None:
        """Add the cycles of the assignment (column ``c`` of each row) as cuts (multiplier 0), after
        dropping the cuts idle for ``CUT_IDLE`` iterations; none beyond ``max_cuts``."""
        k = self._k
        keep = (self._lam[:k] > 0) | (self._idle[:k] < CUT_IDLE)
        if not keep.all():
            idx = np.nonzero(keep)[0]
            self._sets[: len(idx)] = self._sets[idx]
            self._lam[: len(idx)] = self._lam[idx]
            self._idle[: len(idx)] = self._idle[idx]
            self._keys = [self._keys[i] for i in idx]
            k = self._k = len(idx)
        known = set(self._keys)
        for S in subtours(c, self.n):
            if k >= self.max_cuts:
                break
            key = S.tobytes()
            if key in known:
                continue
            known.add(key)
            self._sets[k] = 0.0
            self._sets[k, S] = 1.0
            self._lam[k] = 0.0
            self._idle[k] = 0
            self._keys.append(key)
            k += 1
        self._k = k

    def _cut_step(self, r: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, float]:
        """The cuts' subgradient at the assignment (row r -> column c; new cuts, its cycles, added
        first): 1 minus the number of its arcs entering each set; and its squared norm over the cuts
        that can move (a positive multiplier, or a positive subgradient)."""
        n = self.n
        self._add_cuts(c[np.argsort(r)])
        if not self._k:
            return np.zeros(0), 0.0
        jobs = c < n                           # the arcs into a job (not the end)
        src, dst = r[jobs], c[jobs]
        Sm = self.cut_sets
        from_in = np.where(src[None, :] == 0, 0.0, Sm[:, np.maximum(src - 1, 0)])  # the start is in no set
        g = 1.0 - ((1.0 - from_in) * Sm[:, dst]).sum(axis=1)
        movable = (self.lam > 0) | (g > 0)
        return g, float((g[movable] ** 2).sum())

    def _step(self, value: float, r: np.ndarray, c: np.ndarray) -> bool:
        """One Polyak subgradient step (in minus out at every port node); False if the subgradient is 0."""
        n = self.n
        toss = np.asarray(self.sm.toss, dtype=bool)
        g_in = np.zeros_like(self.phi)
        g_out = np.zeros_like(self.chi)
        into = c < n                                   # arcs into job c at its entry port B
        np.add.at(g_in, (c[into], self._B[r[into], c[into]]), 1.0)
        frm = r >= 1                                   # arcs out of job r - 1 at its exit port A
        i, a = r[frm] - 1, self._A[r[frm], c[frm]]
        t = toss[i]
        np.add.at(g_in, (i[t], a[t]), -1.0)            # a toss job's exit port is its entry port
        np.add.at(g_out, (i[~t], a[~t]), -1.0)
        place = np.nonzero(~toss)[0]
        np.add.at(g_in, (place, self._cb[place]), -1.0)  # the carry leaves the entry port...
        np.add.at(g_out, (place, self._cq[place]), 1.0)  # ...and enters the exit port
        norm = float((g_in ** 2).sum() + (g_out ** 2).sum())
        g_cut = None
        if self.cuts and (self.theta < THETA0 * CUTS_AFTER or norm == 0.0):  # (0: the potentials are done)
            g_cut, cut_norm = self._cut_step(r, c)
            norm += cut_norm
        if norm == 0.0:
            return False
        gap = max(self.ub - value, 1e-9 * max(1.0, abs(self.ub)))
        s = self.theta * gap / norm
        self.phi += s * g_in
        self.chi += s * g_out
        if g_cut is not None and len(g_cut):
            k = self._k
            self._lam[:k] = np.maximum(0.0, self._lam[:k] + s * g_cut)
            self._idle[:k] = np.where(self._lam[:k] > 0, 0, self._idle[:k] + 1)
        return True

    def run(self, seconds: Optional[float] = None, max_iterations: int = 100000) -> LagrangianResult:
        """More iterations, anytime: (the best bound so far). Stops after ``max_iterations``, once
        converged, or when the next iteration (priced by the last) would not end within ``seconds``."""
        res, clock = self.res, self.clock
        if res.converged:
            return res
        t0 = clock()
        base = res.seconds
        for _ in range(max_iterations):
            if seconds is not None and clock() - t0 + self.iter_s > seconds:
                break
            t = clock()
            got = self.value()
            if got is None:  # pragma: no cover - no finite assignment: the model has an unreachable job
                res.converged = True
                break
            value, r, c = got
            value -= SAFETY * abs(value)
            res.iterations += 1
            if value > res.lower_bound + 1e-9 * max(1.0, abs(value)):
                res.lower_bound = value
                res.history.append((base + clock() - t0, value))
                self._stale = 0
            else:
                self._stale += 1
                if self._stale >= PATIENCE:
                    self.theta /= 2
                    self._stale = 0
            if value >= self.ub or self.theta < THETA_MIN or not self._step(value, r, c):
                res.converged = True
            self.iter_s = clock() - t
            if res.converged:
                break
        res.seconds = base + clock() - t0
        return res


def lagrangian_bound(sm: StaticModel, ub: float, seconds: Optional[float] = None, *,
                     clock: Callable[[], float] = time.perf_counter,
                     max_iterations: int = 100000, cuts: bool = True) -> LagrangianResult:
    """The port Lagrangian of ``sm`` run once (``PortLagrangian``): its best bound in cells."""
    return PortLagrangian(sm, ub, clock=clock, cuts=cuts).run(seconds, max_iterations)
