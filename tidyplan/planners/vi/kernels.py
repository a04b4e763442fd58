"""Numba kernels of the exact value-iteration planner ``vi`` (see docs/value-iteration.md).

Everything here works in *min form*: a value is a cost-to-go, ``V(s) = min_a [c(s, a) + gamma * V(s')]``.
For ``reward="time"`` the costs are the SPEC seconds and ``gamma = 1``; for ``reward="paper"`` they
are the negated shaped rewards (``+0.01`` per move, ``-100`` per toss, ``-50`` per lift and per place).

Value layout (``n`` objects, ``P`` of them place objects, ``C = W*H`` cells): a float64 array
``V[S, C]`` with one row per *status* and one column per cell, ``S = 2**n + P * 2**(n-1)``:

- row ``D`` (``0 <= D < 2**n``) is status ``(done=D, carried=-1)``;
- row ``2**n + rank(k) * 2**(n-1) + squeeze(D, k)`` is status ``(done=D, carried=k)`` for a place
  object ``k`` not in ``D``, where ``rank(k)`` is ``k``'s index among the place objects and
  ``squeeze`` drops bit ``k`` from ``D``.

``inf`` marks a cell that is not enterable in that status (such states are unreachable) and a state
from which no plan finishes.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from tidyplan.model.mdp import step_kernel
from tidyplan.model.paths import DX, DY, heap_push_fixed, dijkstra, heap_pop, move_target

INF = np.inf


@nb.njit(cache=True, inline="always")
def status_index(done, carried, n, place_rank):
    """Row of status ``(done, carried)`` in the value array."""
    if carried < 0:
        return done
    k = carried
    low = ((done >> (k + 1)) << k) | (done & ((np.int64(1) << k) - 1))
    return (np.int64(1) << n) + place_rank[k] * (np.int64(1) << (n - 1)) + low


@nb.njit(cache=True, inline="always")
def status_of_index(row, n, place_obj):
    """Inverse of ``status_index``: (done, carried) of a row."""
    full = np.int64(1) << n
    if row < full:
        return row, np.int64(-1)
    half = np.int64(1) << (n - 1)
    r = row - full
    p = r // half
    low = r - p * half
    k = place_obj[p]
    done = ((low >> k) << (k + 1)) | (low & ((np.int64(1) << k) - 1))
    return done, k


@nb.njit(cache=True)
def layer_free(static_free, obj_cell, done, carried, out):
    """out = enterable mask of status (done, carried)."""
    out[:] = static_free
    for i in range(len(obj_cell)):
        if ((done >> i) & 1) == 0 and i != carried:
            out[obj_cell[i]] = False


@nb.njit(cache=True)
def add_exits(free, w, h, reach, target, cost, gamma, nxt, src, val, m):
    """Append (c, cost + gamma * nxt[c]) for every enterable cell c reaching ``target`` with a
    finite value to the exit list ``src``/``val`` of length ``m``; return the new length."""
    tx = target % w
    ty = target // w
    for y in range(max(0, ty - reach), min(h - 1, ty + reach) + 1):
        for x in range(max(0, tx - reach), min(w - 1, tx + reach) + 1):
            c = y * w + x
            q = cost + gamma * nxt[c]
            if free[c] and q < INF:
                src[m] = c
                val[m] = q
                m += 1
    return m


@nb.njit(cache=True)
def _layer_discounted(free, w, h, src, val, c_move, gamma, loop_value, out, hk, hv, settled):
    """Solve one layer whose moves cost ``c_move[d]`` and are discounted by ``gamma``:
    ``out[c] = min(exit(c), min_d c_move[d] + gamma * out[c + d])``, exits given as ``src``/``val``.

    Knuth's generalised Dijkstra, run backwards from the exits (moves are symmetric): valid because
    ``x -> c + gamma * x`` is monotone and never lowers a value below ``c / (1 - gamma)``, the cost
    of moving forever, which enterable cells that reach no exit but can move get (``loop_value``).
    """
    C = w * h
    n = 0
    for c in range(C):
        settled[c] = False
        out[c] = INF
    for i in range(len(src)):
        if val[i] < out[src[i]]:
            out[src[i]] = val[i]
            n = heap_push_fixed(hk, hv, n, val[i], src[i])
    while n > 0:
        k, c, n = heap_pop(hk, hv, n)
        if settled[c]:
            continue
        settled[c] = True
        x = c % w
        y = (c - x) // w
        for d in range(8):  # the move rules of paths.move_target, written out: no division per neighbour
            dx = DX[d]
            dy = DY[d]
            if x + dx < 0 or y + dy < 0 or x + dx >= w or y + dy >= h:
                continue
            t = c + dy * w + dx
            if settled[t] or not free[t]:
                continue
            if dx != 0 and dy != 0 and (not free[c + dx] or not free[c + dy * w]):
                continue
            q = c_move[d] + gamma * k
            if q < out[t]:
                out[t] = q
                n = heap_push_fixed(hk, hv, n, q, t)
    if loop_value < INF:
        for c in range(C):
            if free[c] and not settled[c]:
                for d in range(8):
                    if move_target(free, w, h, c, d) >= 0:
                        out[c] = loop_value
                        break


@nb.njit(cache=True)
def _solve_layer(free, w, h, src, val, c_move, gamma, unit, loop_value, out, parent, hk, hv, settled):
    """One layer: with ``unit > 0`` the moves cost ``MOVE_LEN * unit`` undiscounted (the time
    objective) and the layer is one call of the project's Dijkstra (``paths.dijkstra``, in cells);
    otherwise ``_layer_discounted``."""
    if unit > 0.0:
        dijkstra(free, w, h, src, val / unit, out, parent)
        for c in range(w * h):
            out[c] *= unit
    else:
        _layer_discounted(free, w, h, src, val, c_move, gamma, loop_value, out, hk, hv, settled)


@nb.njit(cache=True)
def _slip_sweeps(free, w, h, exit_v, c_move, slip, out, tgt, nleg, cells, tol, max_sweeps):
    """Expected seconds of one layer with slips, from its shortest-path solution in ``out``:
    ``out[c] = min(exit_v[c], min_a Q(c, a))`` where a move reaches its cell with probability
    1 - slip and each other legal move's cell with slip / (#others), by Gauss-Seidel sweeps
    (forward, then backward) until no value moves by more than ``tol``. ``tgt``/``nleg``/``cells``
    are scratch (C x 8, C, C). Returns the sweeps used (-1: no convergence)."""
    C = w * h
    nc = 0
    for c in range(C):
        nleg[c] = 0
        for d in range(8):
            tgt[c, d] = -1
        if not free[c] or out[c] == INF:
            continue
        cells[nc] = c
        nc += 1
        for d in range(8):
            t = move_target(free, w, h, c, d)
            if t >= 0:
                tgt[c, d] = t
                nleg[c] += 1
    for sweep in range(max_sweeps):
        delta = 0.0
        for j in range(2 * nc):
            c = cells[j] if j < nc else cells[2 * nc - 1 - j]  # forward, then backward
            best = exit_v[c]
            k = nleg[c]
            if k > 0:
                total = 0.0
                for d in range(8):
                    if tgt[c, d] >= 0:
                        total += c_move[d] + out[tgt[c, d]]
                for d in range(8):
                    t = tgt[c, d]
                    if t < 0:
                        continue
                    own = c_move[d] + out[t]
                    q = own if k == 1 else (1.0 - slip) * own + slip * (total - own) / (k - 1)
                    if q < best:
                        best = q
            if best < INF:
                diff = abs(best - out[c])
                if diff > delta:
                    delta = diff
            out[c] = best
        if delta <= tol:
            return sweep + 1
    return -1


@nb.njit(cache=True)
def _backup_layer(free, w, h, src, val, c_move, gamma, unit, loop_value, slip, tol, max_sweeps, out, parent, hk, hv,
                  settled, exit_v, tgt, nleg, cells):
    """The backup of one status layer from its exits ``src``/``val``: the shortest-path solution
    (``_solve_layer``) and, with ``slip > 0``, the expected-time sweeps from there (``_slip_sweeps``).
    Returns the sweeps used (0 without slip, -1: no convergence)."""
    _solve_layer(free, w, h, src, val, c_move, gamma, unit, loop_value, out, parent, hk, hv, settled)
    if slip == 0.0:
        return 0
    for c in range(w * h):
        exit_v[c] = INF
    for i in range(len(src)):
        if val[i] < exit_v[src[i]]:
            exit_v[src[i]] = val[i]
    return _slip_sweeps(free, w, h, exit_v, c_move, slip, out, tgt, nleg, cells, tol, max_sweeps)


@nb.njit(cache=True)
def walk_layers(static_free, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, place_rank,
                c_move, c_toss, c_lift, c_place, gamma, unit, slip, tol, max_sweeps, V):
    """Fill ``V[S, C]`` exactly, one status layer at a time in reverse topological order: the one
    layer walk of deterministic VI (``slip = 0``) and of expected-time VI under slips.

    Status only progresses: ``(D,-1) -> (D|i,-1)`` (toss), ``(D,-1) -> (D,k)`` (lift),
    ``(D,k) -> (D|k,-1)`` (place). Every successor status has a larger done mask, or the same mask
    and a carried object, so walking ``D`` downwards from the full mask and solving the carrying
    layers ``(D,k)`` before ``(D,-1)`` meets every layer after all the layers it exits into. Inside a
    layer only moves happen: a multi-source problem from its exits, solved by ``_backup_layer``.
    A handling action's cost (``c_toss``, ``c_lift``, ``c_place``) is paid once on exit (under
    ``grasp_fail`` the caller passes the expected cost of trying until the grasp holds).
    Returns (layers solved, most sweeps a layer needed; -1 if one did not converge).
    """
    n = len(obj_cell)
    C = w * h
    full = (np.int64(1) << n) - 1
    free = np.empty(C, dtype=np.bool_)
    cap = n * (2 * reach + 1) ** 2
    src = np.empty(cap, dtype=np.int64)
    val = np.empty(cap, dtype=np.float64)
    parent = np.empty(C, dtype=np.int64)
    heap_cap = 8 * C + cap + 1 if unit <= 0.0 else 1
    hk = np.empty(heap_cap, dtype=np.float64)
    hv = np.empty(heap_cap, dtype=np.int64)
    settled = np.empty(C, dtype=np.bool_)
    Cs = C if slip > 0.0 else 0  # the sweeps' scratch, only under slip
    exit_v = np.empty(Cs, dtype=np.float64)
    tgt = np.empty((Cs, 8), dtype=np.int64)
    nleg = np.empty(Cs, dtype=np.int64)
    cells = np.empty(Cs, dtype=np.int64)
    loop_value = c_move.min() / (1.0 - gamma) if gamma < 1.0 else INF
    for c in range(C):
        V[full, c] = 0.0 if static_free[c] else INF
    layers = 1
    worst = 0
    for D in range(full - 1, -1, -1):
        for k in range(n):
            if obj_toss[k] or ((D >> k) & 1) == 1:
                continue
            layer_free(static_free, obj_cell, D, k, free)
            m = add_exits(free, w, h, reach, rec_cell[obj_rec[k]], c_place, gamma, V[D | (np.int64(1) << k)],
                           src, val, 0)
            s = _backup_layer(free, w, h, src[:m], val[:m], c_move, gamma, unit, loop_value, slip, tol, max_sweeps,
                              V[status_index(D, k, n, place_rank)], parent, hk, hv, settled, exit_v, tgt, nleg, cells)
            worst = -1 if s < 0 or worst < 0 else max(worst, s)
            layers += 1
        layer_free(static_free, obj_cell, D, -1, free)
        m = 0
        for i in range(n):
            if ((D >> i) & 1) == 1:
                continue
            if obj_toss[i]:
                m = add_exits(free, w, h, reach, obj_cell[i], c_toss, gamma, V[D | (np.int64(1) << i)], src, val, m)
            else:
                m = add_exits(free, w, h, reach, obj_cell[i], c_lift, gamma, V[status_index(D, i, n, place_rank)],
                               src, val, m)
        s = _backup_layer(free, w, h, src[:m], val[:m], c_move, gamma, unit, loop_value, slip, tol, max_sweeps, V[D],
                          parent, hk, hv, settled, exit_v, tgt, nleg, cells)
        worst = -1 if s < 0 or worst < 0 else max(worst, s)
        layers += 1
    return layers, worst


@nb.njit(cache=True, inline="always")
def _action_cost(a, obj_toss, c_move, c_toss, c_lift, c_place):
    if a < 8:
        return c_move[a]
    if a == 8:
        return c_place
    return c_toss if obj_toss[a - 9] else c_lift


@nb.njit(cache=True)
def sweep(static_free, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, place_rank, place_obj,
          c_move, c_toss, c_lift, c_place, gamma, V_old, V_new):
    """One synchronous Bellman sweep over every state: ``V_new[s] = min_a c(s, a) + gamma * V_old[s']``.

    Every value read comes from ``V_old``. Terminal states are 0; a state on a cell that is not
    enterable, or without legal actions, is ``inf``. Returns the largest change ``|V_new - V_old|``
    (``inf`` where a value turned finite or infinite).
    """
    n = len(obj_cell)
    full = (np.int64(1) << n) - 1
    ox = obj_cell % w
    oy = obj_cell // w
    rx = rec_cell[obj_rec] % w
    ry = rec_cell[obj_rec] // w
    free = np.empty(w * h, dtype=np.bool_)
    err = 0.0
    for row in range(V_old.shape[0]):
        done, carried = status_of_index(row, n, place_obj)
        layer_free(static_free, obj_cell, done, carried, free)
        old_row = V_old[row]
        for y in range(h):
            for x in range(w):
                c = y * w + x
                if not free[c]:
                    best = INF
                elif done == full:
                    best = 0.0
                else:
                    best = INF
                    for d in range(8):  # the move rules of paths.move_target, written out
                        dx = DX[d]
                        dy = DY[d]
                        if x + dx < 0 or y + dy < 0 or x + dx >= w or y + dy >= h:
                            continue
                        t = c + dy * w + dx
                        if not free[t] or (dx != 0 and dy != 0 and (not free[c + dx] or not free[c + dy * w])):
                            continue
                        q = c_move[d] + gamma * old_row[t]
                        if q < best:
                            best = q
                    if carried >= 0:
                        k = carried
                        if max(abs(x - rx[k]), abs(y - ry[k])) <= reach:
                            q = c_place + gamma * V_old[done | (np.int64(1) << k), c]
                            if q < best:
                                best = q
                    else:
                        for i in range(n):
                            if ((done >> i) & 1) == 1 or max(abs(x - ox[i]), abs(y - oy[i])) > reach:
                                continue
                            if obj_toss[i]:
                                q = c_toss + gamma * V_old[done | (np.int64(1) << i), c]
                            else:
                                q = c_lift + gamma * V_old[status_index(done, i, n, place_rank), c]
                            if q < best:
                                best = q
                old = old_row[c]
                V_new[row, c] = best
                if best != old:
                    diff = INF if (best == INF or old == INF) else abs(best - old)
                    if diff > err:
                        err = diff
    return err


@nb.njit(cache=True)
def greedy_rollout(static_free, obj_at, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, s_per_cell, t_toss,
                   t_pick, start, place_rank, c_move, c_toss, c_lift, c_place, gamma, V, tie, out):
    """Follow the greedy policy of ``V`` from ``(start, 0, -1)`` until every object is done.

    In each state take the lowest action code whose ``c + gamma * V(s')`` is within ``tie`` of the
    best. Writes the actions to ``out`` and returns how many; -1 when ``out`` fills first (the
    caller sizes ``out`` so that this proves a loop), -2 when the best action's value is ``inf``.
    """
    n = len(obj_cell)
    full = (np.int64(1) << n) - 1
    cell = np.int64(start)
    done = np.int64(0)
    carried = np.int64(-1)
    q = np.empty(9 + n, dtype=np.float64)
    k = 0
    while done != full:
        if k >= len(out):
            return -1
        best = INF
        for a in range(9 + n):
            c2, d2, k2, sec = step_kernel(static_free, obj_at, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach,
                                          s_per_cell, t_toss, t_pick, cell, done, carried, a)
            q[a] = INF
            if sec >= 0.0:
                q[a] = _action_cost(a, obj_toss, c_move, c_toss, c_lift, c_place) + gamma * V[
                    status_index(d2, k2, n, place_rank), c2]
                if q[a] < best:
                    best = q[a]
        if best == INF:
            return -2
        for a in range(9 + n):
            if q[a] <= best + tie:
                cell, done, carried, _ = step_kernel(static_free, obj_at, obj_cell, obj_toss, obj_rec, rec_cell, w, h,
                                                     reach, s_per_cell, t_toss, t_pick, cell, done, carried, a)
                out[k] = a
                k += 1
                break
    return k
