"""The one simulator: replay a plan of primitive actions and compute its time (SPEC section 4).

Every figure tidyplan reports is the ``t_total`` of a replay here, never a planner's own estimate.
The replay keeps a per-object status array (not a bitmask), so it judges plans of any size, and it
checks every action against the rules independently of the MDP kernels.

The judge is strict about what a plan is (``tidyplan.model.actions.plan_codes``, the one rule of
what an action code is): a 1-D sequence of integer codes in ``0..MAX_CODE`` (a float code is
refused, never truncated: ``9.7`` is not ``pick(0)``, and even an integral ``9.0`` is refused,
so that a planner's float arithmetic cannot slip through; convert with ``dtype=np.int64``; a bool,
a negative code, a uint64 code above int64 and a 2-D array are refused too), and a plan ends when
its last object is done: any action after that is refused, not charged. An empty plan is an
empty plan whatever its dtype.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import numba as nb
import numpy as np

from tidyplan.model.actions import action_name, plan_codes
from tidyplan.errors import InvalidPlanError
from tidyplan.model.paths import SQRT2, move_target
from tidyplan.model.world import World

#: Why the replay refused an action, by the reason code ``_replay`` returns (the MDP's step kernel
#: reports the same codes as ``-seconds``).
REASONS = {
    1: "move leaves the grid, enters a blocked cell or cuts a corner",
    2: "place while the gripper is empty",
    3: "place while the carried object's receptacle is not reached",
    4: "pick of an object index that does not exist",
    5: "pick while already carrying an object",
    6: "pick of an object that is not on the floor",
    7: "pick of an object that is not reached",
    8: "unknown action code",
    9: "action after every object is done (the plan is complete before it)",
}


@nb.njit(cache=True)
def _replay(actions, static_free, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, start):
    n = len(obj_cell)
    free = static_free.copy()
    for i in range(n):
        free[obj_cell[i]] = False
    status = np.zeros(n, dtype=np.int8)  # 0 floor, 1 carried, 2 done
    path = np.empty(len(actions) + 1, dtype=np.int64)
    path[0] = start
    npath = 1
    cell = start
    carried = -1
    counts = np.zeros(5, dtype=np.int64)  # orth, diag, toss, pick, place
    # the trajectory: the state after k actions and the kind of action k (K_* codes)
    cells = np.empty(len(actions) + 1, dtype=np.int64)
    held = np.empty(len(actions) + 1, dtype=np.int64)
    kind = np.empty(len(actions), dtype=np.int8)
    off = np.full(n, len(actions) + 1, dtype=np.int64)
    cells[0] = start
    held[0] = -1
    n_done = 0
    for k in range(len(actions)):
        if n_done == n:
            return counts, path[:npath], k, 9, cells, held, kind, off
        a = actions[k]
        if a < 0:
            return counts, path[:npath], k, 8, cells, held, kind, off
        if a < 8:
            t = move_target(free, w, h, cell, a)
            if t < 0:
                return counts, path[:npath], k, 1, cells, held, kind, off
            if a % 2 == 0:
                counts[0] += 1
                kind[k] = 0
            else:
                counts[1] += 1
                kind[k] = 1
            cell = t
            path[npath] = t
            npath += 1
        elif a == 8:
            if carried < 0:
                return counts, path[:npath], k, 2, cells, held, kind, off
            rc = rec_cell[obj_rec[carried]]
            if max(abs(cell % w - rc % w), abs(cell // w - rc // w)) > reach:
                return counts, path[:npath], k, 3, cells, held, kind, off
            status[carried] = 2
            n_done += 1
            carried = -1
            counts[4] += 1
            kind[k] = 4
        else:
            i = a - 9
            if i >= n:
                return counts, path[:npath], k, 4, cells, held, kind, off
            if carried >= 0:
                return counts, path[:npath], k, 5, cells, held, kind, off
            if status[i] != 0:
                return counts, path[:npath], k, 6, cells, held, kind, off
            oc = obj_cell[i]
            if max(abs(cell % w - oc % w), abs(cell // w - oc // w)) > reach:
                return counts, path[:npath], k, 7, cells, held, kind, off
            free[oc] = True
            off[i] = k + 1
            if obj_toss[i]:
                status[i] = 2
                n_done += 1
                counts[2] += 1
                kind[k] = 2
            else:
                status[i] = 1
                carried = i
                counts[3] += 1
                kind[k] = 3
        cells[k + 1] = cell
        held[k + 1] = carried
    left = 0
    for i in range(n):
        if status[i] != 2:
            left += 1
    return counts, path[:npath], -1, left, cells, held, kind, off


#: Trajectory.kind codes: orthogonal move, diagonal move, toss, pick (lift), place.
K_ORTH, K_DIAG, K_TOSS, K_PICK, K_PLACE = range(5)


@dataclass(frozen=True)
class Trajectory:
    """The replay step by step (what viz draws): the state after ``k`` actions, k = 0..N, for the
    N actions replayed (the valid prefix of an invalid plan), and the seconds of each action."""

    cell: np.ndarray          # int64[N+1]: robot cell after k actions
    carried: np.ndarray       # int64[N+1]: carried object after k actions (-1: none)
    kind: np.ndarray          # int8[N]: K_ORTH, K_DIAG, K_TOSS, K_PICK or K_PLACE
    seconds: np.ndarray       # float64[N]: duration of action k
    off_floor_at: np.ndarray  # int64[n]: k from which object i is off the floor (N+1: never)

    @property
    def end(self) -> np.ndarray:
        """float64[N]: the end time of action k, seconds from the start (summed in order)."""
        return np.cumsum(self.seconds)


@dataclass(frozen=True)
class Result:
    """A replayed plan: times in seconds, path length in metres, the robot's cell path."""

    t_total: float
    t_travel: float
    t_handling: float
    path_length_m: float
    n_actions: int
    path: np.ndarray = field(repr=False)
    valid: bool = True
    reason: str = ""
    trajectory: Optional[Trajectory] = field(default=None, repr=False, compare=False)


