"""Fog of exploration: drawing and animating what the robot has seen (``observe:`` scenarios).

``tidyplan animate`` on an ``observe:`` scenario runs each planner's episode through the judge
(``tidyplan.study.po_episode.run_po_episode``, noise-free so the frames replay exactly), then
draws frame by frame what the robot had seen after the actions finished by that frame's clock:
fog over the cells not yet seen, objects drawn only once seen (or faint, ``unseen="faint"``),
and the sight radius as a dashed square around the robot. The seen mask of a frame after ``k``
actions is the episode's ``seen_after(k)``, recorded by the judge as it went.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from tidyplan.errors import TidyplanError
from tidyplan.model.world import World
from tidyplan.viz.draw import InstanceView, add_legend, instance_figure

#: colour and opacity of the fog over unseen cells
FOG = "#5b6270"
FOG_ALPHA = 0.72
#: opacity of an unseen object with ``unseen="faint"``
FAINT_ALPHA = 0.3


class FogView:
    """An ``InstanceView`` with fog over unseen cells and the sight square around the robot."""

    def __init__(self, world: World, ax, radius: int, *, unseen: str = "hidden", labels: Optional[bool] = None,
                 view: Optional[InstanceView] = None):
        if unseen not in ("hidden", "faint"):
            raise TidyplanError(f"unseen must be 'hidden' or 'faint', got {unseen!r}")
        self.world, self.ax, self.radius, self.unseen = world, ax, int(radius), unseen
        self.view = view or InstanceView(world, ax, labels=labels)
        w, h = world.width, world.height
        self._rgba = np.zeros((h, w, 4))
        self._fog_rgba = np.array(to_rgba(FOG, FOG_ALPHA))
        self.fog = ax.imshow(self._rgba, origin="lower", extent=(-0.5, w - 0.5, -0.5, h - 0.5),
                             interpolation="nearest", zorder=6)
        self.sight = Rectangle((0, 0), 1, 1, fill=False, ec="#f2c14e", lw=1.2, ls="--", zorder=6.5)
        ax.add_patch(self.sight)
        self.drawn_fog: Optional[np.ndarray] = None  # bool[C]: the fogged cells of the last update

    def update(self, seen: np.ndarray, *, known: np.ndarray, on_floor: np.ndarray, carried: int = -1,
               robot_cell: Optional[int] = None, trail: Optional[Sequence[int]] = None) -> None:
        """Show the state: ``seen`` bool[C], ``known``/``on_floor`` bool per true object."""
        w = self.world
        known = np.asarray(known, dtype=bool)
        floor = np.asarray(on_floor, dtype=bool)
        shown = floor & known if self.unseen == "hidden" else floor
        self.view.update(on_floor=shown, carried=carried, robot_cell=robot_cell, trail=trail)
        if self.unseen == "faint":
            for i, patch in enumerate(self.view.obj_patches):
                patch.set_alpha(1.0 if known[i] else FAINT_ALPHA)
        fog = ~np.asarray(seen, dtype=bool)
        self._rgba[:] = 0.0
        self._rgba.reshape(-1, 4)[fog] = self._fog_rgba
        self.fog.set_data(self._rgba)
        self.drawn_fog = fog.copy()
        rx, ry = w.xy(w.start if robot_cell is None else robot_cell)
        r = self.radius
        x0, x1 = max(-0.5, rx - r - 0.5), min(w.width - 0.5, rx + r + 0.5)
        y0, y1 = max(-0.5, ry - r - 0.5), min(w.height - 0.5, ry + r + 0.5)
        self.sight.set_bounds(x0, y0, x1 - x0, y1 - y0)


def draw_po_state(world: World, seen: np.ndarray, *, known: np.ndarray, on_floor: np.ndarray, carried: int = -1,
                  robot_cell: Optional[int] = None, trail: Optional[Sequence[int]] = None, radius: int = 1,
                  title: str = "", unseen: str = "hidden") -> Figure:
    """One partially observed state as a Figure (the PO gym env's ``rgb_array``)."""
    fig, (ax,) = instance_figure(world)
    fv = FogView(world, ax, radius, unseen=unseen)
    fv.update(seen, known=known, on_floor=on_floor, carried=carried, robot_cell=robot_cell, trail=trail)
    ax.set_title(title, fontsize=10)
    add_legend(fig)
    return fig


def po_episode(world: World, planner: str, budget=None):
    """(noise-free world, result) of ``planner``'s episode on ``world`` under its ``observe:``: the
    judge's run with ``default_rng(mc_seed)``; noise is switched off so the replay is exact."""
    from tidyplan.model.dynamics import DETERMINISTIC
    from tidyplan.planners.base import make_planner
    from tidyplan.study.po_episode import map_world, run_po_episode

    sc = world.scenario
    if sc.observe is None:
        raise TidyplanError(f"{sc.name}: not an observe: scenario; nothing to fog")
    if not sc.dynamics.deterministic:
        sc = replace(sc, dynamics=DETERMINISTIC)
        world = World.from_scenario(sc)
    p = make_planner(planner) if isinstance(planner, str) else planner
    name = planner if isinstance(planner, str) else getattr(p, "name", type(p).__name__)
    make = getattr(p, "observing_controller", None)
    if not callable(make):
        from tidyplan.planners.explore import observing_planners

        raise TidyplanError(f"planner {name!r} cannot act under partial observability (observe:): it needs every "
                            f"object known up front; use one of: {', '.join(observing_planners())}")
    ctl = make(map_world(sc), sc.observe, p.resolve_budget(budget))
    res = run_po_episode(world, ctl, np.random.default_rng(sc.mc_seed), planner=str(name))
    return world, res


def animate_po(world: World, planners: Sequence, path, *, fps: int = 10, max_frames: int = 400,
               unseen: str = "hidden", record: Optional[list] = None) -> tuple[Path, list]:
    """Animate ``planners`` exploring and tidying ``world`` (an ``observe:`` instance) side by side.

    Each of ``planners`` is a planner name (its defaults) or ``(label, planner, budget)``.
    Returns (path, episode results). ``record``: if a list, each frame appends
    ``[(k, fogged bool[C]) per panel]``, ``k`` being the actions finished (for tests)."""
    from tidyplan.viz.animate import frame_schedule, open_writer, replay, set_panel_title, stage, write_frames

    path = Path(path)
    if not planners:
        raise TidyplanError("animate_po: no planners given")
    writer = open_writer("animate_po", path, fps)
    entries = [(p, p, None) if isinstance(p, str) else tuple(p) for p in planners]
    names = [label for label, _, _ in entries]
    runs = [po_episode(world, planner, budget) for _, planner, budget in entries]
    world = runs[0][0]
    results = [res for _, res in runs]
    # the true actions are a plan of the noise-free truth: the one simulator validates the replay;
    # with count_known: false the robot goes on looking after the last object is done (SPEC 8)
    truth = World.from_scenario(replace(world.scenario, observe=None))
    looks_on = not world.scenario.observe.count_known
    timelines = [replay(truth, name, res.actions, moves_after_done=looks_on) for name, res in zip(names, results)]
    times, hold = frame_schedule(timelines, max_frames, fps)
    radius = world.scenario.observe.radius
    fig, axes, views = stage(world, len(planners), f", sight radius {radius}")
    fogs = [FogView(world, ax, radius, unseen=unseen, view=v) for ax, v in zip(axes, views)]

    def draw(t: float) -> None:
        frame = []
        for fv, tl, res, ax in zip(fogs, timelines, results, axes):
            k = tl.index(t)
            known = (res.known_at >= 0) & (res.known_at <= k)
            fv.update(res.seen_after(k), known=known, on_floor=tl.on_floor(k), carried=int(tl.carried[k]),
                      robot_cell=int(tl.cell[k]), trail=tl.cell[: k + 1])
            frame.append((k, fv.fog.get_array()[..., 3].reshape(-1) > 0))  # what the fog image draws
            set_panel_title(ax, tl, k, t, f", {int(known.sum())} seen")
        if record is not None:
            record.append(frame)

    write_frames(writer, fig, path, times, hold, draw)
    return path, results


def animate_fog_cli(world: World, planners: Sequence, args, console) -> int:
    """``tidyplan animate`` on an ``observe:`` scenario: the episodes with their fog, and a line each
    (``planners`` as for ``animate_po``)."""
    if not world.scenario.dynamics.deterministic:
        console.print("note: the animation replays the noise-free episode (dynamics: off)", markup=False)
    path, results = animate_po(world, planners, args.out, fps=args.fps, max_frames=args.max_frames)
    names = [p if isinstance(p, str) else p[0] for p in planners]
    for name, res in zip(names, results):
        console.print(f"{name}: t_total {res.t_total:.2f} s, {res.n_actions} actions, "
                      f"{100 * res.seen_fraction:.1f}% of the floor seen", markup=False)
    console.print(f"wrote {path}", markup=False)
    return 0


__all__ = ["animate_fog_cli", "FogView", "draw_po_state", "po_episode", "animate_po", "FOG", "FOG_ALPHA"]
