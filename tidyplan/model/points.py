"""Points in metres: ``{m: [x, y]}`` wherever a scenario file gives a cell, converted to the cell
it falls on in the grid's metre frame (a map's origin and ``cell_m``; origin 0 without a map).

One generic parser (``point_to_cell``) serves every field that takes a cell (robot start,
receptacles, objects, obstacles, and later fleet starts), so each refusal names its field and
the cell the point falls on.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Optional

import tidyplan.model.limits as L
from tidyplan.errors import ScenarioError


class MetreFrame:
    """The metre frame of a grid: cell ``(i, j)`` covers ``origin + [i, i + 1) x [j, j + 1) * cell_m``."""

    def __init__(self, origin: tuple[float, float] = (0.0, 0.0), cell_m: float = 1.0):
        self.origin = (float(origin[0]), float(origin[1]))
        self.cell_m = float(cell_m)

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """The cell a point (metres) falls on (may be outside the grid)."""
        return (math.floor((x_m - self.origin[0]) / self.cell_m + 1e-9),
                math.floor((y_m - self.origin[1]) / self.cell_m + 1e-9))

    def metres_of(self, cell) -> tuple[float, float]:
        """The centre of a cell in metres."""
        return (self.origin[0] + (cell[0] + 0.5) * self.cell_m, self.origin[1] + (cell[1] + 0.5) * self.cell_m)


def is_metres(value: Any) -> bool:
    """True for a ``{m: [...]}`` entry."""
    return isinstance(value, dict) and "m" in value


def _numbers(value: Any, n: int, path: str, fld: str, what: str) -> list[float]:
    if set(value) != {"m"}:
        raise ScenarioError(path, fld, f"expected {{m: {what}}} (metres in the map frame), got keys "
                                       f"{L.quote(sorted(map(str, value)))}")
    v = value["m"]
    if not (isinstance(v, list) and len(v) == n and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
        raise ScenarioError(path, fld, f"expected {{m: {what}}} with {n} finite numbers (metres), got {L.quote(v)}")
    return [float(x) for x in v]


def point_to_cell(value: Any, frame: Any, width: int, height: int, path: str, fld: str,
                  why_blocked: Optional[Callable[[tuple[int, int]], Optional[str]]] = None) -> list[int]:
    """The cell ``[x, y]`` of a ``{m: [x, y]}`` point; refused outside the grid, or where
    ``why_blocked(cell)`` names a reason (e.g. an occupied map cell)."""
    x, y = _numbers(value, 2, path, fld, "[x, y]")
    c = frame.cell_of(x, y)
    _inside(c, (x, y), frame, width, height, path, fld)
    reason = why_blocked(c) if why_blocked is not None else None
    if reason:
        raise ScenarioError(path, fld, f"point [{x:g}, {y:g}] m falls on cell {list(c)}, which is {reason}; "
                                       f"move it onto a free cell")
    return [c[0], c[1]]


def rect_to_cells(value: Any, frame: Any, width: int, height: int, path: str, fld: str) -> list[int]:
    """An obstacle rect ``{m: [x0, y0, x1, y1]}`` as the inclusive cell rect its corners fall on."""
    x0, y0, x1, y1 = _numbers(value, 4, path, fld, "[x0, y0, x1, y1]")
    a, b = frame.cell_of(min(x0, x1), min(y0, y1)), frame.cell_of(max(x0, x1), max(y0, y1))
    for c, p in ((a, (x0, y0)), (b, (x1, y1))):
        _inside(c, p, frame, width, height, path, fld)
    return [a[0], a[1], b[0], b[1]]


def _inside(c: tuple[int, int], p: tuple[float, float], frame: Any, width: int, height: int, path: str,
            fld: str) -> None:
    if 0 <= c[0] < width and 0 <= c[1] < height:
        return
    (ox, oy), s = frame.origin, frame.cell_m
    raise ScenarioError(path, fld, f"point [{p[0]:g}, {p[1]:g}] m falls on cell {list(c)}, outside the "
                                   f"{width}x{height} grid (x in {ox:g}..{ox + width * s:g} m, y in "
                                   f"{oy:g}..{oy + height * s:g} m)")
