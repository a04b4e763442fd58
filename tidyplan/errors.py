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


class PlannerRefusedError(TidyplanError):
    """A planner declines an instance up front (e.g. value iteration that would not fit in memory)."""


class UnknownPlannerError(TidyplanError):
    """A planner name that neither the registry, the entry points nor ``module:Class`` resolve."""


class StepLimitError(InvalidPlanError):
    """A closed-loop episode did not finish within its step limit (``max_actions``).

    Not necessarily the planner's fault: under heavy noise (``dynamics:``) no controller may finish."""

    def __init__(self, step: int, limit: int, planner: str = ""):
        self.step, self.action, self.limit, self.planner = step, "-", limit, planner
        self.reason = f"episode not finished after {limit} actions"
        who = f"planner {planner!r}: " if planner else ""
        TidyplanError.__init__(self, f"{who}episode not finished within its step limit of {limit} actions "
                                     f"(20 x cells x (objects + 1) + 1000); heavy noise (dynamics:) can keep any "
                                     f"planner from finishing: lower the noise, or check that the planner does not loop")


class StrandedError(TidyplanError):
    """Noise (``dynamics:``) left the true floor in a state from which some object can never be
    done (e.g. a missed toss landed where nothing reaches it); the episode cannot be finished."""


class PlannerParameterError(UnknownPlannerError, ValueError):
    """A planner parameter outside its declared range (``tidyplan.planners.params``).

    A ``ValueError`` for the Python API and an ``UnknownPlannerError`` (what ``make_planner``
    raises for bad parameters), so the command line reports it in one line with exit code 2.
    The message names the planner and the parameter, the allowed range and the value given.
    """
