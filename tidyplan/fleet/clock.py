"""A robot's clock as the fleet judge keeps it, shared by the judge and the path layer (SIPP).

Times are compared as integer nanoseconds (SPEC 6's 1e-9 s rounding) of one float expression:
travel ``s * (orth + diag * SQRT2)`` plus handling plus the waits summed in plan order, the way
``simulate`` computes ``t_total``. Summing rounded step durations instead drifts from it by up to
half a nanosecond per diagonal, and a move planned to touch another robot's interval then overlaps
it in the judge. So whoever plans times computes them with this one clock.
"""

from __future__ import annotations

import math

SQRT2 = math.sqrt(2.0)


def key(t: float) -> int:
    """A time as integer nanoseconds: equal instants compare equal (SPEC 6's 1e-9 s rounding)."""
    return round(t * 1e9)


class RobotClock:
    """A robot's elapsed seconds, kept as counts so that it is computed as ``simulate`` computes it."""

    def __init__(self, s_per_cell: float, t_toss: float, t_pick: float):
        self.s, self.t_toss, self.t_pick = s_per_cell, t_toss, t_pick
        self.orth = self.diag = self.toss = self.handled = 0
        self.wait = 0.0

    @property
    def travel(self) -> float:
        return self.travel_of(self.orth, self.diag)

    def travel_of(self, orth: int, diag: int) -> float:
        """Travel seconds after ``orth`` orthogonal and ``diag`` diagonal moves in all."""
        return self.s * (orth + diag * SQRT2)

    @property
    def handling(self) -> float:
        return self.toss * self.t_toss + self.handled * self.t_pick

    @property
    def now(self) -> float:
        return self.travel + self.handling + self.wait

    def key_at(self, orth: int, diag: int, wait: float) -> int:
        """The ns key of this robot's time with these totals of moves and waits (handling as now)."""
        return key(self.travel_of(orth, diag) + self.handling + wait)
