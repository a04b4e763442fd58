"""Result records returned by the seed methods."""

from __future__ import annotations

from dataclasses import dataclass, field

from tidyplan.seed.scene import Point


@dataclass(frozen=True)
class SeedStats:
    """Diagnostics of one seed run.

    Attributes:
        sweeps: value-iteration sweeps run (0 for the baseline).
        errors: max |V_new - V_old| after each sweep (empty for the baseline).
        rollout_steps: moves taken (MDP rollout steps; grid steps for the baseline).
        total_return: undiscounted sum of rewards along the rollout (None for the baseline).
        seconds: wall time of the method itself (value iteration + policy + rollout, or the
            baseline's planning), excluding table building.
        table_seconds: wall time to build the MDP's transition/reward tables (0 for the baseline).
        finished: whether every object was tossed or placed.
        n_status: number of status vectors (MDP only; 0 for the baseline).
        n_states: number of MDP states, (N+1)^2 * n_status (0 for the baseline).
        offgrid_loop_states: states whose off-grid self-loop pays a positive reward (MDP only).
        events: ``(step, kind, object, point)`` per toss/pick/place, ``kind`` in
            {"toss", "pick", "place"}; ``step`` indexes the path point where it happened.
    """

    sweeps: int = 0
    errors: list[float] = field(default_factory=list)
    rollout_steps: int = 0
    total_return: float | None = None
    seconds: float = 0.0
    table_seconds: float = 0.0
    finished: bool = True
    n_status: int = 0
    n_states: int = 0
    offgrid_loop_states: int = 0
    events: list[tuple[int, str, int, Point]] = field(default_factory=list)


@dataclass(frozen=True)
class SeedResult:
    """Outcome of one seed method on one scene.

    Attributes:
        time_s: the seed time metric (SEED-COMPAT section 2), seconds.
        distance: travelled distance in metres (sum of Euclidean step lengths).
        path: every lattice point visited, start included.
        order: object indices (scene order, toss first) in the order they were tossed or picked.
        stats: diagnostics.
    """

    time_s: float
    distance: float
    path: list[Point]
    order: list[int]
    stats: SeedStats
