"""Animating plans: the cleaning replayed frame by frame, several planners side by side.

Each plan is judged by ``tidyplan.model.simulate`` (an illegal plan raises ``InvalidPlanError``), and
its replay's trajectory (the robot's cell, the carried object and the objects still on the floor
after every action, and each action's seconds) is what is drawn; the clock is the sum of the
simulator's action durations.
The panels share one clock: a frame at time ``t`` shows every plan after its actions finished by
``t``, so the faster plan visibly finishes first ("done at X s").
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np
from matplotlib import animation
from matplotlib.artist import Artist

from tidyplan.errors import InvalidPlanError, TidyplanError
from tidyplan.model.actions import N_MOVES, action_name
from tidyplan.model.paths import MOVE_LEN, move_target
from tidyplan.model.simulate import K_TOSS, REASONS, Result, simulate
from tidyplan.model.world import World
from tidyplan.viz.draw import InstanceView, add_legend, instance_figure, legend_handles

_EPS = 1e-9
#: the simulator's reason code for an action after every object is done
DONE_BEFORE = 9
#: dots per inch of the frames
DPI = 90


@dataclass(frozen=True)
class Timeline:
    """One plan replayed: the state after ``k`` actions (k = 0..N) and the end time of each action."""

    name: str
    end: np.ndarray        # float[N]: end time of action k (seconds from the start)
    cell: np.ndarray       # int[N+1]: robot cell after k actions
    carried: np.ndarray    # int[N+1]: carried object after k actions (-1: none)
    off_floor_at: np.ndarray  # int[n]: k from which object i is off the floor (N+1: never)
    events: np.ndarray     # float: end times of every pick and place
    t_total: float

    def index(self, t: float) -> int:
        """Number of actions finished by time ``t``."""
        return int(np.searchsorted(self.end, t + _EPS, side="right"))

    def on_floor(self, k: int) -> np.ndarray:
        return self.off_floor_at > k


def replay(world: World, name: str, actions: Sequence[int] | np.ndarray, *, moves_after_done: bool = False) -> Timeline:
    """Judge ``actions`` with the simulator and take its trajectory as the ``Timeline``: the
    animation draws exactly what the simulator replayed (an illegal plan raises ``InvalidPlanError``).

    ``moves_after_done``: moves may follow the last object done (``count_known: false``: the
    robot looks on until it has seen the whole floor, SPEC 8). The plan up to the last object is
    replayed by the simulator, the looking after it by the model's move rule on the cleared floor."""
    acts = np.asarray(actions, dtype=np.int64).ravel()
    res = simulate(world, acts, strict=not moves_after_done, planner=name)
    tr = res.trajectory
    if not res.valid:
        if res.reason == REASONS[DONE_BEFORE]:
            return _looking_on(world, name, res, acts[len(tr.kind):])
        simulate(world, acts, planner=name)  # raises the simulator's own InvalidPlanError
    end = tr.end
    events = end[tr.kind >= K_TOSS]  # every pick (toss or lift) and place
    return Timeline(name, end, tr.cell, tr.carried, tr.off_floor_at, events, float(res.t_total))


def _looking_on(world: World, name: str, done: Result, moves: np.ndarray) -> Timeline:
    """The timeline of ``done`` (a replay that ended with every object done) followed by
    ``moves`` on the floor with no object left on it; anything but a legal move raises."""
    tr = done.trajectory
    free = world.static_free
    cells, seconds = [int(tr.cell[-1])], []
    for j, a in enumerate(moves):
        nxt = move_target(free, world.width, world.height, cells[-1], int(a)) if 0 <= a < N_MOVES else -1
        if nxt < 0:
            raise InvalidPlanError(len(tr.kind) + j, action_name(int(a)),
                                   "only moves may follow the last object done, and only legal ones "
                                   f"(robot at {list(world.xy(cells[-1]))})", name)
        cells.append(int(nxt))
        seconds.append(world.s_per_cell * MOVE_LEN[int(a)])
    end = np.concatenate([tr.end, tr.end[-1:] + np.cumsum(seconds)]) if len(tr.end) else np.cumsum(seconds)
    events = tr.end[tr.kind >= K_TOSS]
    cell = np.concatenate([tr.cell, cells[1:]]).astype(np.int64)
    carried = np.concatenate([tr.carried, np.full(len(moves), -1, dtype=np.int64)])
    return Timeline(name, end, cell, carried, tr.off_floor_at, events, float(end[-1]) if len(end) else 0.0)


def _evenly(values: np.ndarray, k: int) -> np.ndarray:
    """``k`` of the sorted ``values``, evenly spaced by index (all of them when k >= len)."""
    if k >= len(values):
        return values
    if k <= 0:
        return values[:0]
    idx = np.unique(np.round(np.linspace(0, len(values) - 1, k)).astype(np.int64))
    return values[idx]


