"""A PettingZoo view of a fleet (SPEC 9): ``tidyplan.gym.fleet_env(scenario)``, an ``AECEnv``.

Install with ``pip install 'tidyplan[marl]'`` (PettingZoo). One agent per robot, ``robot_0``,
``robot_1``, ...; the robot whose current action ends next acts (the lowest index at equal
instants), as the fleet baseline decides (``tidyplan.fleet.baseline``). An action is a macro
action, the robot's next job:

- ``i`` (``0 <= i < n``): drive to object ``i`` and pick it (a toss object is done at once);
- ``n`` (``DELIVER``): drive to the nearest receptacle of an object it carries and place every
  carried object of that receptacle;
- ``n + 1`` (``WAIT``): wait for the next instant the floor may change (another robot's pick
  ending, or its next decision); at an instant where another robot still decides, let it go first.

The legs are the fleet baseline's own (its helpers, with SIPP legs around the others' plans under
``collisions: avoid``), so an episode whose agents make the baseline's choices reproduces its plan
and its makespan. The legal actions are in the observation's ``action_mask`` (a pick of an object
on the floor, not claimed, within reach of a collision-free leg now, its receptacle reachable once
lifted; a delivery when the basket holds something and the way is open; a wait when some later
event exists or another robot decides at this instant); an illegal action raises ``ValueError``.

A robot whose basket is empty and that has nothing left to claim is done (terminated). The episode
ends when every object is done; if every robot is stuck before that (a deadlock under ``avoid``),
it is truncated. **Reward** (shared by every robot): minus the elapsed makespan time, that is
minus the advance of the team clock (the instant of the current decision, and at the end the
judged makespan) since the previous step, so an episode's rewards sum to minus the makespan.
The finished plan (``env.plan``) is judged by the fleet judge (``env.result``).

Observation per robot (``Dict``): ``observation``, an int64 array ``[own index, every robot's
cell..., every object's status...]`` with status 0 on the floor unclaimed, 1 claimed or carried by
another robot, 2 claimed or carried by this robot, 3 done; ``action_mask``, int8 over the
``n + 2`` actions (all zeros for a robot that does not act now). The instance is fixed:
``reset(seed=...)`` starts it again (the environment is deterministic).
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Optional, Union

import numpy as np

from tidyplan.errors import TidyplanError

try:
    from gymnasium import spaces
    from pettingzoo import AECEnv
except ImportError as exc:  # without the extra (tests/test_gym_fleet.py hides pettingzoo)
    raise TidyplanError("the fleet environment needs PettingZoo, which is not installed; install it with "
                        "pip install 'tidyplan[marl]'") from exc

from tidyplan.fleet.baseline import _changed, _claim, _deliver, _end_time, _Robot
from tidyplan.fleet.judge import FleetResult, judge
from tidyplan.fleet.plan import FleetPlan, Wait
from tidyplan.fleet.sipp import key as ns
from tidyplan.fleet.world import FleetWorld
from tidyplan.model.paths import FieldCache
from tidyplan.model.scenario import Scenario

#: object status codes in the observation
FLOOR, OTHERS, MINE, DONE = 0, 1, 2, 3


class FleetEnv(AECEnv):
    """One fleet instance as a PettingZoo ``AECEnv`` (see the module docstring)."""

    metadata = {"name": "tidyplan_fleet_v0", "render_modes": [], "is_parallelizable": False}

    def __init__(self, fw: FleetWorld):
        super().__init__()
        self.fw = fw
        n, k = fw.n_objects, fw.n_robots
        self.n, self.DELIVER, self.WAIT = n, n, n + 1
        self.possible_agents = [f"robot_{r}" for r in range(k)]
        high = np.concatenate([[k - 1], np.full(k, fw.world.n_cells - 1), np.full(n, DONE)]).astype(np.int64)
        obs = spaces.Dict({"observation": spaces.Box(0, high, dtype=np.int64),
                           "action_mask": spaces.Box(0, 1, (n + 2,), dtype=np.int8)})
        self.observation_spaces = {a: obs for a in self.possible_agents}
        self.action_spaces = {a: spaces.Discrete(n + 2) for a in self.possible_agents}
        self.reset()

    def observation_space(self, agent):
        return self.observation_spaces[agent]

    def action_space(self, agent):
        return self.action_spaces[agent]

    # ------------------------------------------------------------------ episode state
    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None) -> None:
        fw = self.fw
        fields = FieldCache(fw.world)
        self._robots = [_Robot(r, fw, fields) for r in range(fw.n_robots)]
        avoid = fw.n_robots > 1 and fw.collisions == "avoid"
        for rb in self._robots:
            rb.others = self._robots if avoid else None
        self._lifted_at = np.full(self.n, math.inf)
        self._claimed = np.zeros(self.n, dtype=bool)
        self._owner = np.full(self.n, -1, dtype=np.int64)
        self._done = np.zeros(self.n, dtype=bool)
        self.clock = 0.0
        self.plan: Optional[FleetPlan] = None
        self.result: Optional[FleetResult] = None
        self.agents = self.possible_agents[:]
        self.rewards = {a: 0.0 for a in self.agents}
        self._cumulative_rewards = {a: 0.0 for a in self.agents}
        self.terminations = {a: False for a in self.agents}
        self.truncations = {a: False for a in self.agents}
        self.infos = {a: {} for a in self.agents}
        self._mask_cache: Optional[tuple] = None
        self._select()

    def _on_floor(self, t: float) -> np.ndarray:
        now = ns(t)
        return np.array([not (math.isfinite(x) and ns(x) <= now) for x in self._lifted_at], dtype=bool)

    def _live(self) -> list:
        return [rb for rb in self._robots if not rb.stopped and f"robot_{rb.r}" in self.terminations]

    def _select(self) -> None:
        """The next agent: a finished robot still to retire first, else the live robot whose
        action ends next (lowest index at equal instants; one that let others go first at its
        instant after them). Robots with nothing left to do are finished here, at their turn."""
        while True:
            dead = [a for a in self.agents if self.terminations[a] or self.truncations[a]]
            if dead:
                self.agent_selection = dead[0]
                return
            live = self._live()
            if not live:
                self.agent_selection = self.agents[0] if self.agents else None
                return
            ready = [b for b in live if not b.blocked] or live
            rb = min(ready, key=lambda b: (ns(b.t), b.r))
            if not rb.carried and not (self._on_floor(rb.t) & ~self._claimed).any():
                rb.stopped = True  # nothing left to claim: this robot's part is done
                self.terminations[f"robot_{rb.r}"] = True
                continue
            self.agent_selection = f"robot_{rb.r}"
            if not self._mask(rb).any():  # stuck for good: nothing this robot may do
                for a in self.agents:
                    self.truncations[a] = True
                for b in self._robots:
                    b.stopped = True
                self._finish()
            return

    # ------------------------------------------------------------------ actions
    def _later(self, rb) -> list:
        """The instants after ``rb``'s at which the floor may change (wait targets)."""
        now = ns(rb.t)
        later = [t for t in self._lifted_at if math.isfinite(t) and ns(t) > now]
        return later + [b.t for b in self._live() if ns(b.t) > now]

    def _others_decide_now(self, rb) -> bool:
        return any(b is not rb and not b.blocked and ns(b.t) == ns(rb.t) for b in self._live())

    def _try(self, rb, action: int):
        """(robot copy, claimed, lifted_at) after ``action`` tried on copies, or None if illegal."""
        trial = copy.copy(rb)
        trial.actions, trial.carried = list(rb.actions), list(rb.carried)
        if rb.others is not None:  # its legs go around the others, not around its own old self
            trial.others = [trial if b is rb else b for b in rb.others]
        claimed, lifted = self._claimed.copy(), self._lifted_at.copy()
        on_floor = self._on_floor(rb.t)
        if action < self.n:
            if len(rb.carried) >= rb.capacity or claimed[action] or not on_floor[action]:
                return None
            mine = np.zeros(self.n, dtype=bool)
            mine[action] = True
            return (trial, claimed, lifted, None) if _claim(trial, self.fw, mine, on_floor, claimed, lifted) else None
        if not rb.carried:
            return None
        try:
            placed = _deliver(trial, self.fw, on_floor)
        except TidyplanError:
            return None
        return None if placed is None else (trial, claimed, lifted, set(rb.carried) - set(trial.carried))

    def _mask(self, rb) -> np.ndarray:
        key = (rb.r, len(rb.actions), int(self._claimed.sum()), tuple(b.blocked for b in self._robots))
        if self._mask_cache is not None and self._mask_cache[0] == key:
            return self._mask_cache[1]
        mask = np.zeros(self.n + 2, dtype=np.int8)
        self._trials = {}
        for a in range(self.n + 1):
            found = self._try(rb, a)
            if found is not None:
                mask[a] = 1
                self._trials[a] = found
        mask[self.WAIT] = int(self._others_decide_now(rb) or bool(self._later(rb)))
        self._mask_cache = (key, mask)
        return mask

    def step(self, action) -> None:
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            if action is not None:
                raise ValueError(f"{agent} is done; its only action now is None")
            self._retire(agent)
            return
        rb = self._robots[int(agent.split("_")[1])]
        mask = self._mask(rb)
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)) \
                or not 0 <= action < self.n + 2 or not mask[int(action)]:
            legal = [int(i) for i in np.flatnonzero(mask)]
            raise ValueError(f"action {action!r} of {agent} is not legal now; legal: {legal} (the observation's "
                             f"action_mask)")
        self._cumulative_rewards[agent] = 0.0
        before = self.clock
        action = int(action)
        if action == self.WAIT:
            self._wait(rb)
        else:
            trial, claimed, lifted, placed = self._trials[action]
            self._robots[rb.r] = trial
            for b in self._robots:
                if b.others is not None:
                    b.others = self._robots
            self._claimed, self._lifted_at = claimed, lifted
            if action < self.n:
                self._owner[action] = rb.r
                self._done[action] |= bool(self.fw.world.obj_toss[action])
            else:
                self._done[list(placed)] = True
            _changed(self._robots)
        self._mask_cache = None
        if self._done.all():
            for a in self.agents:
                self.terminations[a] = True
            for b in self._robots:
                b.stopped = True
            self._finish()
        else:
            self._select()
            if not any(self.truncations.values()):
                live = self._live()
                self.clock = max(self.clock, min((b.t for b in live), default=self.clock))
        self.rewards = {a: -(self.clock - before) for a in self.agents}
        self._accumulate_rewards()

    def _wait(self, rb) -> None:
        """The baseline's wait: let another robot deciding at this instant go first, else wait
        for the next instant the floor may change."""
        if self._others_decide_now(rb):
            rb.blocked = True
            return
        rb.actions.append(Wait(min(self._later(rb)) - rb.t))
        rb.t = _end_time(self.fw, rb)
        rb.blocked = False

    def _retire(self, agent: str) -> None:
        for d in (self.rewards, self._cumulative_rewards, self.terminations, self.truncations, self.infos):
            del d[agent]
        self.agents.remove(agent)
        self._select()
        self._clear_rewards()

    def _finish(self) -> None:
        """The plan so far, trailing waits dropped, judged; the clock is its makespan when done."""
        lists = []
        for rb in self._robots:
            acts = list(rb.actions)
            while acts and isinstance(acts[-1], Wait):
                acts.pop()
            lists.append(tuple(acts))
        self.plan = FleetPlan(tuple(lists))
        if self._done.all():
            self.result = judge(self.fw, self.plan)
            self.clock = self.result.makespan
        for a in self.agents:
            self.infos[a] = {"makespan": None if self.result is None else self.result.makespan}

    # ------------------------------------------------------------------ observations
    def observe(self, agent):
        r = int(agent.split("_")[1])
        status = np.where(self._done, DONE, np.where(self._owner == r, MINE, np.where(self._claimed, OTHERS, FLOOR)))
        obs = np.concatenate([[r], [rb.cell for rb in self._robots], status]).astype(np.int64)
        acting = agent == self.agent_selection and not (self.terminations.get(agent) or self.truncations.get(agent))
        mask = self._mask(self._robots[r]).copy() if acting else np.zeros(self.n + 2, dtype=np.int8)
        return {"observation": obs, "action_mask": mask}

    def close(self) -> None:
        pass


def fleet_env(scenario: Union[str, Path, Scenario, FleetWorld], *, episode: int = 0) -> FleetEnv:
    """The PettingZoo environment of a fleet: a file path (its instance ``episode``), a fleet
    ``Scenario`` or a ``FleetWorld``. A scenario that is not a fleet (no ``fleet:``, capacity 1)
    is a fleet of one robot."""
    if isinstance(scenario, FleetWorld):
        return FleetEnv(scenario)
    if isinstance(scenario, Scenario):
        return FleetEnv(FleetWorld.from_scenario(scenario))
    if isinstance(scenario, (str, Path)):
        from tidyplan.model.instances import load_instances

        insts = load_instances(scenario, allow_import=True)
        if isinstance(episode, (bool, np.bool_)) or not isinstance(episode, (int, np.integer)) \
                or not 0 <= episode < len(insts):
            raise ValueError(f"episode: expected an integer in 0..{len(insts) - 1}, got {episode!r}")
        return FleetEnv(FleetWorld.from_scenario(insts[int(episode)]))
    raise ValueError(f"scenario: expected a scenario file path, a Scenario or a FleetWorld, got "
                     f"{type(scenario).__name__}")
