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

from tidyplan.errors import InvalidPlanError, StepLimitError
from tidyplan.model.actions import action_name
from tidyplan.model.dynamics import sample_step
from tidyplan.model.mdp import CleanupMDP
from tidyplan.model.observation import EpisodeView, residual_scenario
from tidyplan.model.paths import SQRT2
from tidyplan.model.simulate import REASONS
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, Planner
from tidyplan.planners.policy import Controller, ReplanController
from tidyplan.study.failures import raise_if_stranded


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

    @classmethod
    def tallied(cls, tally: "StepTally", n_actions: int, replans: int, plan_s: float, **more):
        """The result of an episode whose judge counted ``tally`` (``more``: a subclass's fields)."""
        return cls(tally.t_travel + tally.handling, tally.t_travel, tally.handling, n_actions, tally.deviations,
                   replans, plan_s, tally.path, **more)


def controller_for(planner: Planner, mdp: CleanupMDP, budget: Optional[Budget] = None) -> Controller:
    """The controller of one episode: ``planner.controller(mdp, budget)``. (A plug-in class with
    ``plan`` that does not derive from ``Planner`` gets the re-planning controller, as
    ``Planner.controller`` would give it.)"""
    if not isinstance(planner, Planner):
        return ReplanController(planner, budget, mdp)
    return planner.controller(mdp, budget)


@dataclass
class StepTally:
    """An episode's time as its judge counts it, one action at a time: moves by kind (orthogonal,
    diagonal: travel is ``s_per_cell * (orth + sqrt2 * diag)``, summed once as the simulator does),
    handling seconds, deviations and the cell path. Shared by ``run_episode`` and the
    partial-observability judge."""

    world: World
    path: list
    orth: int = 0
    diag: int = 0
    handling: float = 0.0
    deviations: int = 0

    def add(self, a: int, cell: int, new_cell: int, sec: float, deviated: bool) -> None:
        if a < 8:
            w = self.world.width
            if abs(new_cell % w - cell % w) and abs(new_cell // w - cell // w):
                self.diag += 1
            else:
                self.orth += 1
            self.path.append(int(new_cell))
        else:
            self.handling += sec
        self.deviations += bool(deviated)

    @property
    def t_travel(self) -> float:
        return self.world.s_per_cell * (self.orth + self.diag * SQRT2)


def run_episode(world: World, controller: Controller, rng: np.random.Generator, *, planner: str = "",
                max_actions: Optional[int] = None) -> EpisodeResult:
    """Run one closed-loop episode of ``controller`` on ``world`` under its scenario's dynamics.

    Raises ``InvalidPlanError`` on an illegal action, ``StepLimitError`` after ``max_actions``
    (default 20 x cells x (objects + 1) + 1000), and ``StrandedError`` when the controller fails
    (or runs out of steps) after noise left some object where it can never be done."""
    sc = world.scenario
    dyn = sc.dynamics.as_array()
    n = world.n_objects
    free = world.enterable()
    status = np.zeros(n, dtype=np.int8)
    obj_cell = world.obj_cell.copy()
    cell, carried = world.start, -1
    view = EpisodeView(world, cell, carried, status, obj_cell)
    cap = max_actions or 20 * world.n_cells * (n + 1) + 1000
    tally = StepTally(world, [cell])
    k = 0
    t_plan0 = controller.plan_s
    while np.any(status != 2):
        view.cell, view.carried = cell, carried
        try:
            if k >= cap:
                raise StepLimitError.after(cap, planner, sc.dynamics, tally.deviations)
            a = int(controller.act(view))
        except Exception as exc:
            raise_if_stranded(exc, world, cell, carried, status, obj_cell, tally.deviations)
            raise
        u1, u2 = rng.random(2)
        new_cell, new_carried, sec, deviated, code = sample_step(
            free, obj_cell, world.obj_toss, world.obj_rec, world.rec_cell, status, world.width, world.height,
            world.reach, world.s_per_cell, world.t_toss, world.t_pick, dyn, cell, carried, a, u1, u2)
        if code > 0:
            raise InvalidPlanError(k, action_name(a), REASONS.get(int(code), "illegal action")
                                   + f" (robot at {list(world.xy(cell))})", planner)
        tally.add(a, cell, int(new_cell), sec, bool(deviated))
        cell, carried = int(new_cell), int(new_carried)
        controller.notify(bool(deviated))
        k += 1
    return EpisodeResult.tallied(tally, k, controller.replans, controller.plan_s - t_plan0)


__all__ = ["Controller", "EpisodeView", "EpisodeResult", "ReplanController", "StepTally", "controller_for", "run_episode",
           "residual_scenario"]
