"""The generative cleanup MDP (SPEC sections 1-4) with numba-jitted transitions.

A state is three integers: the robot's cell ``y*W + x``, a bitmask of done objects and the carried
object (-1 for none). ``step`` is deterministic and returns the elapsed seconds, which is the cost
every planner minimises. The primitive kernels use an int64 mask, so they take up to 62 objects;
job-level planners (greedy, ordering) work on any number through the distance fields.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from tidyplan.model.actions import PICK0, PLACE, action_name
from tidyplan.model.paths import DX, DY, MOVE_LEN, FieldCache
from tidyplan.model.world import World

MAX_MASK_OBJECTS = 62


class State(NamedTuple):
    """Robot cell, bitmask of done objects, carried object (-1 = gripper empty)."""

    cell: int
    done: int
    carried: int


@nb.njit(cache=True, inline="always")
def _open(static_free, obj_at, c, done, carried):
    """Is cell ``c`` enterable in status (done, carried)?"""
    if not static_free[c]:
        return False
    o = obj_at[c]
    return o < 0 or ((done >> o) & 1) == 1 or carried == o


@nb.njit(cache=True, inline="always")
def _cheb(w, a, b):
    dx = abs(a % w - b % w)
    dy = abs(a // w - b // w)
    return dx if dx > dy else dy


@nb.njit(cache=True)
def step_kernel(static_free, obj_at, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, s_per_cell,
                t_toss, t_pick, cell, done, carried, a):
    """One transition. Returns (cell, done, carried, seconds); seconds < 0 marks an illegal action."""
    if a < 8:
        x = cell % w
        y = cell // w
        nx = x + DX[a]
        ny = y + DY[a]
        if nx < 0 or ny < 0 or nx >= w or ny >= h:
            return cell, done, carried, -1.0
        t = ny * w + nx
        if not _open(static_free, obj_at, t, done, carried):
            return cell, done, carried, -1.0
        if DX[a] != 0 and DY[a] != 0:
            if not _open(static_free, obj_at, y * w + nx, done, carried) or not _open(
                static_free, obj_at, ny * w + x, done, carried
            ):
                return cell, done, carried, -1.0
        return t, done, carried, MOVE_LEN[a] * s_per_cell
    if a == 8:
        if carried < 0 or _cheb(w, cell, rec_cell[obj_rec[carried]]) > reach:
            return cell, done, carried, -1.0
        return cell, done | (np.int64(1) << carried), np.int64(-1), t_pick
    i = a - 9
    if i < 0 or i >= len(obj_cell) or carried >= 0 or ((done >> i) & 1) == 1:
        return cell, done, carried, -1.0
    if _cheb(w, cell, obj_cell[i]) > reach:
        return cell, done, carried, -1.0
    if obj_toss[i]:
        return cell, done | (np.int64(1) << i), carried, t_toss
    return cell, done, np.int64(i), t_pick


@nb.njit(cache=True)
def legal_kernel(static_free, obj_at, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, s_per_cell,
                 t_toss, t_pick, cell, done, carried):
    """Legal action codes in a state, ascending."""
    n = len(obj_cell)
    out = np.empty(9 + n, dtype=np.int64)
    k = 0
    for a in range(9 + n):
        _, _, _, s = step_kernel(static_free, obj_at, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach,
                                 s_per_cell, t_toss, t_pick, cell, done, carried, a)
        if s >= 0.0:
            out[k] = a
            k += 1
    return out[:k]


class CleanupMDP:
    """Generative MDP of one instance: ``initial_state``, ``legal_actions``, ``step``, ``is_terminal``.

    Example::

        mdp = CleanupMDP(World.from_scenario(scenario))
        s = mdp.initial_state
        s, seconds = mdp.step(s, mdp.legal_actions(s)[0])
    """

    def __init__(self, world: World):
        self.world = world
        self.dynamics = world.scenario.dynamics
        self.n_objects = world.n_objects
        self.fields = FieldCache(world)
        self.cache: dict = {}  # per-instance work planners may reuse (e.g. solved values)
        self.full_mask = (1 << self.n_objects) - 1
        w = world
        self._args = (w.static_free, w.obj_at, w.obj_cell, w.obj_toss, w.obj_rec, w.rec_cell,
                      np.int64(w.width), np.int64(w.height), np.int64(w.reach), float(w.s_per_cell),
                      float(w.t_toss), float(w.t_pick))

    @property
    def kernel_args(self) -> tuple:
        """The world arrays in the order ``step_kernel``/``legal_kernel`` take them (for jitted planners)."""
        return self._args

    @property
    def initial_state(self) -> State:
        return State(self.world.start, 0, -1)

    def is_terminal(self, s: State) -> bool:
        return s.done == self.full_mask

    def _need_mask(self) -> None:
        if self.n_objects > MAX_MASK_OBJECTS:
            raise ValueError(
                f"the primitive-step MDP supports at most {MAX_MASK_OBJECTS} objects, this instance has "
                f"{self.n_objects}; use a job-level planner (greedy, ordering)"
            )

    def legal_actions(self, s: State) -> np.ndarray:
        """Legal action codes in ``s`` (moves 0..7, place 8, pick(i) 9+i)."""
        self._need_mask()
        return legal_kernel(*self._args, np.int64(s.cell), np.int64(s.done), np.int64(s.carried))

    def step(self, s: State, a: int) -> tuple[State, float]:
        """Apply action ``a``; return the next state and the seconds it took. Illegal -> ValueError."""
        self._need_mask()
        c, d, k, sec = step_kernel(*self._args, np.int64(s.cell), np.int64(s.done), np.int64(s.carried), np.int64(a))
        if sec < 0:
            raise ValueError(f"illegal action {action_name(a)} in state {s}")
        return State(int(c), int(d), int(k)), float(sec)

    def on_floor(self, s: State) -> np.ndarray:
        """bool[n]: objects still on the floor in ``s`` (neither done nor carried)."""
        idx = np.arange(self.n_objects)
        flags = ((s.done >> idx) & 1) == 0 if self.n_objects <= MAX_MASK_OBJECTS else np.array(
            [not (s.done >> i) & 1 for i in idx], dtype=bool
        )
        flags = np.asarray(flags, dtype=np.bool_)
        if s.carried >= 0:
            flags[s.carried] = False
        return flags


__all__ = ["CleanupMDP", "State", "step_kernel", "legal_kernel", "PICK0", "PLACE"]
