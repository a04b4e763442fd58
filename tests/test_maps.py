"""ROS map_server maps: pixel rule per mode and negate, resampling, inflation, the kept region,
metres in the map frame, and malformed maps refused in one line (issue 22)."""

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.model.maps import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    MapInfo,
    inflate,
    keep_region,
    pixel_classes,
    read_map_yaml,
    resample,
)
from tidyplan.model.scenario import load_scenario

F, O, U = FREE, OCCUPIED, UNKNOWN


def write_pgm(path, img, maxval=255, ascii=False):
    img = np.asarray(img)
    h, w = img.shape
    if ascii:
        body = " ".join(str(int(v)) for v in img.ravel()).encode()
        path.write_bytes(f"P2\n# test\n{w} {h}\n{maxval}\n".encode() + body + b"\n")
    else:
        dt = ">u2" if maxval > 255 else np.uint8
        path.write_bytes(f"P5\n{w} {h}\n{maxval}\n".encode() + img.astype(dt).tobytes())
    return path


def write_map(tmp_path, img, name="map", **fields):
    write_pgm(tmp_path / f"{name}.pgm", img, fields.pop("maxval", 255), fields.pop("ascii", False))
    meta = {"image": f"{name}.pgm", "resolution": 0.05, "origin": "[0.0, 0.0, 0.0]", "negate": 0,
            "occupied_thresh": 0.6, "free_thresh": 0.2, **fields}
    p = tmp_path / f"{name}.yaml"
    p.write_text("".join(f"{k}: {v}\n" for k, v in meta.items()))
    return p


def classes_of(tmp_path, img, **fields):
    from tidyplan.model.maps import read_image

    info = read_map_yaml(write_map(tmp_path, img, **fields))
    grey, maxval, alpha = read_image(info.image)
    return pixel_classes(grey, info, maxval, alpha)


# ----------------------------------------------------------------------------- the pixel rule
# occupied_thresh 0.6 = 153/255 (v = 102), free_thresh 0.2 = 51/255 (v = 204): both exact boundaries
ROW = [[0, 101, 102, 103, 203, 204, 205, 255]]


def test_trinary_thresholds_at_their_boundaries(tmp_path):
    # p = (255 - v) / 255: p > 0.6 occupied, p = 0.6 unknown, p = 0.2 unknown, p < 0.2 free
    assert classes_of(tmp_path, ROW).tolist() == [[O, O, U, U, U, U, F, F]]


def test_negate_reads_p_as_v_over_255(tmp_path):
    # p = v / 255: the boundaries are v = 51 (0.2) and v = 153 (0.6)
    row = [[0, 50, 51, 52, 152, 153, 154, 255]]
    assert classes_of(tmp_path, row, negate=1).tolist() == [[F, F, U, U, U, U, O, O]]
    assert classes_of(tmp_path, row).tolist() == [[O, O, O, O, U, U, U, F]]


def test_ascii_and_16_bit_pgm_read_like_8_bit(tmp_path):
    assert classes_of(tmp_path, ROW, ascii=True).tolist() == [[O, O, U, U, U, U, F, F]]
    wide = (np.asarray(ROW) * 257).tolist()  # 0..65535, the same occupancies
    assert classes_of(tmp_path, wide, maxval=65535).tolist() == [[O, O, U, U, U, U, F, F]]


def test_scale_mode_unknown_between_and_transparent_pixels(tmp_path):
    from PIL import Image

    assert classes_of(tmp_path, ROW, mode="scale").tolist() == [[O, O, U, U, U, U, F, F]]
    rgba = np.zeros((1, 3, 4), np.uint8)
    rgba[..., :3] = [[0, 0, 0], [255, 255, 255], [255, 255, 255]]
    rgba[..., 3] = [255, 255, 0]  # the last pixel is transparent: unknown in scale mode
    Image.fromarray(rgba, "RGBA").save(tmp_path / "a.png")
    (tmp_path / "a.yaml").write_text("image: a.png\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: scale\n")
    from tidyplan.model.maps import read_image

    info = read_map_yaml(tmp_path / "a.yaml")
    assert pixel_classes(*read_image(info.image)[:1], info, 255, read_image(info.image)[2]).tolist() == [[O, F, U]]
    info = MapInfo(**{**info.__dict__, "mode": "trinary"})  # trinary ignores alpha
    g, m, a = read_image(info.image)
    assert pixel_classes(g, info, m, a).tolist() == [[O, F, F]]


