"""Exact stage of the port bound: branch-and-bound on the reduced-cost-filtered port GTSP.

After the LP cut loop (``port_bound.lp_bound``) every arc has a reduced cost rc >= 0 at the final
duals (pricing is exact over the full arc set) and every integer plan x satisfying the cuts costs
at least ``L + rc(a)`` for each arc a it uses (``L`` the Lagrangian bound). So no plan cheaper
than an upper bound ``ub`` (the static-model cost of the incumbent order) uses an arc with
``rc > ub - L``: a MIP over the other arcs, with the LP's subtour cuts and more added whenever
the integer solution has a subtour, finds the static model's optimum ``Z*`` (or proves that
nothing beats ``ub``). Its dual bound is valid at any time: ``min(dual bound, ub)`` is a lower
bound on every plan's travel, and it rises while branch-and-bound runs. HiGHS solves it (through
``highspy``, else SciPy's ``milp``); each subtour round restarts it on the time left.

``Z*`` is the optimum of a relaxation (objects do not block on the static floor). Given an exact
evaluation of orders (``evaluate``), the stage bounds the real plans instead: each order the MIP
returns is evaluated exactly; unless that attains the MIP's value, the order is excluded by a
no-good row (not all of its n job-level arcs) and the MIP re-solved. Every plan either has an
excluded order (it costs at least that order's exact travel) or costs at least the next MIP value
(or more than the filter's ``ub``), so the bound min(least excluded travel, MIP bound, ``ub``)
rises until an order attains it (that order is then optimal among all plans) or time runs out.
So where the static model's optimal order is blocked on the real floor but another order of the
same static cost is not, the stage returns the other one, proven (``ordering``'s exact mode).
"""

from __future__ import annotations

import math
import time
from typing import Callable, Optional, Sequence

import numpy as np

from tidyplan.search.port_lp import BoundResult, PortLP, highs_fork_safe
from tidyplan.search.surrogate import tour_cost

#: Relative gap at which the MIP stops (well inside the 1e-6 a proof needs).
MIP_REL_GAP = 1e-8
#: An evaluated order attains the bound when its exact travel is within this relative gap of it.
ATTAIN_GAP = 1e-9


def _order_from(kind, ci, cj, x, n) -> tuple[list[int], list[np.ndarray]]:
    """The path from the start and the cycles (as job sets) of an integer solution."""
    succ = np.full(n + 1, -1, dtype=np.int64)
    for k in np.nonzero(x > 0.5)[0]:
        if kind[k] == 3:
            succ[ci[k]] = cj[k]
        elif kind[k] == 0:
            succ[n] = cj[k]
    order, seen = [], np.zeros(n, dtype=bool)
    u = succ[n]
    while u >= 0 and not seen[u]:
        order.append(int(u))
        seen[u] = True
        u = succ[u]
    cycles = []
    for s in range(n):
        if seen[s]:
            continue
        S = np.zeros(n, dtype=bool)
        u = s
        while u >= 0 and not S[u] and not seen[u]:
            S[u] = True
            u = succ[u]
        seen |= S
        cycles.append(S)
    return order, cycles


def _no_good(kind, ci, cj, order: Sequence[int], n: int) -> np.ndarray:
    """The columns of ``order``'s n job-level arcs (start -> first job, each job -> the next): a plan
    with that order uses all n of them (at some ports), every other plan fewer."""
    succ = np.full(n, -1, dtype=np.int64)
    o = np.asarray(order, dtype=np.int64)
    succ[o[:-1]] = o[1:]
    return ((kind == 0) & (cj == o[0])) | ((kind == 3) & (succ[np.maximum(ci, 0)] == cj) & (ci >= 0))


