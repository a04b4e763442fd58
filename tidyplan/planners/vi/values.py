"""The value table of ``vi`` and its size: what both the deterministic solve (``vi.planner``) and
the expected-time solve (``vi.stochastic``) allocate, estimated and refused before allocating.

Its own module so that ``vi.stochastic`` need not import ``vi.planner`` (which imports it lazily
for ``controller``): no import circle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tidyplan.errors import PlannerRefusedError
from tidyplan.model.limits import available_memory, vi_states, vi_statuses
from tidyplan.model.mdp import MAX_MASK_OBJECTS, State
import tidyplan.planners.vi.kernels as K

#: What to use instead when the state space does not fit.
SUGGEST = ("use a planner that does not enumerate the state space: 'rtdp' (exact on the states it "
           "visits), 'mcts' or 'ordering'")


# ----------------------------------------------------------------------------- sizes
#: Statuses VI stores (``tidyplan.model.limits.vi_statuses``, the one state count).
n_statuses = vi_statuses


def estimate_size(world, method: str = "layered") -> tuple[int, int]:
    """(states, bytes) that ``solve_values`` would allocate on ``world``, computed before allocating.

    states = cells x statuses; bytes = the float64 value array (two for ``sweep``) plus the per-layer
    workspace and the plan buffer. Python integers, so it never overflows.
    """
    C = world.n_cells
    states = vi_states(world)
    arrays = 2 if method == "sweep" else 1
    workspace = 9 * C * 16 + C * (8 + 2)  # heap keys + values, init, free/settled masks
    plan_buf = 8 * rollout_cap(world)
    return states, arrays * 8 * states + workspace + plan_buf


def rollout_cap(world) -> int:
    """Longest plan without a repeated state: each of the n_toss + 2*n_place + 1 statuses along a
    plan holds at most C cells. A greedy rollout that runs longer has looped."""
    n_place = world.n_objects - int(np.count_nonzero(world.obj_toss))
    return (world.n_objects + n_place + 1) * world.n_cells


def check_size(world, method: str = "layered", max_memory: float = 2e9) -> tuple[int, int]:
    """Refuse (``PlannerRefusedError``) an instance VI cannot hold; else return (states, bytes).

    Refused: more than 62 objects (done masks are int64), an estimate over ``max_memory``, or one
    over the memory the machine has available now (so the OOM killer never gets the process).
    """
    n = world.n_objects
    if n > MAX_MASK_OBJECTS:
        raise PlannerRefusedError(
            f"vi: {n} objects; value iteration stores done masks as int64 and takes at most "
            f"{MAX_MASK_OBJECTS} objects (and far fewer fit in memory); {SUGGEST}"
        )
    states, nbytes = estimate_size(world, method)
    limit, why = float(max_memory), f"max_memory={max_memory:.3g} bytes"
    avail = available_memory()
    if avail is not None and avail < limit:
        limit, why = float(avail), f"the {avail / 1e9:.2f} GB of memory available now"
    if nbytes > limit:
        n_place = n - int(np.count_nonzero(world.obj_toss))
        raise PlannerRefusedError(
            f"vi: the state space has {states:,} states ({world.n_cells:,} cells x "
            f"{n_statuses(n, n_place):,} object statuses) and needs about {nbytes / 1e9:.2f} GB "
            f"({nbytes:,} bytes), over {why}; {SUGGEST}, or raise max_memory"
        )
    return states, nbytes


# ----------------------------------------------------------------------------- values
@dataclass(frozen=True, eq=False)
class ValueTable:
    """Converged values of one instance, in min form (cost-to-go).

    Attributes:
        values: float64[S, C]: row = object status (``status_row``), column = robot cell. For
            ``reward="time"`` the optimal seconds to finish; for ``reward="paper"`` the negated
            discounted return. ``inf``: unreachable (cell not enterable) or no plan finishes.
        reward, method, gamma: what was solved (``gamma`` is 1.0 for ``reward="time"``).
        place_rank: int64[n], index of each place object among the place objects (-1 for toss).
        costs: (c_move float64[8], c_toss, c_lift, c_place), the per-action costs used.
        sweeps: Bellman sweeps run (0 for ``layered``); layers: status layers solved (``layered``).
        solve_s: wall seconds of the solve; bytes: the size estimate checked before allocating.
    """

    values: np.ndarray
    n_objects: int
    reward: str
    method: str
    gamma: float
    place_rank: np.ndarray
    costs: tuple
    sweeps: int
    layers: int
    solve_s: float
    bytes: int

    @property
    def states(self) -> int:
        return int(self.values.size)

    def status_row(self, done: int, carried: int) -> int:
        """Row of status (done mask, carried object or -1)."""
        return int(K.status_index(np.int64(done), np.int64(carried), self.n_objects, self.place_rank))

    def index(self, s: State) -> int:
        """Flat slot of state ``s`` in ``values.ravel()``."""
        return self.status_row(s.done, s.carried) * self.values.shape[1] + int(s.cell)

    def value(self, s: State) -> float:
        """Value of state ``s`` (seconds to finish for ``reward="time"``)."""
        return float(self.values[self.status_row(s.done, s.carried), int(s.cell)])


def place_arrays(world) -> tuple[np.ndarray, np.ndarray]:
    place_obj = np.flatnonzero(~world.obj_toss).astype(np.int64)
    place_rank = np.full(world.n_objects, -1, dtype=np.int64)
    place_rank[place_obj] = np.arange(len(place_obj))
    return place_rank, place_obj


__all__ = ["SUGGEST", "ValueTable", "check_size", "estimate_size", "n_statuses", "place_arrays", "rollout_cap"]
