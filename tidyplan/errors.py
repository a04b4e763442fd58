"""Exceptions that tidyplan raises on purpose, each carrying a message a user can act on."""

from __future__ import annotations


class TidyplanError(Exception):
    """Base class of every deliberate tidyplan error (the CLI turns these into exit code 2)."""


class ScenarioError(TidyplanError):
    """A scenario file is malformed, invalid or infeasible.

    The message names the file, the field (dotted path, e.g. ``robot.start``) and what was expected.
    """

    def __init__(self, file: str, field: str, message: str):
        self.file = file
        self.field = field
        self.detail = message
        where = f"{file}: {field}" if field else file
        super().__init__(f"{where}: {message}")


class InfeasibleScenarioError(ScenarioError):
    """Some objects or receptacles can never be reached (SPEC section 5)."""


class InvalidPlanError(TidyplanError):
    """The simulator rejected a plan: an illegal action at ``step``."""

    def __init__(self, step: int, action: str, reason: str, planner: str = ""):
        self.step = step
        self.action = action
        self.reason = reason
        who = f" from planner {planner!r}" if planner else ""
        super().__init__(f"invalid plan{who}: step {step} ({action}): {reason}")


class FleetPlanError(InvalidPlanError):
    """The fleet judge (SPEC 9, ``tidyplan.fleet.judge``) rejected a plan, or a fleet plan is not
    well formed: the first violation, with the robot, its action index (``step``), the time it
    happens (None for a malformed plan), the cells involved and the kind (``collision at a vertex``,
    ``swap``, ``diagonal crossing``, ``over capacity``, ...). ``robot`` is None for the plan as a
    whole (wrong number of action lists, objects left when every list has ended)."""

    def __init__(self, robot: "int | None", step: int, action: str, reason: str, time: "float | None" = None,
                 cells: tuple = (), kind: str = "", planner: str = ""):
        self.step = step
        self.action = action
        self.reason = reason
        self.robot = robot
        self.time = time
        self.cells = tuple(cells)
        self.kind = kind
        who = f" from planner {planner!r}" if planner else ""
        at = f"robot {robot}, step {step} ({action})" if robot is not None else f"{action}"
        when = f" at t={time:.6f} s" if time is not None else ""
        TidyplanError.__init__(self, f"invalid fleet plan{who}: {at}{when}: {reason}")


class PlannerRefusedError(TidyplanError):
    """A planner declines an instance up front (e.g. value iteration that would not fit in memory)."""


class UnknownPlannerError(TidyplanError):
    """A planner name that neither the registry, the entry points nor ``module:Class`` resolve."""


class EpisodeFailedError(TidyplanError):
    """A closed-loop episode that cannot be finished although no action was illegal: the study
    records it as a failed episode of kind ``kind`` instead of blaming the planner's code."""

    kind = "episode failed"


class StrandedError(EpisodeFailedError):
    """An episode that no policy can finish any more: under ``observe:``, objects seen only after a
    place object was lifted block every way to its receptacle (kind ``stranded``); or noise
    (``dynamics:``) left some object where it can never be done (kind ``stranded by noise``, set by
    the study's judge)."""

    kind = "stranded"


class StepLimitError(EpisodeFailedError):
    """An episode ran into its step limit (``max_actions``); under heavy noise that is the noise,
    not the planner (``noisy`` says which)."""

    kind = "step limit"

    def __init__(self, message: str, noisy: bool = False):
        self.noisy = noisy
        super().__init__(message)

    @classmethod
    def after(cls, cap: int, planner: str, dynamics, deviations: int) -> "StepLimitError":
        """The error of an episode stopped at ``cap`` actions (``deviations`` of them went astray)
        under ``dynamics`` (a ``tidyplan.model.dynamics.Dynamics``)."""
        who = f"planner {planner!r}" if planner else "the controller"
        if dynamics.deterministic:
            return cls(f"episode not finished after {cap} actions (the step limit) with no noise: {who} "
                       f"loops or stalls", noisy=False)
        return cls(f"episode not finished after {cap} actions (the step limit) under noise: {deviations} of them "
                   f"went astray (slip {dynamics.slip:g}, grasp_fail {dynamics.grasp_fail:g}, toss_miss "
                   f"{dynamics.toss_miss:g}); with this much noise {who} cannot finish in time: lower the "
                   f"dynamics: probabilities or allow more actions (max_actions)", noisy=True)


class PlannerParameterError(UnknownPlannerError, ValueError):
    """A planner parameter outside its declared range (``tidyplan.planners.params``).

    A ``ValueError`` for the Python API and an ``UnknownPlannerError`` (what ``make_planner``
    raises for bad parameters), so the command line reports it in one line with exit code 2.
    The message names the planner and the parameter, the allowed range and the value given.
    """
