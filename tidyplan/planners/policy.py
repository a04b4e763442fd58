"""The closed-loop contract: a planner (parameters only) makes a controller (runtime state).

Open loop, a planner's ``plan(mdp, budget)`` returns a whole plan that the simulator replays.
Closed loop (noise, and later partial observability), the episode runner asks a *controller* for
one primitive action at a time and tells it whether the last action did what was intended:

    ctl = planner.controller(mdp, budget)       # start: the MDP and the per-decision budget
    a = ctl.act(view)                            # view: an EpisodeView, or a plain State
    ctl.notify(deviated)                         # after the outcome was sampled

Every planner has ``controller``: ``Planner.controller`` returns the re-planning controller
(``ReplanController``: follow the deterministic plan, re-plan after a deviation); planners that
model the noise or keep a search tree between decisions (``vi``, ``rtdp``, ``mcts``) return their
own. The split follows POMDPs.jl's solver / policy: the planner can be shared between episodes and
processes, each controller belongs to one episode.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Optional, Protocol, Union, runtime_checkable

import numpy as np

from tidyplan.errors import InvalidPlanError
from tidyplan.model.actions import PICK0, PLACE
from tidyplan.model.mdp import CleanupMDP, State
from tidyplan.model.observation import EpisodeView, residual_scenario
from tidyplan.model.world import World

if TYPE_CHECKING:  # pragma: no cover
    from tidyplan.planners.base import Budget, Planner


@runtime_checkable
class Controller(Protocol):
    """One episode's closed-loop policy.

    ``plan_s`` is the seconds spent choosing actions so far (what the record reports as
    ``plan_s``), ``replans`` how many decisions ran a search or a re-plan.
    """

    plan_s: float
    replans: int

    def act(self, view: "Union[EpisodeView, State]", budget: "Optional[Budget]" = None) -> int:
        """The primitive action to take now; ``budget`` overrides the controller's for this call."""
        ...

    def notify(self, deviated: bool) -> None:
        """The last action's outcome differed from the intended one (``True``) or not."""
        ...


class ReplanController:
    """Follow a planner's deterministic plan; after a deviation, re-plan from the actual state.

    While carrying, the rest is forced (nothing can be picked): drive to the receptacle, place.
    ``act`` takes an ``EpisodeView``, or a ``State`` of ``mdp`` when one was given.
    """

    def __init__(self, planner: "Planner", budget: "Optional[Budget]" = None, mdp: Optional[CleanupMDP] = None):
        self.planner = planner
        self.budget = budget
        self.mdp = mdp
        self.queue: list[int] = []
        self.replans = 0
        self.plan_s = 0.0

    def notify(self, deviated: bool) -> None:
        if deviated:
            self.queue.clear()

    def act(self, view: Union[EpisodeView, State], budget: "Optional[Budget]" = None) -> int:
        if not isinstance(view, EpisodeView):
            if self.mdp is None:
                raise ValueError("ReplanController.act: a plain State needs the controller's mdp "
                                 "(planner.controller(mdp)); pass an EpisodeView otherwise")
            view = EpisodeView.of_state(self.mdp.world, State(*(int(v) for v in view)))
        if not self.queue:
            self._replan(view, self.budget if budget is None else budget)
        return self.queue.pop(0)

    def _replan(self, view: EpisodeView, budget: "Optional[Budget]") -> None:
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
                raise InvalidPlanError(0, "place", "the carried object's receptacle cannot be reached",
                                       getattr(self.planner, "name", ""))
            self.queue = leg.moves + [PLACE]
        else:
            res, keep = residual_scenario(view)
            mdp = CleanupMDP(World.from_scenario(res))
            plan = self.planner.plan(mdp, budget)
            self.queue = [a if a < PICK0 else PICK0 + keep[a - PICK0] for a in plan.actions.tolist()]
        self.plan_s += time.perf_counter() - t0


__all__ = ["Controller", "ReplanController"]
