"""Closed-loop evaluation under stochastic dynamics: act, sample the outcome, ask again.

This is the simulator of the stochastic model (docs/dynamics.md): it checks every intended action,
draws its outcome from the episode's generator (two uniforms per action), and adds up the seconds.
A *controller* (the ``Controller`` protocol of ``tidyplan.planners.policy``) chooses the actions:
``planner.controller(mdp, budget)`` makes one per episode. Planners that model the noise (``vi``,
``rtdp``, ``mcts``) provide their own; every other planner gets ``ReplanController``, which follows
the planner's deterministic plan and re-plans from the actual state after any outcome that differs
from the intended one. With all probabilities 0 nothing deviates and the episode is
exactly the open-loop replay of ``simulate``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from tidyplan.errors import InvalidPlanError
from tidyplan.model.actions import action_name
from tidyplan.model.dynamics import sample_step
from tidyplan.model.mdp import CleanupMDP
from tidyplan.model.observation import EpisodeView, residual_scenario
from tidyplan.model.paths import SQRT2
from tidyplan.model.simulate import REASONS
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, Planner
from tidyplan.planners.policy import Controller, ReplanController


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


def controller_for(planner: Planner, mdp: CleanupMDP, budget: Optional[Budget] = None) -> Controller:
    """The controller of one episode: ``planner.controller(mdp, budget)``. (A plug-in class with
    ``plan`` that does not derive from ``Planner`` gets the re-planning controller, as
    ``Planner.controller`` would give it.)"""
    if not isinstance(planner, Planner):
        return ReplanController(planner, budget, mdp)
    return planner.controller(mdp, budget)


def run_episode(world: World, controller: Controller, rng: np.random.Generator, *, planner: str = "",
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
    t_plan0 = controller.plan_s
    while np.any(status != 2):
        if k >= cap:
            raise InvalidPlanError(k, "-", f"episode not finished after {cap} actions", planner)
        view.cell, view.carried = cell, carried
        a = int(controller.act(view))
        u1, u2 = rng.random(2)
        new_cell, new_carried, sec, deviated, code = sample_step(
            free, obj_cell, world.obj_toss, world.obj_rec, world.rec_cell, status, world.width, world.height,
            world.reach, world.s_per_cell, world.t_toss, world.t_pick, dyn, cell, carried, a, u1, u2)
        if code > 0:
            raise InvalidPlanError(k, action_name(a), REASONS.get(int(code), "illegal action")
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
        controller.notify(bool(deviated))
        k += 1
    t_travel = world.s_per_cell * (orth + diag * SQRT2)
    return EpisodeResult(t_travel + handling, t_travel, handling, k, deviations, controller.replans,
                         controller.plan_s - t_plan0, path)


__all__ = ["Controller", "EpisodeView", "EpisodeResult", "ReplanController", "controller_for", "run_episode",
           "residual_scenario"]