def _milp(cost: np.ndarray, A, lo: np.ndarray, hi: np.ndarray, seconds: float):
    """A 0/1 MIP min cost.x, lo <= A x <= hi: (x or None, its value, HiGHS's dual bound (-inf if
    none), infeasible?). Through ``highspy`` when installed: it keeps to ``seconds`` much more
    closely than ``scipy.optimize.milp`` (measured on a 19k-column MIP of 100x100/40: 0.2 s at a
    0.18 s limit, against 0.40-0.52 s through SciPy); else SciPy's HiGHS."""
    try:
        import highspy
    except ImportError:  # pragma: no cover - highspy is a dependency
        return _milp_scipy(cost, A, lo, hi, seconds)
    highs_fork_safe()
    nc = len(cost)
    h = highspy.Highs()
    h.silent()
    inf = highspy.kHighsInf
    model = highspy.HighsLp()
    model.num_col_, model.num_row_ = nc, A.shape[0]
    model.col_cost_, model.col_lower_, model.col_upper_ = cost, np.zeros(nc), np.ones(nc)
    model.row_lower_ = np.where(np.isinf(lo), -inf, lo)
    model.row_upper_ = np.where(np.isinf(hi), inf, hi)
    Ac = A.tocsc()
    model.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    model.a_matrix_.start_, model.a_matrix_.index_, model.a_matrix_.value_ = Ac.indptr, Ac.indices, Ac.data
    model.integrality_ = [highspy.HighsVarType.kInteger] * nc
    h.passModel(model)
    h.setOptionValue("mip_rel_gap", MIP_REL_GAP)
    if math.isfinite(seconds):
        h.setOptionValue("time_limit", float(seconds))
    h.run()
    status = h.getModelStatus()
    info = h.getInfo()
    dual = float(info.mip_dual_bound) if math.isfinite(info.mip_dual_bound) else -math.inf
    if status == highspy.HighsModelStatus.kOptimal:
        return np.asarray(h.getSolution().col_value), float(info.objective_function_value), dual, False
    return None, math.inf, dual, status == highspy.HighsModelStatus.kInfeasible


def _milp_scipy(cost, A, lo, hi, seconds):
    """``_milp`` through ``scipy.optimize.milp`` (HiGHS too): the fallback without highspy."""
    from scipy.optimize import LinearConstraint, milp

    opts = {"mip_rel_gap": MIP_REL_GAP, "disp": False}
    if math.isfinite(seconds):
        opts["time_limit"] = float(seconds)
    m = milp(cost, constraints=[LinearConstraint(A, lo, hi)], integrality=np.ones(len(cost)), bounds=(0, 1),
             options=opts)
    dual = getattr(m, "mip_dual_bound", None)
    dual = float(dual) if dual is not None and math.isfinite(dual) else -math.inf
    if m.status == 0 and m.x is not None:
        return np.asarray(m.x), float(m.fun), dual, False
    return None, math.inf, dual, m.status == 2


def _columns(lp: PortLP, parts, thr: float, max_cols: int):
    """The MIP's columns: every arc whose reduced cost is at most ``thr`` (start, carry, end, inter),
    as (kind, from job, to job, cost, base rows A0, their right-hand side); None over ``max_cols``."""
    from scipy.sparse import csr_matrix

    g = lp.g
    n = g.n
    rc, rs, rk, re, _ = parts
    ii, jj, aa, bb = np.nonzero(rc <= thr)
    if len(ii) > max_cols:
        return None
    js, bs = np.nonzero(rs <= thr)
    kj, kb, kq = np.nonzero(rk <= thr)
    ei, ea = np.nonzero(re <= thr)
    # columns: start, carry, end, inter; rows as in PortLP (base rows, then subtour cuts)
    kind = np.concatenate([np.zeros(len(js)), np.ones(len(kj)), np.full(len(ei), 2), np.full(len(ii), 3)]).astype(int)
    ci = np.concatenate([np.full(len(js), -1), kj, ei, ii])
    cj = np.concatenate([js, kj, np.full(len(ei), -1), jj])
    cost = np.concatenate([g.S[js, bs], g.K[kj, kb, kq], np.zeros(len(ei)), g.C[ii, jj, aa, bb]])
    r_list, c_list, v_list = [], [], []

    def put(rows, cols, vals):
        r_list.append(np.asarray(rows)), c_list.append(np.asarray(cols)), v_list.append(np.asarray(vals, dtype=float))

    o = 0
    c = np.arange(len(js)) + o
    put(np.zeros(len(js), int), c, np.ones(len(js)))
    put(1 + js, c, np.ones(len(js)))
    put(lp.er[js, bs], c, np.ones(len(js)))
    o += len(js)
    c = np.arange(len(kj)) + o
    put(lp.er[kj, kb], c, -np.ones(len(kj)))
    put(lp.xr[kj, kq], c, np.ones(len(kj)))
    o += len(kj)
    c = np.arange(len(ei)) + o
    put(lp.xr[ei, ea], c, -np.ones(len(ei)))
    o += len(ei)
    c = np.arange(len(ii)) + o
    put(1 + jj, c, np.ones(len(ii)))
    put(lp.er[jj, bb], c, np.ones(len(ii)))
    put(lp.xr[ii, aa], c, -np.ones(len(ii)))
    nb = lp.n_base
    A0 = csr_matrix((np.concatenate(v_list), (np.concatenate(r_list), np.concatenate(c_list))), shape=(nb, len(cost)))
    b0 = np.zeros(nb)
    b0[: 1 + n] = 1.0
    return kind, ci, cj, cost, A0, b0