def frame_times(timelines: Sequence[Timeline], max_frames: int) -> np.ndarray:
    """Clock values of the frames (sorted, unique, at most ``max_frames``).

    Candidates are the end of every action of every plan, plus 0. The start, the end and every
    pick/place event are always kept; the other action ends are subsampled evenly to fill the rest.
    Only if the events alone exceed ``max_frames`` are they subsampled too (start and end kept).
    """
    if max_frames < 2:
        raise TidyplanError(f"max_frames must be at least 2 (got {max_frames})")
    t_end = max(tl.t_total for tl in timelines)
    rnd = lambda a: np.round(np.asarray(a, dtype=np.float64), 9)  # noqa: E731 - equal times tie exactly
    ends = np.unique(rnd(np.concatenate([[0.0, t_end]] + [tl.end for tl in timelines])))
    events = np.unique(rnd(np.concatenate([[]] + [tl.events for tl in timelines])))
    must = np.unique(np.concatenate([[0.0, rnd(t_end)], events]))
    if len(must) > max_frames:
        inner = must[1:-1]
        must = np.concatenate([[must[0]], _evenly(inner, max_frames - 2), [must[-1]]])
    rest = np.setdiff1d(ends, must)
    return np.unique(np.concatenate([must, _evenly(rest, max_frames - len(must))]))


