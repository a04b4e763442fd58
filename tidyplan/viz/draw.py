"""Drawing one instance: floor, obstacles, receptacles, objects, robot, carried object and trail.

``InstanceView`` creates every artist once and ``update`` only moves or hides them, so the animation
redraws a frame without rebuilding the scene. ``draw_instance`` is one view, updated once.
Coordinates are cell centres: cell ``y * W + x`` is drawn at ``(x, y)``, origin bottom-left, N up.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import matplotlib.patheffects as pe
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle, RegularPolygon
from matplotlib.ticker import MaxNLocator

from tidyplan.model.world import World
from tidyplan.viz._common import FLOOR, OBSTACLE, ROBOT, TRAIL, new_figure, palette

_OUTLINE = [pe.withStroke(linewidth=2.5, foreground="white")]


#: longest object name drawn on the floor; longer (or absent) names are drawn as the index
MAX_LABEL = 8


def object_label(world: World, i: int) -> str:
    """The short label of object ``i``: the name the file gives it when there is one of at most
    ``MAX_LABEL`` characters, else its index (the loader names unnamed objects ``toss3`` and
    ``place4``, after primitive and index; those are drawn as the index too)."""
    o = world.scenario.objects[i]
    name = (o.name or "").strip()
    if not name or name == f"{o.primitive}{i}" or len(name) > MAX_LABEL:
        return str(i)
    return name


def item_scale(world: World) -> float:
    """Size of items in cells: 1 on small floors, larger on big ones so items stay visible."""
    return max(1.0, max(world.width, world.height) / 30.0)


def _font(world: World, small: bool = False) -> float:
    side = max(world.width, world.height)
    size = float(np.clip(120.0 / side, 5.0, 9.0))
    return max(4.5, size - 1.5) if small else size


def legend_handles() -> list[Line2D]:
    """Legend entries for the instance symbols (colour encodes the receptacle, so they are neutral)."""
    grey = "#9a9a9a"
    return [
        Line2D([], [], ls="", marker="o", ms=8, mfc=grey, mec="white", label="toss object"),
        Line2D([], [], ls="", marker="s", ms=7, mfc=grey, mec="white", label="place object"),
        Line2D([], [], ls="", marker="s", ms=10, mfc=grey, mec="black", mew=1.5, label="receptacle"),
        Line2D([], [], ls="", marker="h", ms=10, mfc=ROBOT, mec="white", label="robot"),
        Line2D([], [], ls="", marker="s", ms=10, mfc=OBSTACLE, mec=OBSTACLE, label="obstacle"),
        Line2D([], [], ls="", marker="x", ms=6, mew=1.5, color=ROBOT, label="start"),
        Line2D([], [], color=TRAIL, lw=2.5, alpha=0.75, label="trail"),
    ]


class InstanceView:
    """The artists of one instance on one Axes; ``update`` shows a state of the cleaning.

    ``labels``: write each object's label, its short name or index (``object_label``; default:
    when there are at most 120 objects).
    """

    def __init__(self, world: World, ax: Axes, *, labels: Optional[bool] = None):
        self.world, self.ax = world, ax
        w, h = world.width, world.height
        u = item_scale(world)
        self.u = u
        ax.set_xlim(-0.5, w - 0.5)
        ax.set_ylim(-0.5, h - 0.5)
        ax.set_aspect("equal")
        ax.set_facecolor(FLOOR)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True, nbins=8))
        ax.yaxis.set_major_locator(MaxNLocator(integer=True, nbins=8))
        ax.tick_params(labelsize=7, length=2)
        if max(w, h) <= 40:  # cell grid lines only where cells are big enough to see
            ax.set_xticks(np.arange(-0.5, w, 1.0), minor=True)
            ax.set_yticks(np.arange(-0.5, h, 1.0), minor=True)
            ax.grid(which="minor", color="#dcdcd4", lw=0.5)
            ax.tick_params(which="minor", length=0)

        # obstacles: one image, cheap even on 100x100 floors
        obstacle = ~world.static_free.copy()
        obstacle[world.rec_cell] = False
        img = np.zeros((h, w, 4))
        img[obstacle.reshape(h, w)] = to_rgba(OBSTACLE)
        # artists that never change: the animation bakes them into one background image
        if getattr(world.scenario, "map_frame", None) is not None:  # the robot's map: viz/maplayer.py
            from tidyplan.viz.maplayer import map_layer

            self.static: list = map_layer(ax, world)
        else:
            self.static = [ax.imshow(img, origin="lower", extent=(-0.5, w - 0.5, -0.5, h - 0.5),
                                     interpolation="nearest", zorder=1)]

        fs = _font(world)
        self.rec_colour = [palette(j) for j in range(len(world.rec_cell))]
        for j, (name, _) in enumerate(world.scenario.receptacles):
            x, y = world.xy(world.rec_cell[j])
            self.static.append(ax.add_patch(Rectangle((x - 0.5 * u, y - 0.5 * u), u, u, fc=self.rec_colour[j],
                                                      ec="black", lw=1.5, zorder=3)))
            above = y + 0.6 * u + 0.6 < h - 0.5
            # keep the name inside the floor: left-align it near the left edge, right-align near the right
            ha, tx = "center", x
            if x < 0.15 * w:
                ha, tx = "left", x - 0.5 * u
            elif x > 0.85 * w:
                ha, tx = "right", x + 0.5 * u
            self.static.append(ax.text(tx, y + (0.6 * u if above else -0.6 * u), name.replace("_", " "), ha=ha,
                                       va="bottom" if above else "top", fontsize=fs, zorder=8,
                                       path_effects=_OUTLINE))

        sx, sy = world.xy(world.start)
        (self.start_marker,) = ax.plot([sx], [sy], ls="", marker="x", ms=6, mew=1.5, color=ROBOT, zorder=2.5)
        self.static.append(self.start_marker)

        self.obj_patches, self.obj_texts = [], []
        label = world.n_objects <= 120 if labels is None else labels
        # on small floors the index sits on the object; on big ones beside it, so the colour shows
        self._label_off = 0.0 if u == 1.0 else 0.3 * u
        for i in range(world.n_objects):
            x, y = world.xy(world.obj_cell[i])
            colour = self.rec_colour[world.obj_rec[i]]
            self.obj_patches.append(ax.add_patch(self._object_patch(bool(world.obj_toss[i]), x, y, 1.0, colour)))
            if label:
                self.obj_texts.append(self._index_text(object_label(world, i), x + self._label_off,
                                                       y + self._label_off))

        self.trail = Line2D([], [], color=TRAIL, lw=2.5 if max(w, h) <= 40 else 1.2, alpha=0.75, zorder=2,
                            solid_capstyle="round", solid_joinstyle="round")
        ax.add_line(self.trail)
        self.robot = RegularPolygon((0, 0), numVertices=6, radius=0.48 * u, fc=ROBOT, ec="white", lw=1.2, zorder=7)
        ax.add_patch(self.robot)
        self.carried_patch = None
        self.carried_text = self._index_text("0", 0, 0, zorder=10, visible=False)

    def _index_text(self, text: str, x: float, y: float, **kw):
        on_top = self._label_off == 0.0
        # white on the object with a dark outline; beside it, plain dark text (outlines are drawn as
        # paths, which made big-floor animation frames several times slower)
        return self.ax.text(
            x, y, text, ha="center" if on_top else "left", va="center" if on_top else "bottom",
            fontsize=_font(self.world, True), fontweight="bold", zorder=kw.pop("zorder", 5),
            color="white" if on_top else "#202020",
            path_effects=[pe.withStroke(linewidth=1.5, foreground="black")] if on_top else None, **kw)

    def _object_patch(self, toss: bool, x: float, y: float, scale: float, colour: str, *, carried: bool = False):
        u = self.u * scale
        ec, lw, z = ("black", 1.2, 9) if carried else ("white", 0.8, 4)
        if toss:
            return Circle((x, y), 0.36 * u, fc=colour, ec=ec, lw=lw, zorder=z)
        return Rectangle((x - 0.33 * u, y - 0.33 * u), 0.66 * u, 0.66 * u, fc=colour, ec=ec, lw=lw, zorder=z)

    def show_moving(self, visible: bool) -> None:
        """Show or hide the robot and the trail (hidden while the animation bakes its background)."""
        self.robot.set_visible(visible)
        self.trail.set_visible(visible)

    def update(self, *, on_floor: Optional[np.ndarray] = None, carried: Optional[int] = None,
               robot_cell: Optional[int] = None, trail: Optional[Sequence[int]] = None) -> None:
        """Show the objects flagged ``on_floor`` (default all), the robot on ``robot_cell`` (default
        the start) holding ``carried`` (None or -1: nothing) and the ``trail`` of cells (default none)."""
        world = self.world
        floor = np.ones(world.n_objects, dtype=bool) if on_floor is None else np.asarray(on_floor, dtype=bool)
        for i, patch in enumerate(self.obj_patches):
            patch.set_visible(bool(floor[i]))
            if self.obj_texts:
                self.obj_texts[i].set_visible(bool(floor[i]))
        rx, ry = world.xy(world.start if robot_cell is None else robot_cell)
        self.robot.xy = (rx, ry)
        if trail is not None and len(trail) > 0:
            cells = np.asarray(trail, dtype=np.int64)
            self.trail.set_data(cells % world.width, cells // world.width)
        else:
            self.trail.set_data([], [])
        if self.carried_patch is not None:
            self.carried_patch.remove()
            self.carried_patch = None
        self.carried_text.set_visible(False)
        if carried is not None and carried >= 0:
            off = 0.42 * self.u  # upper right of the robot, on top of it: "in the gripper"
            cx, cy = rx + off, ry + off
            colour = self.rec_colour[world.obj_rec[carried]]
            self.carried_patch = self.ax.add_patch(
                self._object_patch(bool(world.obj_toss[carried]), cx, cy, 0.8, colour, carried=True))
            if self.obj_texts:
                self.carried_text.set_position((cx + self._label_off, cy + self._label_off))
                self.carried_text.set_text(object_label(world, int(carried)))
                self.carried_text.set_visible(True)


def instance_figure(world: World, panels: int = 1, *, panel_in: float = 5.0, title_lines: int = 1,
                    legend_rows: int = 2, suptitle: bool = False) -> tuple[Figure, list[Axes]]:
    """A figure with ``panels`` floor axes side by side, laid out by hand in inches.

    No layout engine: matplotlib's constrained layout misplaces equal-aspect axes next to a figure
    legend (the title ends up outside the figure), and a fixed layout also keeps animation frames
    from jittering when the titles change.
    """
    aspect = world.height / world.width
    pw = panel_in if aspect <= 1 else panel_in / aspect
    ph = pw * aspect
    left, right, gap = 0.45, 0.15, 0.35
    top = 0.2 + 0.2 * title_lines + (0.35 if suptitle else 0.0)
    bottom = 0.3 + 0.22 * legend_rows + 0.1
    fw = left + panels * pw + (panels - 1) * gap + right
    if fw < 5.6:  # tall, narrow floors: keep room for the legend and centre the panels
        left += (5.6 - fw) / 2
        fw = 5.6
    fh = bottom + ph + top
    fig = new_figure(fw, fh, constrained=False)
    axes = [fig.add_axes(((left + k * (pw + gap)) / fw, bottom / fh, pw / fw, ph / fh)) for k in range(panels)]
    return fig, axes


def add_legend(fig: Figure, ncol: int = 4, handles: Optional[list] = None):
    """The symbol legend (``handles``, default ``legend_handles()``), centred at the bottom of the
    figure (returned)."""
    return fig.legend(handles=legend_handles() if handles is None else handles, loc="lower center", bbox_to_anchor=(0.5, 0.0), ncol=ncol, fontsize=8,
               frameon=False, title="colour = receptacle", title_fontsize=8, handletextpad=0.3,
               columnspacing=1.0, borderaxespad=0.2)


def draw_instance(world: World, ax: Optional[Axes] = None, *, on_floor: Optional[np.ndarray] = None,
                  carried: Optional[int] = None, robot_cell: Optional[int] = None,
                  trail: Optional[Sequence[int]] = None, title: Optional[str] = None) -> Figure:
    """Draw one instance (optionally mid-cleaning) and return its Figure.

    ``on_floor``: bool per object (default all on the floor); ``carried``: object index or None;
    ``robot_cell``: default the start; ``trail``: robot cells in order, drawn as a line. With
    ``ax=None`` a new Agg figure is made with a legend below the floor; on a given ``ax`` no legend
    is added (the caller owns that figure's layout).
    """
    own = ax is None
    if own:
        fig, (ax,) = instance_figure(world)
    else:
        fig = ax.figure
    view = InstanceView(world, ax)
    view.update(on_floor=on_floor, carried=carried, robot_cell=robot_cell, trail=trail)
    sc = world.scenario
    ax.set_title(title if title is not None else f"{sc.name} (episode {sc.episode}): {world.width}x{world.height}, "
                 f"{world.n_objects} objects", fontsize=10)
    if own:
        add_legend(fig)
    return fig


def save_instance_png(world: World, path) -> Path:
    """Draw the instance at its start and write it as a PNG (``tidyplan show FILE``)."""
    return save_png(draw_instance(world), path)


def save_png(fig: Figure, path) -> Path:
    """Write ``fig`` as a PNG at 150 dpi (its folder made if needed)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=150)
    return p
