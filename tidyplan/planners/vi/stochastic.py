"""Exact expected-time values of the stochastic model (``slip``, ``grasp_fail``; docs/dynamics.md).

The status layers still form a DAG: a slip only moves the robot inside its layer, and a failed
grasp returns to the same state, so a pick that is tried until it works costs ``t / (1 - g)`` in
expectation and leads to the same next layer. Within a layer the moves are no longer a shortest
path problem; each layer is a small stochastic-shortest-path problem, solved by Gauss-Seidel
value iteration from the deterministic layer values until no value moves by more than ``tol``
seconds: the same layer walk as deterministic VI (``kernels.walk_layers``) with the sweeps as
each layer's backup. (Costs are positive and every improper policy costs infinity, so value iteration
converges from any start.) ``toss_miss`` relocates objects, which the (cell, done, carried)
state cannot express: such scenarios are refused.
"""

from __future__ import annotations

import time
from typing import Optional, Union

import numpy as np

from tidyplan.model.dynamics import outcomes
from tidyplan.model.mdp import CleanupMDP, State
from tidyplan.model.observation import EpisodeView, as_state
from tidyplan.planners.base import Budget
from tidyplan.errors import PlannerRefusedError, TidyplanError
from tidyplan.model.paths import MOVE_LEN
import tidyplan.planners.vi.kernels as K
from tidyplan.planners.vi.values import ValueTable, place_arrays, check_size, n_statuses

INF = np.inf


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
    hold = 1.0 - float(dyn.grasp_fail)  # a pick is tried until it holds: 1 / (1 - grasp_fail) tries expected
    _, sweeps = K.walk_layers(w.static_free, w.obj_cell, w.obj_toss, w.obj_rec, w.rec_cell, np.int64(w.width),
                              np.int64(w.height), np.int64(w.reach), place_rank, MOVE_LEN * float(w.s_per_cell),
                              float(w.t_toss) / hold, float(w.t_pick) / hold, float(w.t_pick), 1.0,
                              float(w.s_per_cell), float(dyn.slip), float(tol), np.int64(max_sweeps), V)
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