def test_raw_mode_takes_the_value_as_occupancy(tmp_path):
    # raw: 0 free, 100 occupied, 255 (-1) unknown, others by v / 100 against the thresholds
    assert classes_of(tmp_path, [[0, 100, 255, 19, 20, 60, 61, 150]], mode="raw").tolist() == \
        [[F, O, U, F, U, U, O, U]]


def test_first_image_row_is_the_top_of_the_map(tmp_path):
    img = np.full((4, 2), 254)
    img[0, 0] = 0  # top-left pixel occupied
    p = write_map(tmp_path, img)
    (tmp_path / "s.yaml").write_text(f"grid: {{map: {p.name}}}\nrobot: {{start: [1, 0]}}\n"
                                     "receptacles: {bin: [1, 1]}\nobjects: [{at: [0, 0], primitive: toss, receptacle: bin}]\n")
    sf = load_scenario(tmp_path / "s.yaml")
    assert sf.size == (2, 4)
    assert sf.map_frame.classes[3, 0] == O and (sf.map_frame.classes.ravel() == O).sum() == 1
    assert (0, 3) in sf.obstacle_cells


# ----------------------------------------------------------------------------- resampling, inflation, region
def test_resampling_any_occupied_then_any_unknown():
    px = np.array([[F, F, O, F, F],
                   [F, F, F, F, U],
                   [F, F, F, F, F],
                   [U, F, F, F, F]])  # image rows, first the top
    cells = resample(px, 0.05, 0.1)  # 2x2 pixels a cell; 3x2 cells, the last column and row past the image
    # bottom row of cells (image rows 2-3): [U, F, U(past the right edge)]; top row: [F, O, U]
    assert cells.tolist() == [[U, F, U], [F, O, U]]


def test_resampling_a_non_multiple_cell_covers_every_pixel_it_overlaps():
    px = np.full((1, 4), F)
    px[0, 1] = O
    # 1.5 pixels a cell: cell 0 overlaps pixels 0-1, cell 1 pixels 1-2, cell 2 pixel 3 (+ past the edge)
    assert resample(px, 1.0, 1.5).tolist()[0] == [O, O, U]


def test_inflation_is_a_disk_of_the_radius():
    b = np.zeros((7, 7), bool)
    b[3, 3] = True
    out = inflate(b, 0.2, 0.1)  # radius 2 cells
    assert out.sum() == 13  # the cells whose centre is within 2 cells: 1 + 4 + 4 + 4
    assert out[3, 1] and out[1, 3] and not out[1, 1] and out[2, 2]
    assert inflate(b, 0.05, 0.1).sum() == 1  # under one cell: nothing grows


def test_keep_region_start_or_largest():
    b = np.array([[0, 0, 1, 0, 0, 0],
                  [0, 0, 1, 0, 0, 0]], bool)
    assert keep_region(b, (0, 0)).tolist() == [[0, 0, 1, 1, 1, 1]] * 2
    assert keep_region(b, None).tolist() == [[1, 1, 1, 0, 0, 0]] * 2
    diag = np.array([[0, 1], [1, 0]], bool)  # diagonal neighbours are not connected
    assert keep_region(diag, (0, 0)).tolist() == [[0, 1], [1, 1]]


# ----------------------------------------------------------------------------- scenarios on a map
ROOM = np.full((20, 30), 254)
ROOM[0, :] = ROOM[-1, :] = ROOM[:, 0] = ROOM[:, -1] = 0
ROOM[2:6, 20:24] = 0
ROOM[3:5, 21:23] = 254  # a free pocket inside a closed box: not reachable


def home(tmp_path, body, grid="cell_m: 0.1"):
    write_map(tmp_path, ROOM, origin="[-1.0, -0.5, 0.0]")
    p = tmp_path / "s.yaml"
    p.write_text(f"grid: {{map: map.yaml, {grid}}}\n" + body)
    return p


BODY = """robot: {start: {m: [0.0, 0.0]}}
receptacles: {bin: {m: [0.25, 0.25]}}
objects: [{at: {m: [-0.35, 0.35]}, primitive: toss, receptacle: bin}]
"""


