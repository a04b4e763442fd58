"""Pictures on the map (issue 22): the map's three greys under the grid and a metre scale."""

import numpy as np
import pytest
from matplotlib.colors import to_rgba

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.model.maps import FREE, OCCUPIED, UNKNOWN
from tidyplan.viz.maplayer import MAP_GREYS, map_image, nice_length

from test_maps import ROOM, write_map


@pytest.fixture
def home(tmp_path):
    img = ROOM.copy()
    img[15:18, 2:5] = 205  # unknown, drawn mid grey
    write_map(tmp_path, img, origin="[-1.0, -0.5, 0.0]")
    p = tmp_path / "s.yaml"
    p.write_text("grid: {map: map.yaml, cell_m: 0.1, inflate_m: 0.1}\nrobot: {start: {m: [0.0, 0.0]}}\n"
                 "receptacles: {bin: {m: [0.05, -0.15]}}\n"
                 "objects: [{at: {m: [-0.35, 0.25]}, primitive: toss, receptacle: bin}]\n")
    return p


def test_map_image_three_greys_and_shaded_blocked_free_cells(home):
    (sc,) = tp.load_instances(home)
    img = map_image(tp.World.from_scenario(sc))
    cls = sc.map_frame.classes
    for c in (OCCUPIED, UNKNOWN):
        assert (img[cls == c] == to_rgba(MAP_GREYS[c])).all()
    free = cls == FREE
    inflated = free & sc.map_frame.blocked  # free on the map, blocked by inflate_m
    assert inflated.any() and (img[inflated][:, 3] < 1).all()
    assert (img[free & ~sc.map_frame.blocked] == to_rgba(MAP_GREYS[FREE])).all()


def test_nice_scale_lengths():
    assert nice_length(1.5) == pytest.approx(0.2)
    assert nice_length(25.0) == 5.0 and nice_length(12.0) == 2.0


def test_show_and_animate_on_a_map(home, tmp_path):
    assert main(["show", str(home), "--out", str(tmp_path / "m.png")]) == 0
    assert (tmp_path / "m.png").stat().st_size > 1000
    assert main(["animate", str(home), "-p", "greedy", "--out", str(tmp_path / "m.gif"), "--max-frames", "5"]) == 0
    assert (tmp_path / "m.gif").exists()


def test_shipped_home_regenerates_and_runs(tmp_path, capsys):
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("make_home", root / "scenarios" / "maps" / "make_home.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.write(tmp_path)
    for name in ("home.pgm", "home.yaml"):  # the shipped map is the script's output, byte for byte
        assert (tmp_path / name).read_bytes() == (root / "scenarios" / "maps" / name).read_bytes()
    (sc,) = tp.load_instances(root / "scenarios" / "home.yaml")
    assert (sc.width, sc.height, sc.n_objects) == (120, 100, 8) and sc.map_frame.cell_m == 0.1
    assert main(["run", str(root / "scenarios" / "home.yaml"), "--planner", "greedy", "--workers", "1"]) == 0
    assert "greedy" in capsys.readouterr().out
