"""Exact expected-time values of the stochastic model (``slip``, ``grasp_fail``; docs/dynamics.md).

The status layers still form a DAG: a slip only moves the robot inside its layer, and a failed
grasp returns to the same state, so a pick that is tried until it works costs ``t / (1 - g)`` in
expectation and leads to the same next layer. Within a layer the moves are no longer a shortest
path problem; each layer is a small stochastic-shortest-path problem, solved by Gauss-Seidel
value iteration from the deterministic layer values until no value moves by more than ``tol``
seconds. (Costs are positive and every improper policy costs infinity, so value iteration
converges from any start.) ``toss_miss`` relocates objects, which the (cell, done, carried)
state cannot express: such scenarios are refused.
"""

from __future__ import annotations

import time
from typing import Optional, Union

import numba as nb
import numpy as np

from tidyplan.model.dynamics import outcomes
from tidyplan.model.mdp import CleanupMDP, State
from tidyplan.model.observation import EpisodeView, as_state
from tidyplan.planners.base import Budget
from tidyplan.errors import PlannerRefusedError, TidyplanError
from tidyplan.model.paths import DX, DY, MOVE_LEN, dijkstra
import tidyplan.planners.vi.kernels as K
from tidyplan.planners.vi.planner import ValueTable, place_arrays, check_size, n_statuses

INF = np.inf


@nb.njit(cache=True)
def _exit_values(free, w, h, reach, C, src, val, m, out):
    for c in range(C):
        out[c] = INF
    for i in range(m):
        if val[i] < out[src[i]]:
            out[src[i]] = val[i]


@nb.njit(cache=True)
def _slip_layer(free, w, h, exit_v, c_move, unit, slip, out, parent, tol, max_sweeps):
    """Solve one layer with slips: ``out[c] = min(exit_v[c], min_a Q(c, a))`` where a move
    reaches its cell with probability 1 - slip and each other legal move's cell with
    slip / (#others). Starts from the deterministic solution; returns the sweeps used (-1: no
    convergence)."""
    C = w * h
    # deterministic start: shortest paths from the exits
    m = 0
    for c in range(C):
        if exit_v[c] < INF:
            m += 1
    src = np.empty(m, dtype=np.int64)
    val = np.empty(m, dtype=np.float64)
    m = 0
    for c in range(C):
        if exit_v[c] < INF:
            src[m] = c
            val[m] = exit_v[c] / unit
            m += 1
    dijkstra(free, w, h, src, val, out, parent)
    for c in range(C):
        out[c] *= unit
    if slip == 0.0:
        return 0
    # legal move targets per cell
    tgt = np.full((C, 8), -1, dtype=np.int64)
    nleg = np.zeros(C, dtype=np.int64)
    cells = np.empty(C, dtype=np.int64)
    nc = 0
    for c in range(C):
        if not free[c] or out[c] == INF:
            continue
        cells[nc] = c
        nc += 1
        x = c % w
        y = c // w
        for d in range(8):
            nx = x + DX[d]
            ny = y + DY[d]
            if nx < 0 or ny < 0 or nx >= w or ny >= h:
                continue
            t = ny * w + nx
            if not free[t]:
                continue
            if DX[d] != 0 and DY[d] != 0 and (not free[y * w + nx] or not free[ny * w + x]):
                continue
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
def solve_stochastic(static_free, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, place_rank, s_per_cell,
                     t_toss, t_pick, slip, grasp_fail, tol, max_sweeps, V):
    """Fill ``V[S, C]`` with expected seconds to finish, layer by layer (see ``vi_kernels``).
    Returns the largest number of sweeps any layer needed (-1 if some layer did not converge)."""
    n = len(obj_cell)
    C = w * h
    full = (np.int64(1) << n) - 1
    free = np.empty(C, dtype=np.bool_)
    cap = n * (2 * reach + 1) ** 2
    src = np.empty(cap, dtype=np.int64)
    val = np.empty(cap, dtype=np.float64)
    parent = np.empty(C, dtype=np.int64)
    exit_v = np.empty(C, dtype=np.float64)
    c_move = np.empty(8)
    for d in range(8):
        c_move[d] = (1.0 if d % 2 == 0 else np.sqrt(2.0)) * s_per_cell
    c_grasp_toss = t_toss / (1.0 - grasp_fail)
    c_grasp_lift = t_pick / (1.0 - grasp_fail)
    for c in range(C):
        V[full, c] = 0.0 if static_free[c] else INF
    worst = 0
    for D in range(full - 1, -1, -1):
        for k in range(n):
            if obj_toss[k] or ((D >> k) & 1) == 1:
                continue
            K.layer_free(static_free, obj_cell, D, k, free)
            m = K.add_exits(free, w, h, reach, rec_cell[obj_rec[k]], t_pick, 1.0, V[D | (np.int64(1) << k)],
                             src, val, 0)
            _exit_values(free, w, h, reach, C, src, val, m, exit_v)
            s = _slip_layer(free, w, h, exit_v, c_move, s_per_cell, slip, V[K.status_index(D, k, n, place_rank)],
                            parent, tol, max_sweeps)
            worst = -1 if s < 0 or worst < 0 else max(worst, s)
        K.layer_free(static_free, obj_cell, D, -1, free)
        m = 0
        for i in range(n):
            if ((D >> i) & 1) == 1:
                continue
            if obj_toss[i]:
                m = K.add_exits(free, w, h, reach, obj_cell[i], c_grasp_toss, 1.0, V[D | (np.int64(1) << i)],
                                 src, val, m)
            else:
                m = K.add_exits(free, w, h, reach, obj_cell[i], c_grasp_lift, 1.0,
                                 V[K.status_index(D, i, n, place_rank)], src, val, m)
        _exit_values(free, w, h, reach, C, src, val, m, exit_v)
        s = _slip_layer(free, w, h, exit_v, c_move, s_per_cell, slip, V[D], parent, tol, max_sweeps)
        worst = -1 if s < 0 or worst < 0 else max(worst, s)
    return worst


