"""Closed-loop evaluation under stochastic dynamics: act, sample the outcome, ask again.

This is the simulator of the stochastic model (docs/dynamics.md): it checks every intended action,
draws its outcome from the episode's generator (two uniforms per action), and adds up the seconds.
A *controller* chooses the actions. Planners that model the noise (``vi``, ``rtdp``) provide their
own through ``controller(mdp, budget)``; every other planner is wrapped in ``ReplanController``,
which follows the planner's deterministic plan and re-plans from the actual state after any outcome
that differs from the intended one. With all probabilities 0 nothing deviates and the episode is
exactly the open-loop replay of ``simulate``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from tidyplan.model.actions import PLACE, PICK0, action_name
from tidyplan.model.dynamics import sample_step
from tidyplan.errors import InvalidPlanError
from tidyplan.model.mdp import MAX_MASK_OBJECTS, CleanupMDP, State
from tidyplan.model.paths import SQRT2
from tidyplan.model.scenario import ObjectSpec, Scenario
from tidyplan.model.simulate import _REASONS
from tidyplan.model.world import World


@dataclass
class EpisodeView:
    """What a controller sees: the true world and the robot's actual situation."""

    world: World
    cell: int
    carried: int
    status: np.ndarray  # per object: 0 on the floor, 1 carried, 2 done
    obj_cell: np.ndarray  # current object cells (a missed toss moves an object)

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


@dataclass
class EpisodeResult:
    """One closed-loop episode: times in seconds (replayed here), counts, and the cell path."""

    t_total: float
    t_travel: float
    t_handling: float
    n_actions: int
    deviations: int
    replans: int
    plan_s: float
    path: list = field(repr=False, default_factory=list)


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


class ReplanController:
    """Follow a planner's deterministic plan; after a deviation, re-plan from the actual state.

    While carrying, the rest is forced (nothing can be picked): drive to the receptacle, place.
    """

    def __init__(self, planner, budget=None):
        self.planner = planner
        self.budget = budget
        self.queue: list[int] = []
        self.replans = 0
        self.plan_s = 0.0

    def notify(self, deviated: bool) -> None:
        if deviated:
            self.queue.clear()

    def act(self, view: EpisodeView) -> int:
        if not self.queue:
            self._replan(view)
        return self.queue.pop(0)

    def _replan(self, view: EpisodeView) -> None:
        from tidyplan.model.legs import plan_leg

        t0 = time.perf_counter()
        self.replans += 1
        if view.carried >= 0:
            res, _ = residual_scenario(view)
            mdp = CleanupMDP(World.from_scenario(res))
            world = view.world
            leg = plan_leg(mdp, np.ones(mdp.n_objects, dtype=np.bool_), view.cell,
                           int(world.rec_cell[world.obj_rec[view.carried]]))
            if leg is None:
                raise InvalidPlanError(0, "place", "the carried object's receptacle cannot be reached", self._name)
            self.queue = leg.moves + [PLACE]
        else:
            res, keep = residual_scenario(view)
            mdp = CleanupMDP(World.from_scenario(res))
            plan = self.planner.plan(mdp, self.budget)
            self.queue = [a if a < PICK0 else PICK0 + keep[a - PICK0] for a in plan.actions.tolist()]
        self.plan_s += time.perf_counter() - t0

    @property
    def _name(self) -> str:
        return getattr(self.planner, "name", "")


def controller_for(planner, mdp: CleanupMDP, budget=None):
    """The planner's own controller if it models the noise, else a ReplanController."""
    make = getattr(planner, "controller", None)
    return make(mdp, budget) if callable(make) else ReplanController(planner, budget)


def run_episode(world: World, controller, rng: np.random.Generator, *, planner: str = "",
                max_actions: Optional[int] = None) -> EpisodeResult:
    """Run one closed-loop episode of ``controller`` on ``world`` under its scenario's dynamics."""
    sc = world.scenario
    dyn = sc.dynamics.as_array()
    n = world.n_objects
    free = world.enterable()
    status = np.zeros(n, dtype=np.int8)
    obj_cell = world.obj_cell.copy()
    cell, carried = world.start, -1
    view = EpisodeView(world, cell, carried, status, obj_cell)
    cap = max_actions or 20 * world.n_cells * (n + 1) + 1000
    orth = diag = 0
    handling = 0.0
    deviations = 0
    path = [cell]
    k = 0
    t_plan0 = getattr(controller, "plan_s", 0.0)
    wall = 0.0
    while np.any(status != 2):
        if k >= cap:
            raise InvalidPlanError(k, "-", f"episode not finished after {cap} actions", planner)
        view.cell, view.carried = cell, carried
        t0 = time.perf_counter()
        a = int(controller.act(view))
        wall += time.perf_counter() - t0
        u1, u2 = rng.random(2)
        new_cell, new_carried, sec, deviated, code = sample_step(
            free, obj_cell, world.obj_toss, world.obj_rec, world.rec_cell, status, world.width, world.height,
            world.reach, world.s_per_cell, world.t_toss, world.t_pick, dyn, cell, carried, a, u1, u2)
        if code > 0:
            raise InvalidPlanError(k, action_name(a), _REASONS.get(int(code), "illegal action")
                                   + f" (robot at {list(world.xy(cell))})", planner)
        if a < 8:
            dx = abs(new_cell % world.width - cell % world.width)
            dy = abs(new_cell // world.width - cell // world.width)
            if dx and dy:
                diag += 1
            else:
                orth += 1
            path.append(int(new_cell))
        else:
            handling += sec
        cell, carried = int(new_cell), int(new_carried)
        deviations += bool(deviated)
        notify = getattr(controller, "notify", None)
        if notify:
            notify(bool(deviated))
        k += 1
    t_travel = world.s_per_cell * (orth + diag * SQRT2)
    plan_s = getattr(controller, "plan_s", None)
    plan_s = (plan_s - t_plan0) if plan_s is not None else wall
    return EpisodeResult(t_travel + handling, t_travel, handling, k, deviations,
                         getattr(controller, "replans", 0), plan_s, path)


__all__ = ["EpisodeView", "EpisodeResult", "ReplanController", "controller_for", "run_episode", "residual_scenario"]
