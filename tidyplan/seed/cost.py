"""The seed's time metric, shared by both seed methods (SEED-COMPAT section 2)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from tidyplan.seed.scene import Point, SeedScene

#: Robot speed used by the seed (m/s); one lattice step is one metre.
SPEED = 0.45
#: Handling time of one toss (s).
T_TOSS = 4.0
#: Handling time of one pick or one place (s); a place object costs both.
T_PICK = 2.5


def path_distance(path: Sequence[Point]) -> float:
    """Sum of the Euclidean lengths of consecutive points of ``path`` (metres).

    Each step length is the square root of an exact integer sum, as in the seed; repeated points add 0.
    """
    dist = 0.0
    for (x0, y0), (x1, y1) in zip(path, path[1:]):
        dx, dy = x1 - x0, y1 - y0
        dist += math.sqrt(dx * dx + dy * dy)
    return dist


def seed_time(scene: SeedScene, distance: float) -> float:
    """Seed time of a run of ``distance`` metres: travel plus the full handling terms of the scene.

    The handling terms always use all of the scene's objects, finished or not (a seed quirk).
    """
    return 2 * distance / SPEED + T_TOSS * scene.nT + 2 * T_PICK * scene.nP
