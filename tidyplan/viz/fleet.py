"""Drawing and animating fleets (SPEC 9): every robot in its own colour, its start marked with an
``x`` of that colour, its basket's objects riding beside it, its trail behind it.

What is drawn is the fleet judge's schedule, read by ``tidyplan.fleet.replay`` (an illegal plan
raises the judge's ``FleetPlanError``): a frame at time ``t`` shows each robot after its actions
finished by ``t``, the objects whose lifting pick has not ended on the floor. The panels share
one clock, as single-robot animations do (``tidyplan.viz.animate``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import matplotlib.patheffects as pe
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import RegularPolygon

from tidyplan.errors import TidyplanError
from tidyplan.fleet.plan import FleetPlan
from tidyplan.fleet.replay import FleetReplay, replay_fleet
from tidyplan.fleet.world import FleetWorld
from tidyplan.viz.animate import frame_schedule, open_writer, stage, write_frames
from tidyplan.viz.draw import InstanceView, add_legend, instance_figure, legend_handles, save_png

#: robot colours (dark, distinct from one another; receptacles use tab10): robot r takes r mod 8
ROBOT_COLOURS = ("#1b1b2f", "#d95f02", "#1b9e77", "#7570b3", "#e7298a", "#66a61e", "#a6761d", "#e6ab02")
#: most robots named one by one in the legend
LEGEND_ROBOTS = 8
_EPS = 1e-9


def robot_colour(r: int) -> str:
    """The colour of robot ``r`` in every fleet figure."""
    return ROBOT_COLOURS[r % len(ROBOT_COLOURS)]


def fleet_legend_handles(n_robots: int) -> list[Line2D]:
    """The instance legend with one entry per robot (its colour; ``x`` marks its start) in place of
    the single robot's."""
    base = [h for h in legend_handles() if h.get_label() not in ("robot", "start", "trail")]
    shown = min(n_robots, LEGEND_ROBOTS)
    robots = [Line2D([], [], ls="", marker="h", ms=10, mfc=robot_colour(r), mec="white", label=f"robot {r}")
              for r in range(shown)]
    if n_robots > shown:
        robots.append(Line2D([], [], ls="", marker="h", ms=10, mfc="#9a9a9a", mec="white",
                             label=f"robots {shown}..{n_robots - 1}"))
    return base + robots + [Line2D([], [], ls="", marker="x", ms=6, mew=1.5, color="#1b1b2f", label="start")]


