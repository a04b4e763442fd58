"""The generative cleanup MDP (SPEC sections 1-4) with numba-jitted transitions.

A state is three integers: the robot's cell ``y*W + x``, a bitmask of done objects and the carried
object (-1 for none). ``step`` is deterministic and returns the elapsed seconds, which is the cost
every planner minimises. The primitive kernels use an int64 mask, so they take up to 62 objects;
job-level planners (greedy, ordering) work on any number through the distance fields.

``step_kernel`` is the planners' rule book: the closed-loop sampler (``tidyplan.model.dynamics``),
the Gym view's action mask and the jitted planners all call it. Only the simulator
(``tidyplan.model.simulate``), the judge, checks plans with its own independent code.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numba as nb
import numpy as np
from numba import types
from numba.extending import overload

from tidyplan.errors import PlannerRefusedError
from tidyplan.model.actions import PICK0, PLACE, action_name, as_code
from tidyplan.model.paths import DX, DY, MOVE_LEN, FieldCache

if TYPE_CHECKING:  # pragma: no cover - world imports scenario, which imports dynamics, which uses this module
    from tidyplan.model.world import World

MAX_MASK_OBJECTS = 62


class State(NamedTuple):
    """Robot cell, bitmask of done objects, carried object (-1 = gripper empty)."""

    cell: int
    done: int
    carried: int


# ----------------------------------------------------------------------------- the rule book
# The movement and handling rules, written once. The kernels take the objects' status in one of two
# forms (numba compiles each form separately, so neither pays for the other):
#
# - planners: ``done`` is the MDP's int64 bitmask and ``obj_at`` the world's object-per-cell map
#   (``CleanupMDP.kernel_args``); a cell is open when it is free and its object, if any, is done or
#   carried.
# - an episode's floor (closed loop, gym): ``done`` is a per-object status array (0 on the floor,
#   1 carried, 2 done), ``obj_at`` is None and ``static_free`` is the floor's live enterable grid
#   (``World.enterable()`` with the cells of lifted objects opened and relocated ones closed), and
#   ``obj_cell`` the objects' current cells. This form holds any number of objects; the step returns
#   0 for ``done`` and the caller records the outcome (after the noise, ``dynamics.sample_step``).
#
# Illegal actions return ``seconds = -code`` with the simulator's reason codes (1 move, 2 place with
# an empty gripper, 3 place out of reach, 4 no such object, 5 pick while carrying, 6 pick of an
# object not on the floor, 7 pick out of reach, 8 unknown code), so ``seconds < 0`` is "illegal"
# and ``-seconds`` says why.
ILLEGAL_MOVE, PLACE_EMPTY, PLACE_UNREACHED, NO_OBJECT, PICK_CARRYING, PICK_OFF_FLOOR, PICK_UNREACHED, UNKNOWN = \
    range(1, 9)


def _open(static_free, obj_at, c, done, carried):  # pragma: no cover - typed by the overload below
    """Is cell ``c`` enterable in status (done, carried)?"""
    raise NotImplementedError


@overload(_open, inline="always")
def _open_impl(static_free, obj_at, c, done, carried):
    if isinstance(obj_at, types.NoneType):  # the episode's floor: its live grid says it
        return lambda static_free, obj_at, c, done, carried: static_free[c]

    def impl(static_free, obj_at, c, done, carried):  # branch-free (``o & 63``: no shift by -1)
        o = obj_at[c]
        return static_free[c] & ((o < 0) | (((done >> (o & 63)) & 1) == 1) | (carried == o))

    return impl


def _on_floor(done, i):  # pragma: no cover - typed by the overload below
    """Is object ``i`` neither done nor carried (``done``: bitmask, or status array)?"""
    raise NotImplementedError


@overload(_on_floor, inline="always")
def _on_floor_impl(done, i):
    if isinstance(done, types.Array):
        return lambda done, i: done[i] == 0
    return lambda done, i: ((done >> i) & 1) == 0


def _kept(done):  # pragma: no cover - typed by the overload below
    """The ``done`` a step returns when no object gets done: the bitmask as it is; for a status
    array 0 (the episode's floor records outcomes itself, after the noise, and returning the
    array would cost reference counting on every step)."""
    raise NotImplementedError


@overload(_kept, inline="always")
def _kept_impl(done):
    if isinstance(done, types.Array):
        return lambda done: np.int64(0)
    return lambda done: done


def _with_done(done, i):  # pragma: no cover - typed by the overload below
    """The ``done`` a step returns when object ``i`` gets done: the bitmask with bit ``i``; for a
    status array 0, as ``_kept``."""
    raise NotImplementedError


@overload(_with_done, inline="always")
def _with_done_impl(done, i):
    if isinstance(done, types.Array):
        return lambda done, i: np.int64(0)
    return lambda done, i: done | (np.int64(1) << i)


@nb.njit(cache=True, inline="always")
def _cheb(w, a, b):
    dx = abs(a % w - b % w)
    dy = abs(a // w - b // w)
    return dx if dx > dy else dy


def _step(static_free, obj_at, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, s_per_cell, t_toss, t_pick,
          cell, done, carried, a):
    """One transition. Returns (cell, done, carried, seconds); seconds < 0 marks an illegal action
    (``-seconds`` is the reason code). On the episode's floor the returned ``done`` is 0."""
    if a < 0:
        return cell, _kept(done), carried, -float(UNKNOWN)
    if a < 8:
        x = cell % w
        y = cell // w
        nx = x + DX[a]
        ny = y + DY[a]
        if nx < 0 or ny < 0 or nx >= w or ny >= h:
            return cell, _kept(done), carried, -float(ILLEGAL_MOVE)
        t = ny * w + nx
        if not _open(static_free, obj_at, t, done, carried):
            return cell, _kept(done), carried, -float(ILLEGAL_MOVE)
        if DX[a] != 0 and DY[a] != 0:
            if not _open(static_free, obj_at, y * w + nx, done, carried) or not _open(
                static_free, obj_at, ny * w + x, done, carried
            ):
                return cell, _kept(done), carried, -float(ILLEGAL_MOVE)
        return t, _kept(done), carried, MOVE_LEN[a] * s_per_cell
    if a == 8:
        if carried < 0:
            return cell, _kept(done), carried, -float(PLACE_EMPTY)
        if _cheb(w, cell, rec_cell[obj_rec[carried]]) > reach:
            return cell, _kept(done), carried, -float(PLACE_UNREACHED)
        return cell, _with_done(done, carried), np.int64(-1), t_pick
    i = a - 9
    if i >= len(obj_cell):
        return cell, _kept(done), carried, -float(NO_OBJECT)
    if carried >= 0:
        return cell, _kept(done), carried, -float(PICK_CARRYING)
    if not _on_floor(done, i):
        return cell, _kept(done), carried, -float(PICK_OFF_FLOOR)
    if _cheb(w, cell, obj_cell[i]) > reach:
        return cell, _kept(done), carried, -float(PICK_UNREACHED)
    if obj_toss[i]:
        return cell, _with_done(done, i), carried, t_toss
    return cell, _kept(done), np.int64(i), t_pick


