"""Shared pieces of the figures: Agg figures without pyplot state, colours, statistics, saving.

Every figure is a ``matplotlib.figure.Figure`` attached to its own ``FigureCanvasAgg``, so nothing
here touches pyplot's global figure registry or the user's backend, and figures are freed by the
garbage collector like any other object.
"""

from __future__ import annotations

import math
import zlib
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

# tab10 without its grey (index 7), which is kept for obstacles and the greedy baseline.
_TAB10 = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf"]
_TAB20_EXTRA = ["#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2", "#dbdb8d", "#9edae5"]
# planners: the built-ins have fixed, distinct hues (no red: it marks refused runs; no grey: it is
# greedy's); any other planner takes a hue from _PLUGIN_HUES by a hash of its name
_BUILTIN = {"vi": "#9467bd", "rtdp": "#1f77b4", "ordering": "#ff7f0e", "mcts": "#2ca02c", "ortools": "#8c564b"}
_PLUGIN_HUES = ["#e377c2", "#17becf", "#d4a017", "#7b4173", "#637939", "#393b79", "#e6550d", "#1b9e77"]
OBSTACLE = "#4a4a4a"
FLOOR = "#f6f5f0"
ROBOT = "#1b1b2f"
TRAIL = "#3a6ea5"
GREEDY = "#555555"


def new_figure(width_in: float, height_in: float, *, constrained: bool = True) -> Figure:
    """A figure on its own Agg canvas (no pyplot, no interactive backend)."""
    fig = Figure(figsize=(width_in, height_in), layout="constrained" if constrained else None)
    FigureCanvasAgg(fig)
    return fig


def palette(k: int) -> str:
    """The k-th categorical colour (receptacles)."""
    colours = _TAB10 + _TAB20_EXTRA
    return colours[k % len(colours)]


def planner_colours(names: Iterable[str]) -> dict[str, str]:
    """A colour per planner, the same in every figure: greedy is grey, each built-in planner has
    its own fixed hue, and any other name takes the hue a hash of the name picks from the rest
    (moving to the next free one only if two such names collide within one figure)."""
    out: dict[str, str] = {}
    used: set[int] = set()
    for name in sorted(set(names)):
        if name == "greedy":
            out[name] = GREEDY
        elif name in _BUILTIN:
            out[name] = _BUILTIN[name]
        else:
            slot = zlib.crc32(name.encode()) % len(_PLUGIN_HUES)
            while slot in used and len(used) < len(_PLUGIN_HUES):
                slot = (slot + 1) % len(_PLUGIN_HUES)
            used.add(slot)
            out[name] = _PLUGIN_HUES[slot]
    return out


def mean_ci(values: Sequence[float]) -> tuple[float, float, int]:
    """(mean, 95% half-width 1.96 * s / sqrt(n) with the sample std, n); the half-width is 0 for n < 2."""
    v = np.asarray([float(x) for x in values], dtype=np.float64)
    n = len(v)
    if n == 0:
        return math.nan, math.nan, 0
    if n == 1:
        return float(v[0]), 0.0, 1
    return float(v.mean()), float(1.96 * v.std(ddof=1) / math.sqrt(n)), n


def ordered_unique(values: Iterable) -> list:
    """Distinct values in order of first appearance (records keep the suite's scenario order)."""
    seen: dict = {}
    for v in values:
        seen.setdefault(v, None)
    return list(seen)


def stem_paths(path_stem) -> tuple[Path, Path]:
    """``stem.png`` and ``stem.svg``; a stem already ending in .png/.svg loses that suffix (a stem
    with other dots, e.g. ``results/v1.2/budget``, is kept whole)."""
    s = str(path_stem)
    for suffix in (".png", ".svg"):
        if s.lower().endswith(suffix):
            s = s[: -len(suffix)]
    return Path(s + ".png"), Path(s + ".svg")


def save_png_svg(fig: Figure, path_stem) -> list[Path]:
    """Write the figure as PNG (150 dpi) and SVG (no date metadata, so reruns give equal files)."""
    png, svg = stem_paths(path_stem)
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=150)
    fig.savefig(svg, metadata={"Date": None})
    return [png, svg]
