"""``vi``: exact value iteration on the canonical model (docs/value-iteration.md).

``reward="time"`` solves the undiscounted stochastic-shortest-path problem in seconds: the greedy
policy of the converged values is time-optimal and the plan is marked ``optimal=True``.
``reward="paper"`` solves the seed paper's shaped, discounted reward on the same model, so its
plan's time can be compared with the optimum.

``method="layered"`` (default) solves the DAG of status layers exactly, one grid Dijkstra per layer;
``method="sweep"`` runs plain synchronous Bellman sweeps over the whole state space, for comparison.

Other planners and their tests get the exact cost-to-go from ``solve_values``::

    table = solve_values(mdp)                  # reward="time", method="layered"
    table.value(mdp.initial_state)             # optimal seconds from the start
    table.values.ravel()[table.index(s)]       # the same lookup through the flat slot of state s
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Optional

import numpy as np

from tidyplan.errors import PlannerRefusedError, TidyplanError
from tidyplan.model.mdp import CleanupMDP
from tidyplan.model.paths import MOVE_LEN
import tidyplan.planners.params as P
import tidyplan.planners.vi.kernels as K
from tidyplan.planners.base import Budget, Plan, Planner, register_planner
from tidyplan.planners.vi.values import (SUGGEST, ValueTable, check_size, estimate_size, n_statuses, place_arrays,
                                         rollout_cap)

if TYPE_CHECKING:  # pragma: no cover
    from tidyplan.planners.vi.stochastic import ExpectedTimeController

REWARDS = ("time", "paper")
METHODS = ("layered", "sweep")
#: The seed paper's shaped rewards on the canonical model (items block, so its penalties for
#: driving over items cannot arise).
PAPER_REWARDS = {"move": -0.01, "toss": 100.0, "lift": 50.0, "place": 50.0}
#: Two actions whose backed-up values differ by at most this much are a tie; the lowest code wins.
TIE_TOL = 1e-9
#: Sweeps of ``method="sweep"`` with ``reward="time"`` stop once no value changes by more than this.
TIME_SWEEP_TOL = 1e-9
MAX_PAPER_SWEEPS = 100_000
def _costs(world, reward: str) -> tuple:
    if reward == "time":
        return (MOVE_LEN * world.s_per_cell, float(world.t_toss), float(world.t_pick), float(world.t_pick))
    r = PAPER_REWARDS
    return (np.full(8, -r["move"]), -r["toss"], -r["lift"], -r["place"])


def _check_params(reward: str, method: str, gamma: float, tol: float) -> None:
    if reward not in REWARDS:
        raise TidyplanError(f"vi: reward must be one of {', '.join(REWARDS)}; got {reward!r}")
    if method not in METHODS:
        raise TidyplanError(f"vi: method must be one of {', '.join(METHODS)}; got {method!r}")
    if not 0.0 < gamma <= 1.0:
        raise TidyplanError(f"vi: gamma must be in (0, 1]; got {gamma!r}")
    if reward == "paper" and method == "sweep" and gamma >= 1.0:
        raise TidyplanError("vi: method='sweep' with reward='paper' needs gamma < 1 to converge; use method='layered'")
    if not tol > 0.0:
        raise TidyplanError(f"vi: tol must be positive; got {tol!r}")


def solve_values(mdp, *, reward: str = "time", method: str = "layered", gamma: float = 0.9, tol: float = 1e-3,
                 max_memory: float = 2e9) -> ValueTable:
    """Solve the values of every state of ``mdp`` (a ``CleanupMDP``); see ``ValueTable``.

    ``reward="time"`` ignores ``gamma`` and ``tol`` (undiscounted; ``layered`` is exact, ``sweep``
    stops when no value moves by more than 1e-9). ``reward="paper"`` discounts by ``gamma``; its
    ``sweep`` stops when ``max |U - U_prev| <= tol``, its ``layered`` solve is exact.
    Raises ``PlannerRefusedError`` before allocating when the instance does not fit (``check_size``).
    """
    _check_params(reward, method, gamma, tol)
    world = mdp.world
    _, nbytes = check_size(world, method, max_memory)
    t0 = time.perf_counter()
    n, C = world.n_objects, world.n_cells
    place_rank, place_obj = place_arrays(world)
    S = n_statuses(n, len(place_obj))
    g = 1.0 if reward == "time" else float(gamma)
    costs = _costs(world, reward)
    try:
        V = np.empty((S, C), dtype=np.float64)
        V_old = np.empty((S, C), dtype=np.float64) if method == "sweep" else None
    except MemoryError:
        raise PlannerRefusedError(f"vi: could not allocate {nbytes:,} bytes for {S * C:,} states; {SUGGEST}") from None
    w = world
    sweeps = layers = 0
    if method == "layered":
        # time: moves cost MOVE_LEN * s_per_cell, undiscounted, so each layer is one paths.dijkstra call
        unit = float(w.s_per_cell) if reward == "time" else 0.0
        layers, _ = K.walk_layers(w.static_free, w.obj_cell, w.obj_toss, w.obj_rec, w.rec_cell, np.int64(w.width),
                                  np.int64(w.height), np.int64(w.reach), place_rank, *costs, g, unit, 0.0, 0.0,
                                  np.int64(0), V)
    else:
        # time: start from +inf (Bellman-Ford: exact after finitely many sweeps, dead ends stay inf);
        # paper: start from 0, as the seed does.
        V_old.fill(np.inf if reward == "time" else 0.0)
        stop = TIME_SWEEP_TOL if reward == "time" else tol
        max_sweeps = rollout_cap(world) + 2 if reward == "time" else MAX_PAPER_SWEEPS
        while True:
            err = K.sweep(w.static_free, w.obj_cell, w.obj_toss, w.obj_rec, w.rec_cell, np.int64(w.width),
                          np.int64(w.height), np.int64(w.reach), place_rank, place_obj, *costs, g, V_old, V)
            sweeps += 1
            if err <= stop:
                break
            if sweeps >= max_sweeps:
                raise TidyplanError(f"vi: method='sweep' did not converge in {sweeps} sweeps (last change {err:g})")
            V, V_old = V_old, V
        del V_old
    return ValueTable(V, n, reward, method, g, place_rank, costs, sweeps, layers,
                      time.perf_counter() - t0, nbytes)


def greedy_actions(mdp, table: ValueTable) -> np.ndarray:
    """Primitive actions of the greedy policy of ``table`` from the initial state.

    In each state the lowest action code whose backed-up value is within ``TIE_TOL`` of the best
    (moves N..NW, then place, then pick(i) by index). Raises ``TidyplanError`` when no plan finishes
    from the start, or when the policy loops (possible only for ``reward="paper"`` values from
    ``sweep``, or where the discount makes far rewards differ by less than ``TIE_TOL``).
    """
    world = mdp.world
    out = np.empty(rollout_cap(world), dtype=np.int64)
    k = K.greedy_rollout(*mdp.kernel_args, np.int64(world.start), table.place_rank, *table.costs, table.gamma,
                         table.values, TIE_TOL, out)
    if k == -2:
        raise TidyplanError("vi: no plan finishes from the start state (is the scenario feasible?)")
    if k == -1:
        raise TidyplanError(
            f"vi: the greedy policy of the {table.reward!r} values did not finish within {len(out)} actions, "
            "so it revisits a state and loops; with reward='paper' the discount can make rewards far away "
            "indistinguishable; use reward='time', method='layered' or a larger gamma"
        )
    return out[:k].copy()


# ----------------------------------------------------------------------------- planner
@register_planner("vi")
@dataclass
class ValueIterationPlanner(Planner):
    """Exact value iteration over the whole state space (cells x object statuses).

    Parameters:
        reward: "time" (seconds, undiscounted; the plan is time-optimal) or "paper" (the seed
            paper's shaped reward: -0.01 per move, +100 toss, +50 lift, +50 place, discounted).
        method: "layered" (exact DAG-of-layers solve, one grid Dijkstra per status layer) or
            "sweep" (synchronous Bellman sweeps over all states, for comparison).
        gamma: discount of reward="paper" (ignored for "time").
        tol: reward="paper", method="sweep" stops when max |U - U_prev| <= tol.
        max_memory: bytes; larger instances are refused up front with PlannerRefusedError.

    The budget is ignored: the solve is exact and its size is known before it starts.

    Example::

        plan = tp.make_planner("vi").plan(mdp)
        assert abs(tp.simulate(mdp.world, plan.actions).t_total - plan.stats["value"]) < 1e-6
    """

    reward: str = P.choice("time", *REWARDS)
    method: str = P.choice("layered", *METHODS)
    gamma: float = P.number(0.9, 0, 1, open_lo=True)
    tol: float = P.number(1e-3, 0, open_lo=True)
    max_memory: float = P.number(2e9, 0, open_lo=True)

    iteration_means: ClassVar[str] = ("nothing: vi ignores the budget (its exact solve has a size known up front, "
                                      "refused beyond max_memory)")

    def __post_init__(self) -> None:  # the ranges are checked first (Planner); then the one cross-field rule
        _check_params(self.reward, self.method, self.gamma, self.tol)

    def plan(self, mdp: CleanupMDP, budget: Optional[Budget] = None) -> Plan:
        t0 = time.perf_counter()
        table = solve_values(mdp, reward=self.reward, method=self.method, gamma=self.gamma, tol=self.tol,
                             max_memory=self.max_memory)
        actions = greedy_actions(mdp, table)
        v0 = table.value(mdp.initial_state)
        time_obj = self.reward == "time"
        stats = {
            "reward": self.reward,
            "method": self.method,
            # time: optimal seconds from the start; paper: the discounted shaped return U(start).
            "value": v0 if time_obj else -v0,
            "states": table.states,
            "bytes": table.bytes,
            "solve_s": table.solve_s,
            "sweeps": table.sweeps,
            "layers": table.layers,
            "wall_s": time.perf_counter() - t0,
        }
        if not time_obj:
            stats["gamma"] = table.gamma
        else:  # the converged values are the optimum: the certified bound is the plan's own time
            stats.update(lower_bound=v0, gap_to_lower_bound=0.0, lower_bound_method="proven optimal (value iteration)")
        return Plan(actions, planner=self.name, optimal=time_obj, stats=stats)

    def controller(self, mdp: CleanupMDP, budget: Optional[Budget] = None) -> "ExpectedTimeController":
        """Closed-loop policy under the scenario's dynamics: greedy in the exact expected-time
        values (solved once per instance; docs/dynamics.md)."""
        from tidyplan.planners.vi.stochastic import ExpectedTimeController, solve_expected_values

        if self.reward != "time":
            raise PlannerRefusedError("vi: under stochastic dynamics only reward='time' (expected seconds) is solved")
        table = mdp.cache.get("vi_expected")
        if table is None:
            table = mdp.cache["vi_expected"] = solve_expected_values(mdp, max_memory=self.max_memory)
        return ExpectedTimeController(mdp, table)


__all__ = ["ValueIterationPlanner", "ValueTable", "solve_values", "greedy_actions", "estimate_size", "check_size",
           "n_statuses", "PAPER_REWARDS", "TIE_TOL"]