#: The transition kernel. Jitted planners call it as is; ``step_inline`` is the same rule inlined at
#: the numba-IR level, for hot loops where a plain call costs more than the transition (rtdp's
#: backup). (Not cached itself: its callers are, and two cached dispatchers of one function would
#: share a cache file.)
step_kernel = nb.njit(cache=True)(_step)
step_inline = nb.njit(inline="always")(_step)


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


@nb.njit(cache=True, inline="always")
def may_be_legal(near, cell, done, carried, a):
    """A necessary condition for handling action ``a`` (>= 8) to be legal, from ``near`` =
    ``near_masks(world)`` (no call, no division): a quick filter before ``step_kernel`` decides.
    Moves always pass."""
    if a < 8:
        return True
    if a == 8:
        return carried >= 0
    return carried < 0 and ((near[cell] & ~done) >> (a - 9)) & 1 == 1


def near_masks(world: World) -> np.ndarray:
    """int64[C]: bit i set on the cells within Chebyshev reach of object i (for ``may_be_legal``)."""
    w, h, r = world.width, world.height, world.reach
    near = np.zeros(world.n_cells, dtype=np.int64)
    for i, oc in enumerate(world.obj_cell):
        x, y = world.xy(int(oc))
        for yy in range(max(0, y - r), min(h, y + r + 1)):
            for xx in range(max(0, x - r), min(w, x + r + 1)):
                near[yy * w + xx] |= np.int64(1) << i
    return near


#: Why the single-robot model refuses a SPEC 9 instance (the planners, Gym, animate and export build on it).
SINGLE_ROBOT_ONLY = ("this instance has fleet: or robot.capacity > 1 (SPEC 9), which the single-robot model "
                     "(CleanupMDP: its planners, the Gym environments, animate, export) does not model; `tidyplan "
                     "run` plans it with greedy, the fleet baseline (docs/fleets.md)")


class CleanupMDP:
    """Generative MDP of one instance: ``initial_state``, ``legal_actions``, ``step``, ``is_terminal``.

    Example::

        mdp = CleanupMDP(World.from_scenario(scenario))
        s = mdp.initial_state
        s, seconds = mdp.step(s, mdp.legal_actions(s)[0])
    """

    def __init__(self, world: World):
        if world.scenario.is_fleet:
            raise PlannerRefusedError(SINGLE_ROBOT_ONLY)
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
        """Apply action ``a``; return the next state and the seconds it took. ValueError when ``a``
        is not an action code (``tidyplan.model.actions.code_problem``: no float, bool or string is
        truncated into a code) or is illegal in ``s``."""
        a = as_code(a, "CleanupMDP.step")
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


__all__ = ["CleanupMDP", "State", "step_kernel", "step_inline", "legal_kernel", "may_be_legal", "near_masks",
           "MAX_MASK_OBJECTS", "PICK0", "PLACE"]
