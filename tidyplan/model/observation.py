"""What a closed-loop controller observes: the episode's floor as it is now.

Under stochastic dynamics the floor drifts from the plan (a slip moves the robot elsewhere, a
missed toss moves an object), so a controller is shown an ``EpisodeView`` of the actual situation;
``residual_scenario`` turns it into the deterministic instance that is left to do, which is what a
re-planning controller plans on. (Full observability today; partial observability will add belief
views here.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np

from tidyplan.model.mdp import MAX_MASK_OBJECTS, State
from tidyplan.model.scenario import ObjectSpec, Scenario
from tidyplan.model.world import World


@dataclass
class EpisodeView:
    """What a controller sees: the true world and the robot's actual situation."""

    world: World
    cell: int
    carried: int
    status: np.ndarray  # per object: 0 on the floor, 1 carried, 2 done
    obj_cell: np.ndarray  # current object cells (a missed toss moves an object)

    @classmethod
    def of_state(cls, world: World, s: State) -> "EpisodeView":
        """The view of MDP state ``s`` on ``world`` (objects where the world put them)."""
        n = world.n_objects
        status = np.zeros(n, dtype=np.int8)
        for i in range(n):
            if (s.done >> i) & 1:
                status[i] = 2
        if s.carried >= 0:
            status[s.carried] = 1
        return cls(world, int(s.cell), int(s.carried), status, world.obj_cell.copy())

    @property
    def state(self) -> State:
        """The MDP state (cell, done mask, carried); objects must be where the world put them."""
        n = len(self.status)
        if n > MAX_MASK_OBJECTS:
            raise ValueError(f"a bitmask state holds at most {MAX_MASK_OBJECTS} objects")
        done = 0
        for i in np.flatnonzero(self.status == 2):
            done |= 1 << int(i)
        return State(self.cell, done, self.carried)

    @property
    def objects_moved(self) -> bool:
        return bool(np.any(self.obj_cell != self.world.obj_cell))


def as_state(view: Union[EpisodeView, State]) -> State:
    """The MDP state of what a controller was given (an ``EpisodeView`` or a ``State``)."""
    return view.state if isinstance(view, EpisodeView) else State(*(int(v) for v in view))


def residual_scenario(view: EpisodeView) -> tuple[Scenario, list[int]]:
    """The deterministic instance left to do: objects on the floor where they lie now, the robot
    where it stands; and the map from residual object index to original index."""
    world = view.world
    sc = world.scenario
    keep = [int(i) for i in np.flatnonzero(view.status == 0)]
    objs = tuple(
        ObjectSpec(world.xy(int(view.obj_cell[i])), sc.objects[i].primitive, sc.objects[i].receptacle, sc.objects[i].name)
        for i in keep
    )
    res = Scenario(width=sc.width, height=sc.height, start=world.xy(view.cell), receptacles=sc.receptacles,
                   objects=objs, obstacles=sc.obstacles, cell_m=sc.cell_m, v_peak=sc.v_peak, t_toss=sc.t_toss,
                   t_pick=sc.t_pick, reach=sc.reach, name=sc.name, episode=sc.episode, seed=sc.seed)
    return res, keep


__all__ = ["EpisodeView", "as_state", "residual_scenario"]