def _n_entries(actions) -> int:
    """How many entries a refused plan has (0 when it is not even an array)."""
    try:
        return int(np.size(actions))
    except (ValueError, TypeError):
        return 0


def simulate(world: World, actions: Sequence[int] | np.ndarray, *, strict: bool = True, planner: str = "") -> Result:
    """Replay ``actions`` from the start; raise ``InvalidPlanError`` on an illegal action, a
    non-integer action code, an action after the last object is done or an unfinished plan
    (``strict=False`` returns ``valid=False`` with the reason and the times of the valid prefix)."""
    acts, dtype_step, dtype_reason, shown = plan_codes(actions)
    if dtype_step >= 0 and strict:
        raise InvalidPlanError(dtype_step, shown, dtype_reason, planner)
    counts, path, bad_step, code, cells, held, kind, off = _replay(
        acts, world.static_free, world.obj_cell, world.obj_toss, world.obj_rec, world.rec_cell,
        np.int64(world.width), np.int64(world.height), np.int64(world.reach), np.int64(world.start),
    )
    orth, diag, n_toss, n_pick, n_place = (int(v) for v in counts)
    n_done = len(acts) if bad_step < 0 else int(bad_step)
    kind = kind[:n_done]
    seconds = np.array([world.s_per_cell, world.s_per_cell * SQRT2, world.t_toss, world.t_pick, world.t_pick],
                       dtype=np.float64)[kind]
    off = np.where(off > n_done + 1, n_done + 1, off)
    trajectory = Trajectory(cells[:n_done + 1], held[:n_done + 1], kind, seconds, off)
    length_cells = orth + diag * SQRT2
    t_travel = world.s_per_cell * length_cells
    t_handling = n_toss * world.t_toss + (n_pick + n_place) * world.t_pick
    reason = ""
    if bad_step >= 0:
        reason = REASONS.get(int(code), "illegal action")
        if strict:
            raise InvalidPlanError(int(bad_step), action_name(int(acts[bad_step])), reason + f" (robot at {list(world.xy(path[-1]))})", planner)
    elif dtype_step >= 0:  # strict=False: the integral prefix replayed cleanly up to the bad code
        reason = dtype_reason
    elif code > 0:
        reason = f"plan ends with {int(code)} object(s) not done"
        if strict:
            raise InvalidPlanError(len(acts), "end of plan", reason, planner)
    return Result(
        t_total=t_travel + t_handling,
        t_travel=t_travel,
        t_handling=t_handling,
        path_length_m=length_cells * world.scenario.cell_m,
        n_actions=len(acts) if dtype_step < 0 else _n_entries(actions),
        path=path,
        valid=not reason,
        reason=reason,
        trajectory=trajectory,
    )
