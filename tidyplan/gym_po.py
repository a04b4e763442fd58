"""A Gymnasium view of cleanup under partial observability: ``tidyplan/CleanupPO-v0``.

Importing ``tidyplan.gym`` (or this module) registers it::

    import gymnasium as gym
    import tidyplan.gym  # noqa: F401
    env = gym.make("tidyplan/CleanupPO-v0", scenario="scenarios/explore.yaml")

The truth is held by the judge of ``tidyplan run`` (``tidyplan.study.po_episode.Judge``: same sight
kernel, same sampler and random-number contract); the observation is only what the robot has
seen (docs/gym.md, docs/observability.md): the seen mask, the known objects (numbered in the
order they were found, as ``pick(k)`` names them), the robot's cell and what it carries. Slots of
objects not yet seen read 0. ``info["action_mask"]`` holds the actions legal given what is known:
a pick of an object not yet seen is never legal (stepping it is an illegal action: nothing
changes, it costs ``illegal_penalty`` seconds). The reward is minus the seconds the action took.
The episode terminates as ``tidyplan run`` ends it: every object done, and with
``count_known: false`` also every observable cell seen. Floors and seeding are those of
``tidyplan/Cleanup-v0`` (``reset(seed=s)`` reproduces the floor and the outcomes).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Optional, Union

import numpy as np
from gymnasium import spaces

import tidyplan.model.limits as L
from tidyplan.gym import CleanupEnv, check_int
from tidyplan.model.actions import PICK0, PLACE
from tidyplan.model.observe import Observe
from tidyplan.model.paths import move_target
from tidyplan.model.scenario import Scenario, observe_problem
from tidyplan.model.world import World

PO_ENV_ID = "tidyplan/CleanupPO-v0"

#: status codes of an object slot in the observation
UNSEEN, FLOOR, CARRIED, DONE = 0, 1, 2, 3


class CleanupPOEnv(CleanupEnv):
    """One cleanup instance under ``observe:`` as a Gymnasium environment (module docstring).

    ``observe`` overrides (or supplies) the scenario's ``observe:``. ``max_objects``: the number of
    object slots (default the instance's count; with ``count_known: false`` give a larger one so
    that the observation's shape does not tell the count). Observation (``Dict``): ``robot`` cell;
    ``carried`` 0 or known id + 1; ``seen`` bool per cell; per slot ``status`` (0 not seen, 1 on
    the floor, 2 carried, 3 done), ``objects`` (cell, 0 if not seen), ``kinds`` (0 not seen, 1 toss,
    2 place), ``receptacles`` (0 not seen, else receptacle index + 1). ``flat=True``: those
    concatenated into one int64 array in that order.

    ``max_steps`` defaults to ``10 * cells * (slots + 1)``: it counts slots, not objects, so under
    ``count_known: false`` (with ``max_objects`` larger than the count) the step limit tells
    nothing about the hidden count. Arguments are checked up front (``ValueError`` naming
    ``observe.radius``, ``max_objects``, ...)."""

    metadata = {"render_modes": ["rgb_array", "ansi"], "render_fps": 8}

    def __init__(self, scenario: Union[str, Path, Scenario, World], *, observe: Optional[Observe] = None,
                 max_objects: Optional[int] = None, episode: int = 0, render_mode: Optional[str] = None,
                 flat: bool = False, max_steps: Optional[int] = None, illegal_penalty: float = 1.0):
        if observe is not None and not isinstance(observe, Observe):
            raise ValueError(f"observe: expected a tidyplan Observe or None, got {type(observe).__name__}")
        self._observe_arg = observe
        self._max_objects = check_int("max_objects", max_objects, 0, L.MAX_OBJECTS, none=True)
        self._judge = None
        super().__init__(scenario, episode=episode, render_mode=render_mode, flat=flat, max_steps=max_steps,
                         illegal_penalty=illegal_penalty)
        w = self.world
        C, R = w.n_cells, len(w.rec_cell)
        N = self.slots
        self.action_space = spaces.Discrete(9 + N)
        parts = {
            "robot": spaces.Discrete(C),
            "carried": spaces.Discrete(N + 1),
            "seen": spaces.MultiBinary(C),
            "status": spaces.MultiDiscrete(np.full(N, 4, dtype=np.int64)),
            "objects": spaces.MultiDiscrete(np.full(N, C, dtype=np.int64)),
            "kinds": spaces.MultiDiscrete(np.full(N, 3, dtype=np.int64)),
            "receptacles": spaces.MultiDiscrete(np.full(N, R + 1, dtype=np.int64)),
        }
        self.observation_space = self._space(parts, [[C - 1, N], np.ones(C), np.full(N, 3), np.full(N, C - 1),
                                                     np.full(N, 2), np.full(N, R)])

    # -- state -------------------------------------------------------------------------------
    @property
    def observe(self) -> Observe:
        ob = self._observe_arg or self.world.scenario.observe
        if ob is None:
            raise ValueError(f"{PO_ENV_ID}: the scenario has no observe: section; give observe=Observe(...) "
                             f"or use tidyplan/Cleanup-v0 for a fully observed floor")
        found = observe_problem(ob, int(self.world.reach))  # the file's rules, for an Observe given here too
        if found:
            raise ValueError(f"{found[0]}: {found[1]}")
        return ob

    @property
    def slots(self) -> int:
        n = self.world.n_objects
        if self._max_objects is None:
            return n
        if self._max_objects < n:
            raise ValueError(f"max_objects: expected an integer in {n}..{L.MAX_OBJECTS} (at least the instance's "
                             f"{n} objects) or None, got {self._max_objects}")
        return self._max_objects

    def _default_max_steps(self) -> int:
        """``10 * cells * (slots + 1)``: the slots, which the observation's shape shows anyway,
        never the true count (hidden under ``count_known: false``)."""
        return 10 * self.world.n_cells * (self.slots + 1)

    def _reset_state(self) -> None:
        from tidyplan.study.po_episode import Judge

        super()._reset_state()
        self.slots  # noqa: B018 - validate max_objects against this floor
        self._judge = Judge(self.world, self.observe)

    @property
    def judge(self):
        """The judge of the current episode (the truth: for tests and tools, not for the agent)."""
        return self._judge

    def _known_floor(self) -> np.ndarray:
        """Enterable cells as far as the robot knows: the static map minus known objects on the floor."""
        j = self._judge
        free = self.world.static_free.copy()
        for o, i in zip(j.know.objects, j.know.truth_of):
            if j.status[i] == 0:
                free[o.cell] = False
        return free

    def _obs(self):
        j, N = self._judge, self.slots
        status = np.zeros(N, dtype=np.int64)
        cells = np.zeros(N, dtype=np.int64)
        kinds = np.zeros(N, dtype=np.int64)
        recs = np.zeros(N, dtype=np.int64)
        for k, (o, i) in enumerate(zip(j.know.objects, j.know.truth_of)):
            status[k] = 1 + int(j.status[i])
            cells[k] = o.cell
            kinds[k] = 1 if o.toss else 2
            recs[k] = o.receptacle + 1
        carried = j.know.id_of(j.carried) if j.carried >= 0 else None
        obs = {"robot": int(j.cell), "carried": 0 if carried is None else int(carried) + 1,
               "seen": j.know.seen.astype(np.int8), "status": status, "objects": cells, "kinds": kinds,
               "receptacles": recs}
        if self.flat:
            return np.concatenate([[obs["robot"], obs["carried"]], obs["seen"], status, cells, kinds,
                                   recs]).astype(np.int64)
        return obs

    def action_mask(self) -> np.ndarray:
        """int8[9 + slots]: 1 for the actions legal given what the robot knows."""
        j, w = self._judge, self.world
        mask = np.zeros(9 + self.slots, dtype=np.int8)
        free = self._known_floor()
        for d in range(8):
            mask[d] = move_target(free, w.width, w.height, j.cell, d) >= 0
        cx, cy = w.xy(j.cell)
        if j.carried >= 0:
            rx, ry = w.xy(int(w.rec_cell[w.obj_rec[j.carried]]))
            mask[PLACE] = max(abs(cx - rx), abs(cy - ry)) <= w.reach
        else:
            for k, (o, i) in enumerate(zip(j.know.objects, j.know.truth_of)):
                if j.status[i] == 0:
                    ox, oy = w.xy(int(o.cell))
                    mask[PICK0 + k] = max(abs(cx - ox), abs(cy - oy)) <= w.reach
        return mask

    def _info(self) -> dict:
        j = self._judge
        seen = j.know.seen[j.observable]
        return {"action_mask": self.action_mask(), "elapsed_s": self.elapsed,
                "done_objects": int(np.count_nonzero(j.status == 2)), "n_known": j.know.n_known,
                "seen_fraction": float(seen.mean()) if len(seen) else 1.0}

    # -- gym API -----------------------------------------------------------------------------
    def step(self, action):
        a = self._action(action)
        j = self._judge
        u1, u2 = self.np_random.random(2)
        a_true = j.true_action(a)
        illegal, sec, deviated = True, self.illegal_penalty, False
        if a_true >= 0:
            cell, s, deviated, code = j.step(a_true, u1, u2)
            if code == 0:
                illegal, sec = False, s
                if j.cell != self.trail[-1]:
                    self.trail.append(int(j.cell))
            else:
                deviated = False
        self.cell, self.carried = j.cell, j.carried
        return self._stepped(sec, illegal, bool(deviated), bool(j.done()))

    def _figure(self):
        from tidyplan.viz.fog import draw_po_state

        j = self._judge
        return draw_po_state(self.world, j.know.seen, known=j.known_at >= 0, on_floor=j.status == 0,
                             carried=j.carried, robot_cell=j.cell, trail=self.trail, radius=self.observe.radius,
                             title=f"t = {self.elapsed:.1f} s, {int(np.count_nonzero(j.status == 2))} done, "
                                   f"{j.know.n_known} known")

    def _ansi(self) -> str:
        """The floor as text: '?' unseen, '#' obstacle, 'R' receptacle, 't'/'p' known objects, '@' robot."""
        j = self._judge
        floor = [(o.cell, o.toss) for o, i in zip(j.know.objects, j.know.truth_of) if j.status[i] == 0]
        return self._ansi_floor(floor, j.cell, j.carried >= 0, j.know.seen) + \
            f"\nt = {self.elapsed:.1f} s, {j.know.n_known} known\n"


def with_observe(sc: Scenario, observe: Observe) -> Scenario:
    """``sc`` with ``observe:`` set (a fully observed scenario made partially observed)."""
    return replace(sc, observe=observe)


__all__ = ["CleanupPOEnv", "PO_ENV_ID", "with_observe", "UNSEEN", "FLOOR", "CARRIED", "DONE"]