class FleetView:
    """The artists of a fleet on one Axes: the floor of ``InstanceView`` (its single robot, trail
    and start hidden) and per robot a start mark, a body, a trail and its basket."""

    def __init__(self, fw: FleetWorld, ax, *, labels: Optional[bool] = None):
        self.fw, self.ax, self.world = fw, ax, fw.world
        self.floor = InstanceView(fw.world, ax, labels=labels)
        self.floor.robot.set_visible(False)
        self.floor.trail.set_visible(False)
        self.floor.start_marker.set_visible(False)
        u, w = self.floor.u, fw.world.width
        big = max(fw.world.width, fw.world.height) > 40
        self.static = [s for s in self.floor.static if s is not self.floor.start_marker]
        self.bodies, self.trails = [], []
        for r, c in enumerate(fw.starts):
            colour = robot_colour(r)
            # above the bodies, outlined in white: visible while the robot still stands on it
            self.static += ax.plot([int(c) % w], [int(c) // w], ls="", marker="x", ms=7, mew=2.0, color=colour,
                                   zorder=7.5, path_effects=[pe.withStroke(linewidth=4, foreground="white")])
            trail = Line2D([], [], color=colour, lw=1.2 if big else 2.2, alpha=0.6, zorder=2,
                           solid_capstyle="round", solid_joinstyle="round")
            ax.add_line(trail)
            self.trails.append(trail)
            body = RegularPolygon((int(c) % w, int(c) // w), numVertices=6, radius=0.48 * u, fc=colour, ec="white",
                                  lw=1.2, zorder=7)
            ax.add_patch(body)
            self.bodies.append(body)
        self.basket_patches: list = []

    def show_moving(self, visible: bool) -> None:
        """Show or hide the robots, their trails and baskets (hidden while a background is baked)."""
        for a in self.bodies + self.trails + self.basket_patches:
            a.set_visible(visible)

    def update(self, *, on_floor: Optional[np.ndarray] = None, cells: Optional[Sequence[int]] = None,
               baskets: Optional[Sequence[Sequence[int]]] = None, trails: Optional[Sequence] = None) -> None:
        """Show the objects flagged ``on_floor`` (default all), robot ``r`` on ``cells[r]`` (default
        its start) carrying ``baskets[r]`` (default nothing), with the trail ``trails[r]``."""
        fw, w = self.fw, self.fw.world.width
        self.floor.update(on_floor=on_floor)
        self.floor.robot.set_visible(False)
        self.floor.trail.set_visible(False)
        cells = [int(c) for c in fw.starts] if cells is None else cells
        for p in self.basket_patches:
            p.remove()
        self.basket_patches = []
        u = self.floor.u
        for r, c in enumerate(cells):
            x, y = int(c) % w, int(c) // w
            self.bodies[r].xy = (x, y)
            cells_r = np.asarray(trails[r] if trails is not None else [], dtype=np.int64)
            self.trails[r].set_data(cells_r % w, cells_r // w)
            for j, i in enumerate(baskets[r] if baskets is not None else ()):
                colour = self.floor.rec_colour[self.world.obj_rec[i]]
                # a row to the upper right of the robot: "in its basket"
                patch = self.floor._object_patch(bool(self.world.obj_toss[i]), x + 0.42 * u + 0.5 * u * j,
                                                 y + 0.42 * u, 0.6, colour, carried=True)
                self.basket_patches.append(self.ax.add_patch(patch))


@dataclass(frozen=True)
class FleetTimeline:
    """A judged fleet plan on the animation's clock: ``end`` every action end of every robot
    (sorted), ``events`` the ends of picks and places, ``t_total`` when the last robot finishes."""

    name: str
    replay: FleetReplay
    end: np.ndarray
    events: np.ndarray
    t_total: float

    @classmethod
    def of(cls, fw: FleetWorld, name: str, plan) -> "FleetTimeline":
        rp = replay_fleet(fw, plan)
        ends = [tr.end for tr in rp.robots]
        events = [tr.end[tr.obj >= 0] for tr in rp.robots]
        end = np.sort(np.concatenate([[]] + ends))
        return cls(name, rp, end, np.sort(np.concatenate([[]] + events)), float(end[-1]) if len(end) else 0.0)

    def index(self, t: float) -> int:
        """Number of actions (all robots) finished by time ``t``."""
        return int(np.searchsorted(self.end, t + _EPS, side="right"))

    def state(self, t: float) -> dict:
        """``FleetView.update``'s arguments at time ``t``."""
        ks = [tr.index(t) for tr in self.replay.robots]
        return dict(on_floor=self.replay.on_floor(t), cells=[int(tr.cell[k]) for tr, k in zip(self.replay.robots, ks)],
                    baskets=[tr.basket[k] for tr, k in zip(self.replay.robots, ks)],
                    trails=[tr.cell[: k + 1] for tr, k in zip(self.replay.robots, ks)])

    def title(self, t: float) -> str:
        """The panel's title at ``t``: the planner, the clock (or the makespan once all is done) and
        the objects done so far."""
        res = self.replay.result
        n = len(self.replay.off_floor_t)
        done = int((self.replay.done_t <= t + _EPS).sum())
        clock = f"done at {res.makespan:.1f} s" if t + _EPS >= res.makespan else f"t = {t:.1f} s"
        return f"{self.name}\n{clock}   ({done}/{n} done)"


def animate_fleet(fw: FleetWorld, plans: list[tuple[str, FleetPlan]], path, *, fps: int = 10,
                  max_frames: int = 400) -> Path:
    """Animate fleet ``plans`` (``[(planner name, FleetPlan), ...]``) side by side on one fleet.

    Each robot has its colour (``robot_colour``); picked objects leave the floor when their pick
    ends and ride in the robot's basket until placed. At most ``max_frames`` frames (every pick and
    place moment while they fit), the last held about a second; ``.gif`` or ``.mp4``."""
    path = Path(path)
    if not plans:
        raise TidyplanError("animate_fleet: no plans given")
    writer = open_writer("animate_fleet", path, fps)
    timelines = [FleetTimeline.of(fw, name, plan) for name, plan in plans]
    times, hold = frame_schedule(timelines, max_frames, fps)
    handles = fleet_legend_handles(fw.n_robots)
    fig, axes, views = stage(fw.world, len(plans), f", {fw.n_robots} robots", ncol=5, handles=handles,
                             view=lambda world, ax, labels: FleetView(fw, ax, labels=labels))

    def draw(t: float) -> None:
        for view, tl, ax in zip(views, timelines, axes):
            view.update(**tl.state(t))
            ax.set_title(tl.title(t), fontsize=10, y=1.0, pad=6)

    write_frames(writer, fig, path, times, hold, draw)
    return path


def draw_fleet(fw: FleetWorld) -> Figure:
    """The fleet's floor at time 0: every robot on its start in its colour, starts marked."""
    fig, (ax,) = instance_figure(fw.world, legend_rows=3)
    FleetView(fw, ax).update()
    sc = fw.scenario
    ax.set_title(f"{sc.name} (episode {sc.episode}): {fw.world.width}x{fw.world.height}, {fw.n_objects} objects, "
                 f"{fw.n_robots} robots", fontsize=10)
    add_legend(fig, ncol=5, handles=fleet_legend_handles(fw.n_robots))
    return fig


def save_fleet_png(fw: FleetWorld, path) -> Path:
    """Draw the fleet at its start and write it as a PNG (``tidyplan show`` on a fleet file)."""
    return save_png(draw_fleet(fw), path)