def exact_bound(lp: PortLP, res: BoundResult, sm, ub_order: Sequence[int], *, seconds: Optional[float] = None,
                clock: Callable[[], float] = time.perf_counter, max_cols: int = 400_000,
                evaluate: Optional[Callable[[list], Optional[float]]] = None,
                ub: Optional[float] = None, max_orders: Optional[int] = None) -> BoundResult:
    """Raise ``res`` (a converged LP bound) towards the optimum by branch-and-bound.

    ``ub_order``: the incumbent order (its static-model cost is the upper bound the arcs are
    filtered with). Without ``evaluate``: returns ``res`` updated: ``lower_bound``, ``method``, and
    when the MIP finished, ``static_optimum``, ``order`` (an optimal order of the static model) and
    ``proven``. With ``evaluate`` (an order's exact travel in cells as given, inf if it blocks
    itself, None when there is no time to evaluate it) the bound is on every real plan (module
    docstring): ``order`` is the exactly cheapest order found (``order_travel`` its travel), and
    ``proven`` means that the bound is the optimum (attained by ``order``, or by the plan of
    ``ub``, a known plan's exact travel). Once no order below the static filter is left, the arcs
    are filtered again with ``ub`` (more of them, unless over ``max_cols``), so that the bound can
    rise to the plan's travel. ``ub_order`` is evaluated and excluded first (with ``max_orders``,
    only where the LP proves it a static optimum already): a search often ends on a static optimum,
    which the MIP would otherwise return again (a no-good row makes it harder to solve, though).
    ``max_orders``: evaluate at most
    this many of the MIP's orders (each no-good row makes the next MIP harder; None: until the
    bound is attained or time runs out)."""
    from scipy.sparse import csr_matrix, vstack

    t0 = clock()
    n = lp.g.n
    ub_static = float(tour_cost(np.asarray(ub_order, dtype=np.int64), *sm.arrays))
    if not res.converged or not math.isfinite(ub_static):
        return res
    sol = lp.lp.solve(math.inf if seconds is None else max(1e-3, seconds))
    if sol is None:
        return res
    parts = lp.reduced_costs(sol[1])
    L = lp.lagrangian(parts)
    known = float(ub) if ub is not None and math.isfinite(ub) else math.inf  # the best plan known (exact)

    def threshold(u: float) -> float:
        return u - L + 1e-6 * max(1.0, abs(u))

    ub_f = ub_static  # plans dearer than this on the static model are not looked for (first)
    cols = _columns(lp, parts, threshold(ub_f), max_cols)
    if cols is None:
        res.method += f"; exact stage skipped (over {max_cols} arcs within the gap)"
        return res
    kind, ci, cj, cost, A0, b0 = cols
    cuts = list(lp.cut_sets)
    excluded_orders: list[list[int]] = []  # evaluated orders, each excluded by a no-good row
    excluded = math.inf                    # the least exact travel of an excluded order
    mip_orders = 0                         # orders of the MIP evaluated
    if evaluate is not None and n >= 2 and (max_orders is None or res.lower_bound >= ub_static * (1 - 1e-9)):
        # the incumbent's order first (always when the loop goes on; else when the LP already proves
        # it a static optimum): the MIP's first answer would be that order, or a tie, again
        travel = evaluate(list(map(int, ub_order)))
        if travel is not None:
            res.orders_evaluated += 1
            excluded_orders.append(list(map(int, ub_order)))
            excluded = travel
            if travel < known:
                known, res.order, res.order_travel = travel, list(map(int, ub_order)), travel
    best = res.lower_bound
    method = res.method

    def raise_to(v: float) -> None:
        nonlocal best
        v -= 1e-9 * abs(v)
        if v > best:
            best = v
            res.history.append((res.seconds + clock() - t0, best))

    while True:
        left = math.inf if seconds is None else seconds - (clock() - t0)
        if left <= 0.01:
            method += "; exact stage: out of time"
            break
        blocks, lo, hi = [A0], [b0], [b0]
        if cuts:
            Ac = np.array(cuts)
            cross = ((kind == 0)[None, :] & Ac[:, np.maximum(cj, 0)]) | \
                    ((kind == 3)[None, :] & Ac[:, np.maximum(cj, 0)] & ~Ac[:, np.maximum(ci, 0)])
            blocks.append(csr_matrix(cross.astype(float)))
            lo.append(np.ones(len(cuts)))
            hi.append(np.full(len(cuts), np.inf))
        if excluded_orders:
            blocks.append(csr_matrix(np.array([_no_good(kind, ci, cj, o, n) for o in excluded_orders], dtype=float)))
            lo.append(np.full(len(excluded_orders), -np.inf))
            hi.append(np.full(len(excluded_orders), n - 1.0))
        limit = math.inf
        if math.isfinite(left):
            # HiGHS checks its limit only between phases: keep a margin of a quarter (and 50 ms)
            if left < 0.1:
                method += "; exact stage: out of time"
                break
            limit = max(0.01, 0.75 * left - 0.05)
        x, z, dual, infeasible = _milp(cost, vstack(blocks, format="csr"), np.concatenate(lo), np.concatenate(hi),
                                       limit)
        if dual > -math.inf:
            raise_to(min(dual, ub_f, excluded))
        if x is None:
            if not infeasible:
                method += "; branch-and-bound: out of time"
                break
            # infeasible within the filter: no order left below ub_f
            raise_to(min(ub_f, excluded))
            if evaluate is None:
                res.static_optimum, res.order, res.proven = ub_f, list(map(int, ub_order)), True
            elif known > best * (1 + ATTAIN_GAP) + 1e-9 and ub_f < known < math.inf:
                wider = _columns(lp, parts, threshold(known), max_cols)
                if wider is not None:  # look on, up to the known plan's exact travel
                    ub_f = known
                    kind, ci, cj, cost, A0, b0 = wider
                    continue
            else:
                res.proven = known <= best * (1 + ATTAIN_GAP) + 1e-9
            method += "; branch-and-bound: nothing below the incumbent"
            break
        order, cycles = _order_from(kind, ci, cj, x, n)
        if cycles:
            cuts += cycles
            continue
        z_lb = max(dual, z * (1 - MIP_REL_GAP))  # HiGHS stops within MIP_REL_GAP of its dual bound
        if res.static_optimum is None:  # the first MIP optimum: no order excluded yet
            res.static_optimum = min(z, ub_static)
        if evaluate is None:
            raise_to(min(z_lb, ub_f))
            res.order = order if z <= ub_static else list(map(int, ub_order))
            res.proven = True
            method += "; branch-and-bound: static optimum"
            break
        travel = evaluate(order)
        if travel is None:
            raise_to(min(z_lb, ub_f, excluded))
            method += "; exact stage: out of time (evaluation)"
            break
        res.orders_evaluated += 1
        mip_orders += 1
        if travel < known:
            known, res.order, res.order_travel = travel, order, travel
        excluded = min(excluded, travel)
        raise_to(min(z_lb, ub_f, excluded))
        if known <= best * (1 + ATTAIN_GAP) + 1e-9:
            res.proven = True
            k = res.orders_evaluated
            method += f"; branch-and-bound: optimum attained ({k} order{'s' if k > 1 else ''} evaluated)"
            break
        if max_orders is not None and mip_orders >= max_orders:
            k = res.orders_evaluated
            method += f"; exact stage: {k} order{'s' if k > 1 else ''} evaluated, the bound not met"
            break
        excluded_orders.append(order)
    res.lower_bound = best
    res.method = method
    res.seconds += clock() - t0
    return res
