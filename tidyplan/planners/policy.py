"""The closed-loop contract: a planner (parameters only) makes a controller (runtime state).

Open loop, a planner's ``plan(mdp, budget)`` returns a whole plan that the simulator replays.
Closed loop (noise, and later partial observability), the episode runner asks a *controller* for
one primitive action at a time and tells it whether the last action did what was intended:

    ctl = planner.controller(mdp, budget)       # start: the MDP and the per-decision budget
    a = ctl.act(view)                            # view: an EpisodeView, or a plain State
    ctl.notify(deviated)                         # after the outcome was sampled

Every planner has ``controller``: ``Planner.controller`` returns the re-planning controller
(follow the deterministic plan, re-plan after a deviation); planners that model the noise or keep
a search tree between decisions (``vi``, ``rtdp``, ``mcts``) return their own. The split follows
POMDPs.jl's solver / policy: the planner can be shared between episodes and processes, each
controller belongs to one episode.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Optional, Protocol, Union, runtime_checkable

if TYPE_CHECKING:  # pragma: no cover
    from tidyplan.model.mdp import State
    from tidyplan.planners.base import Budget
    from tidyplan.study.closed_loop import EpisodeView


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


__all__ = ["Controller"]
