"""The fog animation of observe: scenarios (tidyplan/viz/fog.py): GIFs written, each frame's fog
exactly the seen mask after the actions finished by it, unseen objects hidden."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.errors import TidyplanError
from tidyplan.model.observe import Observe
from tidyplan.model.world import World
from tidyplan.study.po_episode import Judge
from tidyplan.viz.fog import FogView, animate_po, po_episode
from tidyplan.viz.draw import instance_figure


def room(observe=Observe(radius=2), **kw) -> tp.Scenario:
    objs = (tp.ObjectSpec((9, 1), "toss", "bin"), tp.ObjectSpec((10, 5), "place", "box"),
            tp.ObjectSpec((2, 6), "place", "bin"), tp.ObjectSpec((7, 3), "toss", "box"))
    return tp.Scenario(width=12, height=8, start=(1, 1), receptacles=(("bin", (0, 7)), ("box", (11, 0))),
                       objects=objs, obstacles=tuple((5, y) for y in range(6)), observe=observe, **kw)


def masks_by_replay(world: World, actions) -> list[np.ndarray]:
    """The seen mask after k actions, k = 0..N, from a fresh judge stepping the true actions."""
    j = Judge(world)
    out = [j.know.seen.copy()]
    for a in actions:
        *_, code = j.step(int(a), 0.5, 0.5)
        assert code == 0
        out.append(j.know.seen.copy())
    return out


@pytest.mark.parametrize("names", [["frontier"], ["frontier", "coverage"]])
def test_gif_frames_show_the_seen_mask_after_each_step(names, tmp_path):
    world = World.from_scenario(room())
    record: list = []
    path, results = animate_po(world, names, tmp_path / "fog.gif", max_frames=1000, record=record)
    assert path.stat().st_size > 0 and Image.open(path).n_frames >= len(record) > 10
    for p, res in enumerate(results):
        truth = masks_by_replay(world, res.actions)
        ks = [frame[p][0] for frame in record]
        assert ks[0] == 0 and ks[-1] == res.n_actions
        assert set(ks) == set(range(res.n_actions + 1))  # nothing subsampled at this frame cap
        for frame in record:
            k, fog = frame[p]
            assert np.array_equal(fog, ~truth[k]), (p, k)
            assert np.array_equal(res.seen_after(k), truth[k])
    assert not record[0][0][1].sum() == record[-1][0][1].sum()  # the fog lifts as the robot explores


def test_gif_subsampled_and_fog_lifts_in_pixels(tmp_path):
    world = World.from_scenario(room())
    record: list = []
    path, (res,) = animate_po(world, ["frontier"], tmp_path / "sub.gif", max_frames=12, record=record)
    ks = [f[0][0] for f in record]
    assert len(record) <= 12 and ks == sorted(ks) and ks[-1] == res.n_actions
    im = Image.open(path)
    first = np.asarray(im.convert("L"), dtype=float).mean()
    im.seek(len(record) - 1)
    last = np.asarray(im.convert("L"), dtype=float).mean()
    assert last > first  # the fog (darker than the floor) covers less of the last frame


def test_unseen_objects_hidden_or_faint():
    world = World.from_scenario(room())
    _, res = po_episode(world, "frontier")
    for unseen in ("hidden", "faint"):
        fig, (ax,) = instance_figure(world)
        fv = FogView(world, ax, 2, unseen=unseen)
        known = (res.known_at >= 0) & (res.known_at <= 0)
        fv.update(res.seen_after(0), known=known, on_floor=np.ones(world.n_objects, bool))
        vis = [p.get_visible() for p in fv.view.obj_patches]
        if unseen == "hidden":
            assert vis == known.tolist() and not known.all()
        else:
            assert all(vis) and [p.get_alpha() == 1.0 for p in fv.view.obj_patches] == known.tolist()
    with pytest.raises(TidyplanError, match="hidden"):
        FogView(world, ax, 2, unseen="ghost")


def test_cli_animate_observe_scenario_writes_fog_gif(tmp_path):
    f = tmp_path / "po.yaml"
    f.write_text("name: po\ngrid: {size: [10, 8]}\nrobot: {start: [1, 1]}\n"
                 "receptacles: {bin: [0, 7], box: [9, 0]}\nobstacles: [{rect: [4, 0, 4, 5]}]\n"
                 "random: {objects: 3, toss: 1, seed: 2, episodes: 1}\nobserve: {radius: 2}\n")
    out = tmp_path / "po.gif"
    assert main(["animate", str(f), "-p", "frontier", "--vs", "frontier_ordering", "--out", str(out),
                 "--max-frames", "30"]) == 0
    assert Image.open(out).n_frames > 2
    assert main(["animate", str(f), "-p", "greedy", "--out", str(out)]) != 0  # needs every object known