def test_map_scenario_in_metres_and_the_kept_region(tmp_path):
    sf = load_scenario(home(tmp_path, BODY))
    assert sf.size == (15, 10) and sf.grid.cell_m == 0.1
    assert sf.robot.start == (10, 5) and sf.receptacles["bin"] == (12, 7) and sf.objects[0].at == (6, 8)
    fr = sf.map_frame
    assert fr.metres_of((10, 5)) == pytest.approx((0.05, 0.05))
    assert fr.cell_of(*fr.metres_of((3, 4))) == (3, 4)  # metres round-trip with the origin
    (sc,) = tp.load_instances(tmp_path / "s.yaml")
    assert sc.map_frame.origin == (-1.0, -0.5) and (0, 0) in sc.obstacles
    res = tp.simulate(tp.World.from_scenario(sc), tp.make_planner("greedy").plan(tp.CleanupMDP(tp.World.from_scenario(sc))).actions)
    assert res.t_total > 0


def test_map_file_relative_to_the_scenario_file(tmp_path, monkeypatch):
    p = home(tmp_path, BODY)
    monkeypatch.chdir("/")
    assert load_scenario(p).size == (15, 10)


def test_native_resolution_is_the_default(tmp_path):
    sf = load_scenario(home(tmp_path, BODY, grid="unknown: free"))
    assert sf.size == (30, 20) and sf.grid.cell_m == 0.05
    # the closed box's free pocket (image rows 3-4, cols 21-22 -> y 15-16) is not connected: blocked
    fr = sf.map_frame
    assert (fr.classes[15:17, 21:23] == F).all() and fr.blocked[15:17, 21:23].all()
    assert not fr.blocked[10, 10]
    assert (21, 15) in sf.obstacle_cells


@pytest.mark.parametrize("body, fld, words", [
    (BODY.replace("[0.25, 0.25]", "[9.0, 0.25]"), "receptacles.bin", ["cell [100, 7]", "outside the 15x10 grid", "-1..0.5 m"]),
    (BODY.replace("[0.25, 0.25]", "[-0.95, 0.25]"), "receptacles.bin", ["cell [0, 7]", "occupied on the map"]),
    (BODY.replace("[-0.35, 0.35]", "[0.15, 1.2]"), "objects[0].at", ["cell [11, 17]"]),
    (BODY.replace("{m: [0.0, 0.0]}", "{m: [0.0]}"), "robot.start", ["2 finite numbers"]),
    (BODY.replace("{m: [0.0, 0.0]}", "{m: [0, 0], x: 1}"), "robot.start", ["keys"]),
])
def test_bad_points_name_the_field_and_the_cell(tmp_path, body, fld, words):
    with pytest.raises(tp.ScenarioError) as ei:
        tp.load_instances(home(tmp_path, body))
    assert ei.value.field == fld
    for w in words:
        assert w in str(ei.value), str(ei.value)


def test_point_in_an_unconnected_region_is_refused(tmp_path):
    img = ROOM.copy()
    img[:, 15] = 0  # a wall splits the room in two
    write_map(tmp_path, img)
    p = tmp_path / "s.yaml"
    p.write_text("grid: {map: map.yaml, cell_m: 0.1}\nrobot: {start: {m: [0.2, 0.2]}}\nreceptacles: {bin: {m: [1.2, 0.5]}}\n"
                 "objects: [{at: {m: [0.3, 0.5]}, primitive: toss, receptacle: bin}]\n")
    with pytest.raises(tp.ScenarioError) as ei:
        load_scenario(p)
    assert ei.value.field == "receptacles.bin" and "not connected to the robot's start [2, 2]" in str(ei.value)


def test_metres_without_a_map_use_cell_m_from_origin_zero(write_yaml):
    p = write_yaml("grid: {size: [10, 8], cell_m: 0.5}\nrobot: {start: {m: [0.6, 0.6]}}\n"
                   "receptacles: {bin: {m: [4.9, 3.9]}}\nobstacles: [{m: [2.0, 2.0, 2.9, 2.4]}]\n"
                   "objects: [{at: {m: [1.0, 3.0]}, primitive: toss, receptacle: bin}]\n")
    sf = load_scenario(p)
    assert sf.robot.start == (1, 1) and sf.receptacles["bin"] == (9, 7) and sf.objects[0].at == (2, 6)
    assert sf.obstacles == [(4, 4, 5, 4)] and sf.map_frame is None


