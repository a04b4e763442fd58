"""A tight lower bound on the travel of every plan: the LP relaxation of the port-level GTSP.

Every plan is a path from the start through one *entry port* of each job (where its object is
picked) and, for a place job, one *exit port* at its receptacle; a toss job exits where it
entered. Each leg is at least the static-floor distance of ``port_model.StaticModel`` (objects
only block; far pairs there are lower bounds already), so the travel of any plan is at least the
cheapest such path on the static port model: a generalized TSP path over port clusters.

Its LP relaxation (the model: ``port_lp``), solved here with a cut loop (``CutLoop``, resumable):

* one arc variable (0 <= x <= 1) per start -> entry port, per exit port -> entry port of another
  job, per entry -> exit port inside a place job (the carry), and per exit port -> the end;
* flow conservation at every port node, one unit out of the start, each job entered once;
* subtour elimination cuts on the job level: every set S of jobs is entered at least once from
  the start or a job outside S (cheap component cuts each round; exact separation by max flow
  from the start to each job once pricing adds nothing);
* the inter-job arcs form a sparse working set (the cheapest arcs of each exit port and the
  incumbent order's arcs); every other arc is priced exactly by numpy each round and the negative
  ones join, spread over the jobs (``_spread``), while any prices negative.

The bound reported after every round is a Lagrangian value of the round's duals over the *full*
arc set (``PortLP.lagrangian_assignment``: start, conservation and cut rows dualized; each job
entered and left once and carried once kept, a job-level assignment): valid for any duals,
whatever the LP solver's tolerances, and at least the LP optimum once no arc prices negative. So
the bound is anytime (it can only be kept or raised) and never overstates. ``port_bound_exact``
closes the remaining gap by branch-and-bound on the reduced-cost-filtered arcs; ``certify`` runs
both.

The LP is solved by HiGHS: through ``highspy`` (warm-started after each added cut or column;
a dependency) when importable, else ``scipy.optimize.linprog(method="highs")``
rebuilt each round (same values, slower).
"""

from __future__ import annotations

import math
import time
from typing import Callable, Optional, Sequence

import numpy as np

from tidyplan.search.port_bound_exact import exact_bound
from tidyplan.search.port_lp import BoundResult, PortGraph, PortLP, lp_backend, port_graph  # noqa: F401 (re-exported)
from tidyplan.search.port_model import StaticModel

#: Arcs priced below this reduced cost (cells) join the working set.
PRICE_TOL = 1e-7
#: A cut is added when the job set's inflow is below 1 - CUT_TOL.
CUT_TOL = 1e-6
#: Relative safety margin subtracted from the float sums of a bound.
SAFETY = 1e-10
#: Most arcs priced in per round, per job (spread over the jobs: ``_spread``).
ADD_PER_JOB = 24
DEBUG = False


