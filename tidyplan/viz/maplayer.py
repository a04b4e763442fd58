"""The robot's map under an instance: free, occupied and unknown cells in three greys, the cells
tidyplan blocks on top of a free map cell (inflation, the region rule, file obstacles) shaded, and
a metre scale bar, so a picture reads in the map's own units."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import to_rgba

from tidyplan.model.maps import FREE, OCCUPIED, UNKNOWN
from tidyplan.model.world import World
from tidyplan.viz._common import OBSTACLE

#: the three greys of a map: free, occupied, unknown (map_server's own picture, lighter)
MAP_GREYS = {FREE: "#f4f4f0", OCCUPIED: "#3c3c3c", UNKNOWN: "#b4b4b0"}


def map_image(world: World) -> np.ndarray:
    """RGBA per cell (rows bottom-up): the map's class greys, and blocked free cells shaded."""
    fr = world.scenario.map_frame
    h, w = fr.classes.shape
    img = np.zeros((h, w, 4))
    for cls, colour in MAP_GREYS.items():
        img[fr.classes == cls] = to_rgba(colour)
    blocked = ~world.static_free.copy()
    blocked[world.rec_cell] = False
    shade = blocked.reshape(h, w) & (fr.classes == FREE)
    img[shade] = to_rgba(OBSTACLE, 0.45)
    return img


def nice_length(span_m: float) -> float:
    """A round scale-bar length (1, 2 or 5 times a power of ten) of about a fifth of ``span_m``."""
    target = max(span_m / 5.0, 1e-9)
    p = 10 ** math.floor(math.log10(target))
    return max((m * p for m in (1, 2, 5) if m * p <= target), default=p)


def map_layer(ax: Axes, world: World) -> list:
    """Draw the map and a metre scale on ``ax``; return the artists (static: never change)."""
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    fr = world.scenario.map_frame
    h, w = fr.classes.shape
    arts = [ax.imshow(map_image(world), origin="lower", extent=(-0.5, w - 0.5, -0.5, h - 0.5),
                      interpolation="nearest", zorder=1)]
    length = nice_length(w * fr.cell_m)
    bar = AnchoredSizeBar(ax.transData, length / fr.cell_m, f"{length:g} m", "lower right", pad=0.3, sep=2,
                          color="black", frameon=True, size_vertical=max(h / 150.0, 0.15), fontproperties={"size": 7})
    bar.patch.set_alpha(0.7)
    arts.append(ax.add_artist(bar))
    return arts