# ----------------------------------------------------------------------------- malformed maps
def bad_map(tmp_path, *, yaml=None, pgm=None):
    (tmp_path / "m.pgm").write_bytes(pgm if pgm is not None else b"P5\n2 2\n255\n" + bytes([254] * 4))
    (tmp_path / "m.yaml").write_text(yaml or "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
                                             "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    p = tmp_path / "s.yaml"
    p.write_text("grid: {map: m.yaml}\nrobot: {start: [0, 0]}\nreceptacles: {bin: [1, 1]}\n"
                 "objects: [{at: [1, 0], primitive: toss, receptacle: bin}]\n")
    return p


GOOD_YAML = "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"


@pytest.mark.parametrize("yaml, pgm, words", [
    (GOOD_YAML.replace("m.pgm", "gone.pgm"), None, ["gone.pgm", "image file not found"]),
    (None, b"P6\n2 2\n255\n" + bytes(12), ["PGM header", "magic"]),
    (None, b"P5\n2 x\n255\n" + bytes(4), ["PGM header", "integer width"]),
    (None, b"P5\n2 2\n255\n" + bytes(3), ["expected 4 bytes"]),
    (GOOD_YAML.replace("0.65", "high"), None, ["m.yaml: occupied_thresh", "expected a number"]),
    (None, b"P5\n0 0\n255\n", ["0x0 pixels"]),
    (None, b"P5\n20000 20000\n255\n" + bytes(16), ["20000x20000 pixels, over the limit"]),
    (GOOD_YAML.replace("[0, 0, 0]", "[0, 0, 0.5]"), None, ["origin", "yaw 0.5 is not supported"]),
    (GOOD_YAML.replace("negate: 0", "negate: 2"), None, ["negate", "0 or 1"]),
    (GOOD_YAML + "mode: trinery\n", None, ["did you mean 'trinary'"]),
    (GOOD_YAML.replace("resolution: 0.05\n", ""), None, ["resolution", "required"]),
])
def test_malformed_maps_refused_in_one_line(tmp_path, capsys, yaml, pgm, words):
    p = bad_map(tmp_path, yaml=yaml, pgm=pgm)
    with pytest.raises(tp.ScenarioError) as ei:
        load_scenario(p)
    msg = str(ei.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg
    assert main(["show", str(p), "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and words[0] in err
    assert not (tmp_path / "x.png").exists()


def test_map_and_size_together_refused(tmp_path):
    p = bad_map(tmp_path)
    p.write_text(p.read_text().replace("{map: m.yaml}", "{map: m.yaml, size: 3}"))
    with pytest.raises(tp.ScenarioError, match="grid.size: a map gives the grid's size"):
        load_scenario(p)


def test_map_options_without_a_map_refused(write_yaml):
    with pytest.raises(tp.ScenarioError, match="grid.inflate_m: applies to a map only"):
        load_scenario(write_yaml("grid: {size: 4, inflate_m: 0.2}\nrobot: {start: [0, 0]}\nreceptacles: {bin: [1, 1]}\n"
                                 "objects: [{at: [1, 0], primitive: toss, receptacle: bin}]\n"))


def test_random_instances_on_a_map_use_the_largest_region(tmp_path):
    img = ROOM.copy()
    img[:, 8] = 0  # a wall: a small region (x < 8 px) and a large one
    write_map(tmp_path, img)
    p = tmp_path / "s.yaml"
    p.write_text("grid: {map: map.yaml}\nreceptacles: [bin, box]\nrandom: {objects: 6, toss: 3, seed: 1, episodes: 3}\n")
    sf = load_scenario(p)
    fr = sf.map_frame
    assert fr.blocked[:, :9].all() and not fr.blocked[10, 12]  # the small side is dropped
    for sc in tp.load_instances(p):
        for c in [sc.start] + [c for _, c in sc.receptacles] + [o.cell for o in sc.objects]:
            assert c[0] > 8


def test_a_huge_png_is_refused_from_its_header(tmp_path):
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", 6000, 5000, 8, 0, 0, 0, 0)  # 30 M grey pixels, no pixel data at all
    (tmp_path / "big.png").write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b""))
    (tmp_path / "m.yaml").write_text(GOOD_YAML.replace("m.pgm", "big.png"))
    p = bad_map(tmp_path, yaml=GOOD_YAML.replace("m.pgm", "big.png"))
    with pytest.raises(tp.ScenarioError, match="6000x5000 pixels, over the limit of"):
        load_scenario(p)