def _spread(neg: tuple, vals: np.ndarray, add_max: int, n: int) -> tuple:
    """About ``add_max`` of the negative arcs ``neg`` (index arrays i, j, a, b; reduced costs ``vals``):
    the most negative ones into each job j and out of each job i in turn, so every job gets some."""
    per = max(1, add_max // (2 * n))
    keep = np.zeros(len(vals), dtype=bool)
    for key in (neg[1], neg[0]):
        o = np.lexsort((vals, key))                   # by job, then by reduced cost
        k = key[o]
        first = np.searchsorted(k, k, side="left")    # index of each job's first arc in o
        keep[o[np.arange(len(o)) - first < per]] = True
    return tuple(v[keep] for v in neg)


def violated_sets(y: np.ndarray, tol: float = CUT_TOL, exact: bool = True) -> list[np.ndarray]:
    """Job sets S with inflow (from the start and jobs outside S) below 1 - tol.

    First the strongly connected components of the support, then the connected components of the
    arcs carrying at least 0.8 / 0.5 / 0.3 (cheap); if none is violated and ``exact``, for each job
    not yet covered the minimum cut of a max flow from the start (capacities scaled to integers,
    rounded down, so a cut found may be violated by slightly less than tol: adding it is harmless)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components, maximum_flow

    N = y.shape[0]
    n = N - 1
    out: list[np.ndarray] = []
    seen: set[bytes] = set()

    def push(S: np.ndarray) -> None:
        key = np.packbits(S).tobytes()
        if key not in seen and S.any():
            seen.add(key)
            out.append(S)

    sup = csr_matrix(y > 1e-9)
    ncomp, lab = connected_components(sup, directed=True, connection="strong")
    if ncomp > 1:
        for c in range(ncomp):
            S = lab[:n] == c
            if lab[n] == c or not S.any():
                continue
            if y[~np.append(S, False)][:, np.append(S, False)].sum() < 1 - tol:
                push(S)
    if out:
        return out
    for thr in (0.8, 0.5, 0.3):
        ncomp, lab = connected_components(csr_matrix(y[:n, :n] >= thr), directed=False)
        if ncomp <= 1:
            continue
        for c in np.nonzero(np.bincount(lab) >= 2)[0]:
            S = lab == c
            if y[~np.append(S, False)][:, np.append(S, False)].sum() < 1 - tol:
                push(S)
        if out:
            return out
    if not exact:
        return out
    scale = 1e6
    cap = np.floor(y * scale).astype(np.int32)
    np.fill_diagonal(cap, 0)
    G = csr_matrix(cap)
    covered = np.zeros(n, dtype=bool)
    for j in range(n):
        if covered[j]:
            continue
        res = maximum_flow(G, n, j)
        if res.flow_value >= (1 - tol) * scale:
            continue
        resid = G - res.flow  # residual capacities (flow is antisymmetric)
        resid.data = np.where(resid.data > 0, 1, 0)
        resid.eliminate_zeros()
        from scipy.sparse.csgraph import breadth_first_order

        reach = breadth_first_order(resid, n, directed=True, return_predecessors=False)
        S = np.ones(N, dtype=bool)
        S[reach] = False
        if S[j] and y[~S][:, S].sum() < 1 - tol:  # checked on the true flows
            push(S[:n])
            covered |= S[:n]
    return out


class CutLoop:
    """The cut loop of the port LP, resumable: each ``run`` goes on from where the last one stopped
    (same LP, working set, cuts and best bound), so a planner can run its first rounds before its
    search and the rest after it."""

    def __init__(self, sm: StaticModel, order: Optional[Sequence[int]] = None, *,
                 clock: Callable[[], float] = time.perf_counter, per_exit: int = 0, backend: str = "auto"):
        t0 = clock()
        self.clock = clock
        n = len(sm.obj_np)
        self.n = n
        self.lp: Optional[PortLP] = None
        if n == 0:
            self.res = BoundResult(0.0, "none", 0.0, True)
            return
        g = port_graph(sm)
        self.lp = PortLP(g, backend)
        self.lp.seed_arcs(per_exit or g.P, order)
        self.res = BoundResult(-math.inf, f"port LP ({self.lp.backend})")
        self.best = -math.inf
        self.add_max = max(100, ADD_PER_JOB * n)
        self.post_s = 0.0  # the last round's work after its solve, bar exact separation (pricing, assignment, cheap cuts)
        self.sep_s = 0.0   # the last exact separation's seconds (a max flow per job)
        self.res.seconds = clock() - t0

    @property
    def converged(self) -> bool:
        return self.res.converged

    def run(self, seconds: Optional[float] = None, max_rounds: int = 10000) -> BoundResult:
        """More rounds, anytime: (the best bound so far). Stops when the LP is optimal over every arc
        with no violated subtour cut, after ``max_rounds`` more rounds, or when ``seconds`` (on the
        clock) have passed (a round is not interrupted; a round's LP solve gets at most the time left)."""
        res, lp, clock = self.res, self.lp, self.clock
        if lp is None or res.converged:
            return res
        t0 = clock()
        base = res.seconds  # history times count from the loop's start, setup included
        n = self.n
        for _ in range(max_rounds):
            left = math.inf if seconds is None else seconds - (clock() - t0)
            # a round is not interrupted: its solve gets what is left after the round's other work
            # (as long as the last round's took), and HiGHS overshoots its limit a bit
            left -= self.post_s + 0.005
            if left <= 0.005:
                break
            sol = lp.lp.solve(left if math.isinf(left) else 0.9 * left)
            t_solved = clock()
            if sol is None:
                # stopped early (time): the duals where the simplex stopped still give a valid bound
                duals = lp.lp.last_duals()
                if duals is not None:
                    lb = lp.lagrangian_assignment(lp.reduced_costs(duals))
                    lb -= SAFETY * abs(lb)
                    if lb > self.best:
                        self.best = lb
                        res.history.append((base + clock() - t0, self.best))
                break
            x, duals, obj = sol
            parts = lp.reduced_costs(duals)
            lb = lp.lagrangian_assignment(parts)
            lb -= SAFETY * abs(lb)
            if lb > self.best:
                self.best = lb
            res.rounds += 1
            res.history.append((base + clock() - t0, self.best))
            y = lp.job_flows(x)
            rc = parts[0]
            neg = np.nonzero((rc < -PRICE_TOL) & ~lp.in_lp)
            added = 0
            if len(neg[0]):
                vals = rc[neg]
                if len(vals) > self.add_max:
                    neg = _spread(neg, vals, self.add_max, n)
                added = lp.add_inter(*neg)
            # exact separation (a max flow per job) only once pricing is done: it decides convergence;
            # skipped (the loop goes on with cheap cuts, or stops unconverged) when it would not fit
            t_sep = clock()
            fits = seconds is None or seconds - (t_sep - t0) > 1.5 * self.sep_s + 0.01
            exact = not added and fits
            sets = violated_sets(y, exact=exact)
            if exact:
                self.sep_s = clock() - t_sep
            lp.add_cuts(sets)
            if DEBUG:
                print(f"round {res.rounds} obj {obj:.2f} lb {lb:.2f} added {added} cuts {len(sets)} t {clock() - t0:.2f}")
            self.post_s = (t_sep - t_solved) + (0.0 if exact else clock() - t_sep)
            if not added and not sets and not fits:
                break  # nothing more this loop could prove in the time left
            if not added and not sets:
                res.converged = True
                res.lp_value = obj
                break
        res.lower_bound = max(self.best, 0.0) if math.isfinite(self.best) else 0.0
        res.cuts, res.columns = len(lp.cut_sets), lp.lp.ncol
        res.seconds = base + clock() - t0
        if res.converged:
            res.method = f"port LP + subtour cuts ({lp.backend})"
        else:
            res.method = f"port LP, {res.rounds} rounds, not converged ({lp.backend})"
        return res


def lp_bound(sm: StaticModel, *, order: Optional[Sequence[int]] = None, seconds: Optional[float] = None,
             clock: Callable[[], float] = time.perf_counter, per_exit: int = 0, backend: str = "auto",
             max_rounds: int = 10000) -> tuple[BoundResult, Optional[PortLP]]:
    """The cut loop of the port-level LP, anytime: (its best bound so far, the LP for the exact stage).

    ``CutLoop`` run once: its setup and rounds together within ``seconds`` (on ``clock``)."""
    t0 = clock()
    loop = CutLoop(sm, order, clock=clock, per_exit=per_exit, backend=backend)
    res = loop.run(None if seconds is None else seconds - (clock() - t0), max_rounds)
    return res, loop.lp


def certify(sm: StaticModel, order: Sequence[int], *, seconds: Optional[float] = None,
            clock: Callable[[], float] = time.perf_counter, exact: bool = False,
            backend: str = "auto", exact_reserve: float = 0.0, loop: Optional[CutLoop] = None,
            evaluate: Optional[Callable[[list], Optional[float]]] = None, ub: Optional[float] = None,
            max_orders: Optional[int] = None) -> BoundResult:
    """The port bound of every plan on ``sm`` within ``seconds``: the LP cut loop (``loop``: one
    already started, continued), then (``exact``) branch-and-bound on the reduced-cost-filtered arcs
    against ``order``'s static-model cost (or ``ub``, a known plan's exact travel), on the time left
    less ``exact_reserve`` (what the caller needs after an order from it). With ``evaluate`` (an
    order's exact travel) branch-and-bound bounds the real plans, not only the static model, on at
    most ``max_orders`` evaluated orders (``port_bound_exact.exact_bound``)."""
    t0 = clock()
    if loop is None:
        loop = CutLoop(sm, order, clock=clock, backend=backend)
    res = loop.run(None if seconds is None else seconds - (clock() - t0))
    if exact and loop.lp is not None and res.converged:
        left = None if seconds is None else seconds - (clock() - t0) - exact_reserve
        if left is None or left > 0.02:
            res = exact_bound(loop.lp, res, sm, order, seconds=left, clock=clock, evaluate=evaluate, ub=ub,
                              max_orders=max_orders)
    return res