def solve_expected_values(mdp, *, tol: float = 1e-10, max_sweeps: int = 200_000, max_memory: float = 2e9) -> ValueTable:
    """Expected-time values of every state under the scenario's slip and grasp_fail."""
    world = mdp.world
    dyn = mdp.dynamics
    if dyn.toss_miss > 0:
        raise PlannerRefusedError(
            "vi: toss_miss relocates objects, which the (cell, done, carried) state cannot express, so no exact "
            "solution is computed; use 'mcts', 'ordering' or 'greedy' (they re-plan in closed loop)")
    _, nbytes = check_size(world, "layered", max_memory)
    t0 = time.perf_counter()
    place_rank, place_obj = place_arrays(world)
    V = np.empty((n_statuses(world.n_objects, len(place_obj)), world.n_cells))
    w = world
    sweeps = solve_stochastic(w.static_free, w.obj_cell, w.obj_toss, w.obj_rec, w.rec_cell, np.int64(w.width),
                              np.int64(w.height), np.int64(w.reach), place_rank, float(w.s_per_cell), float(w.t_toss),
                              float(w.t_pick), float(dyn.slip), float(dyn.grasp_fail), float(tol), np.int64(max_sweeps), V)
    if sweeps < 0:
        raise TidyplanError(f"vi: a layer did not converge within {max_sweeps} sweeps (slip {dyn.slip})")
    costs = (MOVE_LEN * w.s_per_cell, float(w.t_toss), float(w.t_pick), float(w.t_pick))
    return ValueTable(V, w.n_objects, "time", "stochastic", 1.0, place_rank, costs, sweeps, 0,
                      time.perf_counter() - t0, nbytes)


class ExpectedTimeController:
    """Closed-loop policy (a ``tidyplan.planners.policy.Controller``) of the exact expected-time
    values: in each state the action with the least expected seconds-to-go (ties: lowest action
    code within 1e-9 s). The values are solved before the episode, so no decision re-plans
    (``replans`` stays 0); ``plan_s`` is the seconds spent choosing actions."""

    optimal = True

    def __init__(self, mdp: CleanupMDP, table: ValueTable):
        self.mdp = mdp
        self.table = table
        self.expected_t_total = table.value(mdp.initial_state)
        self.plan_s = 0.0
        self.replans = 0

    def q(self, s: State, a: int) -> float:
        return sum(p * (sec + self.table.value(s2)) for p, s2, sec in outcomes(self.mdp, s, a))

    def act(self, view: Union[EpisodeView, State], budget: Optional[Budget] = None) -> int:
        """The least-expected-time action in ``view``'s state (``budget`` is not needed: the
        values are exact)."""
        t0 = time.perf_counter()
        s = as_state(view)
        best_a, best_q = -1, INF
        for a in self.mdp.legal_actions(s):
            q = self.q(s, int(a))
            if q < best_q - 1e-9:
                best_a, best_q = int(a), q
        self.plan_s += time.perf_counter() - t0
        if best_a < 0 or best_q == INF:
            raise TidyplanError(f"vi: no action finishes from state {s}")
        return best_a

    def notify(self, deviated: bool) -> None:
        """Nothing to do: the values cover every state."""