def frame_schedule(timelines: Sequence[Timeline], max_frames: int, fps: int) -> tuple[np.ndarray, int]:
    """(clock value of each distinct frame, number of copies of the last frame that hold it).

    About a second of hold is reserved out of ``max_frames`` (at most a tenth of them); frames that
    would look the same as the one before (every panel in the same state, clock equal to 0.1 s) are
    dropped, so each distinct frame differs visibly from its neighbours.
    """
    hold = min(int(fps), max_frames // 10)
    keyed: dict = {}
    for t in frame_times(timelines, max_frames - hold):
        keyed.setdefault((f"{t:.1f}",) + tuple(tl.index(t) for tl in timelines), t)
    return np.array(sorted(keyed.values())), hold


def _ffmpeg_available() -> bool:
    """Whether matplotlib can find ffmpeg (tests monkeypatch this)."""
    return animation.writers.is_available("ffmpeg")


def _writer(path: Path, fps: int):
    suffix = path.suffix.lower()
    if suffix == ".gif":
        return _SharedPalettePillowWriter(fps=fps)
    if suffix == ".mp4":
        if not _ffmpeg_available():
            raise TidyplanError(f"{path}: writing .mp4 needs ffmpeg, which was not found on PATH; "
                                "install ffmpeg or write a .gif instead (needs only pillow)")
        return animation.FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
    raise TidyplanError(f"{path}: unknown animation format {suffix or '(none)'!r}; use .gif or .mp4")


def check_animation_path(path) -> None:
    """Raise ``TidyplanError`` now if ``path`` cannot be written (unknown suffix, .mp4 without
    ffmpeg), so a command fails before any planning rather than after it."""
    _writer(Path(path), 10)


def _bake_background(fig, views: Sequence[InstanceView], extra_static: Sequence) -> None:
    """Render everything that never changes (axes, ticks, grid, obstacles, receptacles, legend) once
    into a figure image and hide those artists, so a frame draws only what moves: drawing the text
    of every tick and label again cost most of each frame on big floors."""
    for view in views:
        view.update(on_floor=np.zeros(view.world.n_objects, dtype=bool))
        view.show_moving(False)
        view.ax.set_title("")
    fig.canvas.draw()
    background = np.asarray(fig.canvas.buffer_rgba()).copy()
    for view in views:
        for artist in view.static:
            artist.set_visible(False)
        view.ax.set_axis_off()
        view.show_moving(True)
    for artist in extra_static:
        if artist is not None:
            artist.set_visible(False)
    fig.add_artist(_Backdrop(background))


class _Backdrop(Artist):
    """A full-figure RGBA pixel array drawn as is (figimage resamples it on every frame)."""

    def __init__(self, rgba: np.ndarray):
        super().__init__()
        self.rgba = rgba
        self.set_zorder(-10)

    def draw(self, renderer) -> None:
        if not self.get_visible():
            return
        gc = renderer.new_gc()
        renderer.draw_image(gc, 0, 0, self.rgba[::-1])
        gc.restore()


class _SharedPalettePillowWriter(animation.PillowWriter):
    """PillowWriter that maps every frame onto one palette: the commonest colours of the first and last frames.

    Pillow otherwise computes an adaptive palette per frame (about 60 ms a frame at this size);
    one shared palette is ~30x faster and gives a smaller file. The frames use few flat colours,
    so nothing visible is lost.
    """

    def finish(self):
        from PIL import Image

        first, last = self._frames[0].convert("RGB"), self._frames[-1].convert("RGB")
        both = Image.new("RGB", (first.width, first.height * 2))
        both.paste(first, (0, 0))
        both.paste(last, (0, first.height))
        # the 255 most frequent exact colours: the flat fills (white, floor, obstacles, receptacles)
        # keep their exact values, anti-aliased edges map to the nearest of them
        counts = sorted(both.getcolors(maxcolors=both.width * both.height), reverse=True)[:255]
        flat = [v for _, rgb in counts for v in rgb]
        pal = Image.new("P", (1, 1))
        pal.putpalette(flat + flat[:3] * (256 - len(counts)))
        frames = [f.convert("RGB").quantize(palette=pal, dither=Image.Dither.NONE) for f in self._frames]
        frames[0].save(self.outfile, save_all=True, append_images=frames[1:], duration=int(1000 / self.fps),
                       loop=0, optimize=False)


def animate_plans(world: World, plans: list[tuple[str, np.ndarray]], path, *, fps: int = 10,
                  max_frames: int = 400) -> Path:
    """Animate ``plans`` (``[(planner name, actions), ...]``) side by side on one instance.

    Objects vanish when picked, the carried object rides on the robot, the trail grows, and each
    panel's title shows its planner and the simulated clock (seconds) until it shows "done at X s".
    At most ``max_frames`` frames are written (pick and place moments are always among them when
    they fit); the last frame is held for about a second. ``.gif`` uses pillow, ``.mp4`` ffmpeg.
    """
    path = Path(path)
    if not plans:
        raise TidyplanError("animate_plans: no plans given")
    writer = open_writer("animate_plans", path, fps)
    timelines = [replay(world, name, actions) for name, actions in plans]
    times, hold = frame_schedule(timelines, max_frames, fps)
    fig, axes, views = stage(world, len(plans))

    def draw(t: float) -> None:
        for view, tl, ax in zip(views, timelines, axes):
            k = tl.index(t)
            view.update(on_floor=tl.on_floor(k), carried=int(tl.carried[k]), robot_cell=int(tl.cell[k]),
                        trail=tl.cell[: k + 1])
            set_panel_title(ax, tl, k, t)

    write_frames(writer, fig, path, times, hold, draw)
    return path


def open_writer(caller: str, path: Path, fps: int):
    """The writer of an animation to ``path``, checked before any work (a positive ``fps``, a known
    suffix, ffmpeg for .mp4), so that a bad call fails first."""
    if fps <= 0:
        raise TidyplanError(f"{caller}: fps must be positive (got {fps})")
    return _writer(path, fps)


def stage(world: World, n_panels: int, note: str = "", *, view=InstanceView, handles: Optional[list] = None,
          ncol: int = 4) -> tuple:
    """(figure, axes, views) of an animation of ``world``: ``n_panels`` side by side under a heading
    that names the instance (then ``note``), sized to even pixels (h264 needs them), the static
    parts baked into the background (``_bake_background``). ``view(world, ax, labels=...)`` makes
    a panel's view (a fleet's: ``tidyplan.viz.fleet``), ``handles`` and ``ncol`` the legend's."""
    sc = world.scenario
    n_handles = len(legend_handles() if handles is None else handles)
    fig, axes = instance_figure(world, n_panels, panel_in=4.2 if n_panels > 1 else 5.0, title_lines=2,
                                suptitle=True, legend_rows=max(2, -(-n_handles // ncol)))
    # index labels are text, the costliest thing in a frame: only on floors with few objects
    views = [view(world, ax, labels=world.n_objects <= 30) for ax in axes]
    legend = add_legend(fig, ncol=ncol, handles=handles)
    title = fig.suptitle(f"{sc.name} (episode {sc.episode}): {world.width}x{world.height}, {world.n_objects} "
                         f"objects{note}", fontsize=11, y=1.0 - 0.12 / fig.get_figheight(), va="top")
    wpx, hpx = (2 * round(v * DPI / 2) for v in fig.get_size_inches())
    fig.set_size_inches(wpx / DPI, hpx / DPI)
    fig.set_dpi(DPI)
    _bake_background(fig, views, [legend, title])
    return fig, axes, views


def set_panel_title(ax, tl: Timeline, k: int, t: float, note: str = "") -> None:
    """A panel's title after ``k`` actions at clock ``t``: the planner, the clock (or when it was
    done) and the objects done so far, then ``note``."""
    n = len(tl.off_floor_at)
    done = n - int(tl.on_floor(k).sum()) - (1 if tl.carried[k] >= 0 else 0)
    clock = f"done at {tl.t_total:.1f} s" if k >= len(tl.end) else f"t = {t:.1f} s"
    # a fixed y: automatic title placement measures every tick label on each frame
    ax.set_title(f"{tl.name}\n{clock}   ({done}/{n} done{note})", fontsize=10, y=1.0, pad=6)


def write_frames(writer, fig, path: Path, times: np.ndarray, hold: int, draw: Callable[[float], None]) -> None:
    """Write the frame ``draw(t)`` makes at each clock value of ``times``, then ``hold`` copies of the last."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with writer.saving(fig, str(path), dpi=DPI):
        for t in times:
            draw(float(t))
            writer.grab_frame()
        for _ in range(hold):
            writer.grab_frame()
