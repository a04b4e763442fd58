"""A Gymnasium view of the cleanup problem: ``tidyplan/Cleanup-v0``.

Importing this module registers the environment::

    import gymnasium as gym
    import tidyplan.gym  # noqa: F401
    env = gym.make("tidyplan/Cleanup-v0", scenario="scenarios/small.yaml")

Observations are a ``Dict`` (``robot``: the cell index ``y*W + x``; ``status``: per object 0 on the
floor, 1 carried, 2 done; ``carried``: 0 for none, else object index + 1; ``objects``: current
object cells) or, with ``flat=True``, those concatenated into one integer array. Actions are the
tidyplan codes as ``Discrete(9 + n)`` (moves 0..7, place 8, pick(i) 9+i) with the legal ones in
``info["action_mask"]``. The reward is minus the seconds the action took; an illegal action changes
nothing and costs ``illegal_penalty`` seconds. Outcomes follow the scenario's ``dynamics:`` through
the same sampler (and random-number contract) as ``tidyplan run``; ``reset(seed=s)`` seeds it.

Floors: a file with ``random:`` instances gives a fresh floor at every ``reset()``, drawn from the
environment's generator (so ``reset(seed=s)`` gives the same floor and outcomes every time);
``reset(options={"episode": k})`` gives instance ``k`` of the file, the same floor as episode
``k`` of ``tidyplan run``. A file with explicit objects (or a ``Scenario`` / ``World``) is one
floor. Episodes are truncated after ``max_steps`` steps (default ``10 * cells * (objects + 1)``),
which ``env.spec.max_episode_steps`` reports for ``gym.make``.

Arguments are checked up front with a ``ValueError`` naming the argument (``episode``,
``max_steps``, ``illegal_penalty``, ``options['episode']``, ...); an action is an action code by
the one rule of ``tidyplan.model.actions`` (an integer, never a float or a bool: ``1.5`` is not
move 1) inside the action space. The ``planners:`` of a file are not used (nor resolved) here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import tidyplan.model.limits as L
from tidyplan.model.actions import as_code
from tidyplan.model.dynamics import sample_step
from tidyplan.errors import PlannerRefusedError
from tidyplan.model.instances import load_instances, scenario_instances
from tidyplan.model.mdp import SINGLE_ROBOT_ONLY, legal_kernel
from tidyplan.model.scenario import Scenario, ScenarioFile, load_scenarios
from tidyplan.model.world import World

ENV_ID = "tidyplan/Cleanup-v0"


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def check_int(name: str, v, lo: int, hi: int, *, none: bool = False) -> Optional[int]:
    """``v`` as an int when it is an integer in ``lo..hi`` (or None where allowed), else a
    ``ValueError`` naming the argument ``name``."""
    if v is None and none:
        return None
    if not (_is_int(v) and lo <= v <= hi):
        raise ValueError(f"{name}: expected an integer in {lo}..{hi}{' or None' if none else ''}, got {v!r}")
    return int(v)


def _is_random(sf: ScenarioFile) -> bool:
    """Whether a file draws its floors (random objects, start or receptacle cells), as
    ``scenario_instances`` decides). A sweep file is a fixed list of instances, picked by ``episode``."""
    if sf.sweep is not None:
        return False
    return sf.random is not None or sf.robot.start is None or not isinstance(sf.receptacles, dict)


class CleanupEnv(gym.Env):
    """One cleanup instance as a Gymnasium environment (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array", "human", "ansi"], "render_fps": 8}
    _spec = None

    def __init__(self, scenario: Union[str, Path, Scenario, World], *, episode: int = 0,
                 render_mode: Optional[str] = None, flat: bool = False, max_steps: Optional[int] = None,
                 illegal_penalty: float = 1.0):
        self._file: Optional[ScenarioFile] = None  # set for a random-instance file: a floor per reset
        self._path = str(scenario)
        episode = check_int("episode", episode, 0, L.MAX_SEED)
        max_steps = check_int("max_steps", max_steps, 1, 2**63 - 1, none=True)
        if not isinstance(flat, (bool, np.bool_)):
            raise ValueError(f"flat: expected True or False, got {flat!r}")
        if not (isinstance(illegal_penalty, (int, float, np.integer, np.floating))
                and not isinstance(illegal_penalty, (bool, np.bool_)) and np.isfinite(illegal_penalty)
                and illegal_penalty >= 0):
            raise ValueError(f"illegal_penalty: expected a finite number of seconds >= 0, got {illegal_penalty!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        if isinstance(scenario, World):
            self.world = scenario
        elif isinstance(scenario, Scenario):
            self.world = World.from_scenario(scenario)
        elif isinstance(scenario, (str, Path)):
            # allow_import=True only lets module:Class planner names through: the env resolves no planner
            sfs = load_scenarios(scenario, allow_import=True)
            if len(sfs) == 1 and _is_random(sfs[0]):
                self._file = sfs[0]
                self.world = World.from_scenario(self._instance(episode=episode, arg="episode"))
            else:
                insts = load_instances(scenario, allow_import=True)
                check_int("episode", episode, 0, len(insts) - 1)
                self.world = World.from_scenario(insts[episode])
        else:
            raise ValueError(f"scenario: expected a scenario file path, a Scenario or a World, got "
                             f"{type(scenario).__name__}")
        if self.world.scenario.is_fleet:
            raise PlannerRefusedError(SINGLE_ROBOT_ONLY)
        self.render_mode = render_mode
        self.flat = bool(flat)
        self.illegal_penalty = float(illegal_penalty)
        w = self.world
        n, C = w.n_objects, w.n_cells
        self.max_steps = max_steps if max_steps is not None else self._default_max_steps()
        self.action_space = spaces.Discrete(9 + n)
        parts = {
            "robot": spaces.Discrete(C),
            "status": spaces.MultiDiscrete(np.full(n, 3, dtype=np.int64)),
            "carried": spaces.Discrete(n + 1),
            "objects": spaces.MultiDiscrete(np.full(n, C, dtype=np.int64)),
        }
        self.observation_space = self._space(parts, [[C - 1], np.full(n, 2), [n], np.full(n, C - 1)])
        self._dyn = w.scenario.dynamics.as_array()
        self._fig = None
        self._reset_state()

    def _default_max_steps(self) -> int:
        """The step limit when ``max_steps`` is not given: ``10 * cells * (objects + 1)``."""
        return 10 * self.world.n_cells * (self.world.n_objects + 1)

    def _space(self, parts: dict, highs: list) -> spaces.Space:
        """The observation space: ``Dict(parts)``, or with ``flat`` one int64 ``Box`` from 0 to the
        concatenated ``highs`` (the parts' largest values in the flat order)."""
        if self.flat:
            return spaces.Box(low=0, high=np.concatenate(highs).astype(np.int64), dtype=np.int64)
        return spaces.Dict(parts)

    # -- floors ------------------------------------------------------------------------------
    def _instance(self, *, episode: Optional[int] = None, seed: Optional[int] = None,
                  arg: str = "options['episode']") -> Scenario:
        """Instance ``episode`` of the random file (its seed + episode, as ``tidyplan run``), or
        the first instance drawn with base seed ``seed``; ``arg`` names ``episode`` in errors."""
        sf = self._file
        if episode is not None:
            base = sf.random.seed if sf.random is not None else 0
            episode = check_int(arg, episode, 0, L.MAX_SEED - base)
            return scenario_instances(sf, seed=base + episode, episodes=1, path=self._path)[0]
        return scenario_instances(sf, seed=int(seed), episodes=1, path=self._path)[0]

    @property
    def spec(self):
        """The registration's spec, reporting this floor's ``max_steps`` as ``max_episode_steps``
        (the environment truncates by itself, so no ``TimeLimit`` wrapper is needed)."""
        spec = self._spec
        if spec is not None and spec.max_episode_steps is None:
            from dataclasses import replace

            spec = replace(spec, max_episode_steps=self.max_steps)
        return spec

    @spec.setter
    def spec(self, value) -> None:
        self._spec = value

    def _reset_state(self) -> None:
        w = self.world
        self.free = w.enterable()
        self.status = np.zeros(w.n_objects, dtype=np.int8)
        self.obj_cell = w.obj_cell.copy()
        self.cell, self.carried = int(w.start), -1
        self.steps, self.elapsed = 0, 0.0
        self.trail = [self.cell]

    def _obs(self):
        obs = {"robot": int(self.cell), "status": self.status.astype(np.int64), "carried": int(self.carried + 1),
               "objects": self.obj_cell.astype(np.int64).copy()}
        if self.flat:
            return np.concatenate([[obs["robot"]], obs["status"], [obs["carried"]], obs["objects"]]).astype(np.int64)
        return obs

    def action_mask(self) -> np.ndarray:
        """int8[9 + n]: 1 for the actions legal now (the MDP's ``legal_kernel`` on this floor)."""
        w = self.world
        mask = np.zeros(9 + w.n_objects, dtype=np.int8)
        mask[legal_kernel(self.free, None, self.obj_cell, w.obj_toss, w.obj_rec, w.rec_cell, np.int64(w.width),
                          np.int64(w.height), np.int64(w.reach), float(w.s_per_cell), float(w.t_toss),
                          float(w.t_pick), np.int64(self.cell), self.status, np.int64(self.carried))] = 1
        return mask

    def _info(self) -> dict:
        return {"action_mask": self.action_mask(), "elapsed_s": self.elapsed,
                "done_objects": int(np.count_nonzero(self.status == 2))}

    # -- gym API -----------------------------------------------------------------------------
    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if self._file is not None:
            episode = (options or {}).get("episode")
            if episode is not None:
                sc = self._instance(episode=episode)
            else:  # a fresh floor, drawn from the env's generator: reproducible under reset(seed=s)
                sc = self._instance(seed=int(self.np_random.integers(2**31 - 1)))
            self.world = World.from_scenario(sc)
        self._reset_state()
        if self.render_mode == "human":
            self.render()
        return self._obs(), self._info()

    def step(self, action):
        a = self._action(action)
        w = self.world
        u1, u2 = self.np_random.random(2)
        cell, carried, sec, deviated, code = sample_step(
            self.free, self.obj_cell, w.obj_toss, w.obj_rec, w.rec_cell, self.status, w.width, w.height, w.reach,
            w.s_per_cell, w.t_toss, w.t_pick, self._dyn, self.cell, self.carried, a, u1, u2)
        illegal = code > 0
        if illegal:
            sec = self.illegal_penalty
        else:
            if cell != self.cell:
                self.trail.append(int(cell))
            self.cell, self.carried = int(cell), int(carried)
        return self._stepped(sec, illegal, bool(deviated), bool(np.all(self.status == 2)))

    def _action(self, action) -> int:
        """``action`` as an int: an action code (``tidyplan.model.actions``: an integer, never a
        float, bool or string) in the action space, else ``ValueError``. A 0-d integer array counts
        as its integer, as for ``gymnasium.spaces.Discrete``."""
        if isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu":
            action = action[()]
        return as_code(action, f"{type(self).__name__}.step: action", self.action_space.n)

    def _stepped(self, sec: float, illegal: bool, deviated: bool, terminated: bool) -> tuple:
        """The step's return after an action of ``sec`` seconds: the clock and the step count
        advanced, truncation at ``max_steps``, the info with the action's outcome."""
        self.steps += 1
        self.elapsed += sec
        truncated = (not terminated) and self.steps >= self.max_steps
        info = self._info()
        info.update(illegal=illegal, deviated=deviated, seconds=float(sec))
        if self.render_mode == "human":
            self.render()
        return self._obs(), -float(sec), terminated, truncated, info

    def render(self):
        if self.render_mode is None:
            return None
        if self.render_mode == "ansi":
            return self._ansi()
        fig = self._figure()
        fig.canvas.draw()
        rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        if self.render_mode == "rgb_array":
            return rgb
        return self._show(rgb)

    def _figure(self):
        """The current state as a matplotlib Figure (``render``'s picture)."""
        from tidyplan.viz import draw_instance

        return draw_instance(self.world, on_floor=self.status == 0, carried=self.carried if self.carried >= 0 else None,
                             robot_cell=self.cell, trail=self.trail,
                             title=f"t = {self.elapsed:.1f} s, {int(np.count_nonzero(self.status == 2))} done")

    def _show(self, rgb: np.ndarray) -> None:  # pragma: no cover - needs a display
        import matplotlib.pyplot as plt

        if self._fig is None:
            self._fig, ax = plt.subplots()
            self._img = ax.imshow(rgb)
            ax.axis("off")
        else:
            self._img.set_data(rgb)
        plt.pause(1.0 / self.metadata["render_fps"])

    def _ansi(self) -> str:
        w = self.world
        floor = [(self.obj_cell[i], w.obj_toss[i]) for i in np.flatnonzero(self.status == 0)]
        return self._ansi_floor(floor, self.cell, self.carried >= 0) + f"\nt = {self.elapsed:.1f} s\n"

    def _ansi_floor(self, objects, cell: int, carrying: bool, seen: Optional[np.ndarray] = None) -> str:
        """The floor as text rows, top row first: '#' obstacle, 'R' receptacle, 't'/'p' the
        ``objects`` (cell, is toss) on the floor, '@' the robot ('&' carrying), '.' a free cell
        ('?' where ``seen`` is False)."""
        w = self.world
        grid = [["." if seen is None or seen[y * w.width + x] else "?" for x in range(w.width)]
                for y in range(w.height)]
        for c in np.flatnonzero(~w.static_free):
            x, y = w.xy(int(c))
            grid[y][x] = "#"
        for c in w.rec_cell:
            x, y = w.xy(int(c))
            grid[y][x] = "R"
        for c, toss in objects:
            x, y = w.xy(int(c))
            grid[y][x] = "t" if toss else "p"
        x, y = w.xy(cell)
        grid[y][x] = "@" if not carrying else "&"
        return "\n".join("".join(row) for row in reversed(grid))

    def close(self) -> None:
        if self._fig is not None:  # pragma: no cover - needs a display
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="tidyplan.gym:CleanupEnv")
if "tidyplan/CleanupPO-v0" not in gym.registry:  # partial observability: tidyplan/gym_po.py
    gym.register(id="tidyplan/CleanupPO-v0", entry_point="tidyplan.gym_po:CleanupPOEnv")

__all__ = ["CleanupEnv", "ENV_ID", "fleet_env"]


def fleet_env(scenario, *, episode: int = 0):
    """The PettingZoo ``AECEnv`` of a fleet (SPEC 9; ``tidyplan/gym_fleet.py``, docs/gym.md): one
    agent per robot, macro actions (its next job, deliver, or wait). Needs ``tidyplan[marl]``."""
    from tidyplan.gym_fleet import fleet_env as make

    return make(scenario, episode=episode)
