"""The visualisation module: every function writes real files; animations replay plans faithfully."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from PIL import Image

import tidyplan as tp
from tidyplan.errors import InvalidPlanError, TidyplanError
from tidyplan.viz import (
    animate_plans,
    draw_instance,
    plot_budget_curves,
    plot_improvement,
    plot_scaling,
    save_instance_png,
)
from tidyplan.viz import animate as anim
from tidyplan.viz._common import mean_ci, stem_paths

GOLDEN = Path(__file__).parent / "data" / "golden"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def world():
    return tp.World.from_scenario(tp.load_instances(GOLDEN / "golden-00.yaml")[0])


@pytest.fixture(scope="module")
def greedy(world):
    return np.asarray(tp.make_planner("greedy").plan(tp.CleanupMDP(world)).actions, dtype=np.int64)


@pytest.fixture(scope="module")
def detour(world, greedy):
    """Greedy after a pointless trip S S S N N N from the start (6, 6): valid, 6 cells slower."""
    plan = np.concatenate([[4, 4, 4, 0, 0, 0], greedy]).astype(np.int64)
    assert tp.simulate(world, plan).t_total == pytest.approx(tp.simulate(world, greedy).t_total + 6 * world.s_per_cell)
    return plan


def _is_png(p: Path) -> bool:
    return p.suffix == ".png" and p.stat().st_size > 1000 and p.read_bytes()[:8] == PNG_MAGIC


def _is_svg(p: Path) -> bool:
    return p.suffix == ".svg" and p.stat().st_size > 1000 and b"<svg" in p.read_bytes()[:2000]


def test_viz_does_not_import_pyplot():
    code = "import sys, tidyplan.viz; print('matplotlib.pyplot' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ----------------------------------------------------------------------------- instance
def test_save_instance_png(world, tmp_path):
    p = save_instance_png(world, tmp_path / "sub" / "inst.png")
    assert p == tmp_path / "sub" / "inst.png" and _is_png(p)
    assert Image.open(p).size[0] > 400


def test_draw_instance_mid_cleaning_on_given_axes(world, greedy):
    k = list(greedy).index(tp.pick(0)) + 1  # object 0 (place) just lifted
    res = tp.simulate(world, greedy[:k], strict=False)
    fig = draw_instance(world, on_floor=np.array([False, True, True]), carried=0,
                        robot_cell=int(res.path[-1]), trail=res.path, title="after pick(0)")
    assert fig.axes[0].get_title() == "after pick(0)"
    fig2 = matplotlib.figure.Figure()
    ax = fig2.add_subplot()
    assert draw_instance(world, ax) is fig2
    x, y = ax.get_xlim(), ax.get_ylim()
    assert x == (-0.5, world.width - 0.5) and y == (-0.5, world.height - 0.5)  # origin bottom-left, y up


def test_instance_view_update_hides_picked_objects(world):
    from tidyplan.viz.draw import InstanceView

    fig = matplotlib.figure.Figure()
    view = InstanceView(world, fig.add_subplot())
    view.update(on_floor=np.array([True, False, True]), carried=1, robot_cell=world.cell(0, 3), trail=[world.start])
    assert [p.get_visible() for p in view.obj_patches] == [True, False, True]
    assert view.carried_patch is not None and view.robot.xy == (0, 3)
    view.update()
    assert all(p.get_visible() for p in view.obj_patches) and view.carried_patch is None
    assert view.robot.xy == world.xy(world.start)


# ----------------------------------------------------------------------------- animation
def test_replay_matches_simulator(world, greedy):
    tl = anim.replay(world, "greedy", greedy)
    res = tp.simulate(world, greedy)
    assert tl.t_total == pytest.approx(res.t_total) and tl.end[-1] == pytest.approx(res.t_total)
    assert tl.on_floor(0).all() and not tl.on_floor(len(greedy)).any()
    k = list(greedy).index(tp.pick(0))
    assert tl.carried[k] == -1 and tl.carried[k + 1] == 0  # carried right after pick(0) of a place object
    assert len(tl.events) == 3 + 2  # three picks, two places
    assert tl.index(0.0) == 0 and tl.index(tl.t_total) == len(greedy)


def test_replay_rejects_invalid_plan(world, greedy):
    with pytest.raises(InvalidPlanError):
        anim.replay(world, "broken", greedy[:-1])  # last place missing


def test_animate_gif_frame_count(world, greedy, tmp_path):
    tl = anim.replay(world, "greedy", greedy)
    times, hold = anim.frame_schedule([tl], 400, 10)
    assert len(times) == len(greedy) + 1  # one frame per action plus the start: nothing to subsample
    p = animate_plans(world, [("greedy", greedy)], tmp_path / "one.gif", max_frames=400)
    assert p.suffix == ".gif" and p.stat().st_size > 0
    n = Image.open(p).n_frames
    # pillow merges the identical hold frames into the last one
    assert len(times) <= n <= len(times) + hold and 1 < n <= 400


def test_animate_two_plans_subsampled_keeps_events(world, greedy, detour, tmp_path):
    tls = [anim.replay(world, "greedy", greedy), anim.replay(world, "detour", detour)]
    times, hold = anim.frame_schedule(tls, 20, 10)
    assert len(times) + hold <= 20 and times[0] == 0.0
    assert times[-1] == pytest.approx(max(t.t_total for t in tls))
    for tl in tls:  # every pick and place is shown
        for e in tl.events:
            assert np.isclose(times, e, atol=1e-6).any()
    p = animate_plans(world, [("greedy", greedy), ("detour", detour)], tmp_path / "two.gif", max_frames=20, fps=5)
    n = Image.open(p).n_frames
    assert 1 < n <= 20 and n >= len(times)


def test_frame_times_subsample_events_when_too_many(world, greedy, detour):
    tls = [anim.replay(world, "greedy", greedy), anim.replay(world, "detour", detour)]
    times = anim.frame_times(tls, 5)
    assert len(times) == 5 and times[0] == 0.0 and times[-1] == pytest.approx(tls[1].t_total)
    with pytest.raises(TidyplanError):
        anim.frame_times(tls, 1)


def test_mp4_without_ffmpeg_raises(world, greedy, tmp_path, monkeypatch):
    monkeypatch.setattr(anim, "_ffmpeg_available", lambda: False)
    with pytest.raises(TidyplanError, match=r"ffmpeg.*\.gif"):
        animate_plans(world, [("greedy", greedy)], tmp_path / "a.mp4")
    assert not (tmp_path / "a.mp4").exists()


@pytest.mark.skipif(not anim._ffmpeg_available(), reason="ffmpeg not installed")
def test_mp4_with_ffmpeg(world, greedy, tmp_path):
    p = animate_plans(world, [("greedy", greedy)], tmp_path / "a.mp4", max_frames=30)
    assert p.suffix == ".mp4" and p.stat().st_size > 1000


def test_bad_suffix_and_no_plans_raise(world, greedy, tmp_path):
    with pytest.raises(TidyplanError, match="gif"):
        animate_plans(world, [("greedy", greedy)], tmp_path / "a.avi")
    with pytest.raises(TidyplanError):
        animate_plans(world, [], tmp_path / "a.gif")


# ----------------------------------------------------------------------------- result plots
def _records():
    rng = np.random.default_rng(7)
    out = []
    for scen, base in (("small", 100.0), ("large", 9000.0)):
        for ep in range(4):
            g = base * (1 + 0.1 * rng.random())
            opt = 0.85 * g

            def rec(planner, label, t, plan_s):
                out.append(dict(scenario=scen, episode=ep, planner=planner, budget_label=label, t_total=t,
                                plan_s=plan_s, optimal=False,
                                improvement_pct=None if t is None else 100 * (g - t) / g,
                                gap_pct=None if t is None or scen == "large" else 100 * (t - opt) / opt))

            rec("greedy", "default", g, 1e-3)
            for it, f in ((100, 0.97), (1000, 0.92)):
                rec("mcts", f"it={it}", g * f * (1 + 0.01 * rng.random()), it * 1e-4)
            rec("vi", "default", opt if scen == "small" else None, 2.0 if scen == "small" else 1e-3)
    return out


@pytest.mark.parametrize("metric", ["t_total", "gap"])
def test_plot_budget_curves(tmp_path, metric):
    paths = plot_budget_curves(_records(), tmp_path / f"budget_{metric}", metric=metric)
    assert [p.suffix for p in paths] == [".png", ".svg"]
    assert _is_png(paths[0]) and _is_svg(paths[1])


def test_plot_budget_curves_rejects_unknown_metric(tmp_path):
    with pytest.raises(TidyplanError):
        plot_budget_curves(_records(), tmp_path / "b", metric="speed")


def test_plot_improvement(tmp_path):
    recs = _records()
    paths = plot_improvement(recs, tmp_path / "imp")
    assert _is_png(paths[0]) and _is_svg(paths[1])
    for r in recs:
        r["improvement_pct"] = None
    empty = plot_improvement(recs, tmp_path / "imp_empty")  # nothing to draw: still a figure saying so
    assert _is_png(empty[0])


def _sweep_rows():
    rows = []
    for n in (4, 8, 16):
        for ep in range(2):
            for p, a in (("greedy", 1.0), ("mcts", 1.8), ("vi", 3.0)):
                refused = p == "vi" and n >= 8
                rows.append(dict(planner=p, size=2 * n, objects=n, plan_s=1e-3 if refused else 1e-4 * n ** a,
                                 t_total=None if refused else 40.0 * n * (1.0 if p == "greedy" else 0.9),
                                 refused="state space too large" if refused else None))
    rows.append(dict(planner="never", size=8, objects=4, plan_s=0.0, t_total=None, refused="too big"))
    return rows


def test_plot_scaling_with_refused_rows_and_fits(tmp_path):
    with matplotlib.rc_context({"svg.fonttype": "none"}):  # keep text as text to read the legend back
        paths = plot_scaling(_sweep_rows(), tmp_path / "scal", x="objects", fits={"mcts": 1.83})
    assert _is_png(paths[0]) and _is_svg(paths[1])
    svg = paths[1].read_text()
    assert "mcts ~ n^1.83" in svg
    assert "vi: refused 4 runs" in svg and "never: refused 1 run" in svg


def test_plot_scaling_aggregated_sweep_rows(tmp_path):
    """Rows as the sweep writes them: means per (planner, size, objects) with runs and n_refused."""
    rows = []
    for size in (10, 20):
        for n in (4, 8):
            for p in ("greedy", "vi"):
                nref = 0 if p == "greedy" or size == 10 else (1 if n == 4 else 3)
                ok = nref < 3
                rows.append(dict(planner=p, size=size, objects=n, runs=3, n_refused=nref,
                                 refused=None if ok else "too many states", plan_s=0.01 * size if ok else None,
                                 t_total=10.0 * size * n if ok else None))
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        paths = plot_scaling(rows, tmp_path / "agg", x="size")
    svg = paths[1].read_text()
    assert "vi: refused 4 runs" in svg and "1/3 refused" in svg  # 1 partly + 3 fully refused
    assert "objects = 4" in svg and "objects = 8" in svg  # object counts kept apart, not averaged


def test_plot_scaling_default_x_and_bad_x(tmp_path):
    assert _is_png(plot_scaling(_sweep_rows(), tmp_path / "s")[0])
    with pytest.raises(TidyplanError):
        plot_scaling([dict(planner="g", size="20x20", plan_s=1.0, t_total=1.0, refused=None)], tmp_path / "bad")


def test_mean_ci_and_stems():
    m, ci, n = mean_ci([1.0, 2.0, 3.0])
    assert (m, n) == (2.0, 3) and ci == pytest.approx(1.96 * 1.0 / np.sqrt(3))
    assert mean_ci([5.0])[:2] == (5.0, 0.0)
    assert stem_paths("out/v1.2/budget") == (Path("out/v1.2/budget.png"), Path("out/v1.2/budget.svg"))
    assert stem_paths("out/b.png")[1] == Path("out/b.svg")


# ----------------------------------------------------------------------------- names, colours, labels
ROOT = Path(__file__).parents[1]


def test_objects_are_drawn_with_their_short_names():
    from tidyplan.viz.draw import InstanceView, instance_figure, object_label

    sc = tp.load_instances(ROOT / "scenarios" / "small.yaml")[0]
    w = tp.World.from_scenario(sc)
    fig, (ax,) = instance_figure(w)
    view = InstanceView(w, ax)
    assert [t.get_text() for t in view.obj_texts] == ["can", "ball", "box", "toy", "bottle"]
    view.update(carried=3, robot_cell=int(w.start))
    assert view.carried_text.get_text() == "toy"
    # unnamed objects (the loader calls them toss0, place1, ...) and long names are numbered
    from dataclasses import replace

    long = replace(sc, objects=tuple(replace(o, name="a_very_long_name" if i == 0 else o.name)
                                     for i, o in enumerate(sc.objects)))
    assert object_label(tp.World.from_scenario(long), 0) == "0"
    golden = tp.World.from_scenario(tp.load_instances(GOLDEN / "golden-00.yaml")[0])
    assert [object_label(golden, i) for i in range(golden.n_objects)] == [str(i) for i in range(golden.n_objects)]


def test_planner_colours_distinct_and_stable_by_name():
    from tidyplan.viz._common import GREEDY, planner_colours

    builtin = ["greedy", "vi", "rtdp", "ordering", "mcts", "ortools"]
    full = planner_colours(builtin + ["mypkg:Mine"])
    assert len(set(full.values())) == len(full) and full["greedy"] == GREEDY
    for subset in (["greedy", "ordering", "mcts", "rtdp"], ["ordering", "rtdp"], ["mcts", "mypkg:Mine"]):
        assert planner_colours(subset) == {k: full[k] for k in subset}
    # ordering and rtdp no longer share a blue
    assert full["ordering"] != full["rtdp"] and not full["ordering"].startswith("#39")


def test_budget_curves_clip_bands_at_zero_and_labels_do_not_overlap():
    from matplotlib.collections import PolyCollection

    from tidyplan.viz.plots import budget_curves_figure

    recs = []
    for ep in range(3):  # gaps near 0 with a wide spread: the 95% CI would reach below 0
        for planner, gaps in (("mcts", (3.0, 0.4, 0.0)), ("ordering", (2.8, 0.5, 0.0)), ("rtdp", (0.1, 0.0, 0.0))):
            for label, g, s in zip(("s=0.05", "s=0.5", "s=5"), gaps, (0.05, 0.5, 5.0)):
                spread = g * (0.1 if ep == 0 else 1.9 if ep == 1 else 1.0)
                recs.append(dict(scenario="b", episode=ep, planner=planner, budget_label=label,
                                 t_total=100 + spread, plan_s=s, gap_pct=spread))
    fig = budget_curves_figure(recs, metric="gap")
    ax = fig.axes[0]
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert bands
    for band in bands:
        ys = np.concatenate([p.vertices[:, 1] for p in band.get_paths()])
        assert ys.min() >= -1e-12
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in ax.texts if t.get_visible() and t.get_text().startswith("s=")]
    assert len(boxes) >= 6
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])
