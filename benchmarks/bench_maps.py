"""Loading a native-resolution robot map (issue 22): a 1000x1000 map_server map, timed and measured.

Writes a 50 m x 50 m map at 5 cm (1000x1000 pixels: rooms, walls, furniture, unknown outside) to
a temporary folder, then times ``load_scenario`` on a scenario using it at native resolution
(read, classify, resample, inflate 0.15 m, keep the start's region) and at 0.1 m, and the first
instance (``load_instances``: the World and its feasibility check included). Prints one line per
case with seconds and the peak RSS growth. Timings are wall clock on this machine: compare them
on the same machine only. The target: loading a 1000x1000 map in at most 2 s.

    python benchmarks/bench_maps.py
"""

from __future__ import annotations

import resource
import tempfile
import time
from pathlib import Path

import numpy as np

import tidyplan as tp


def write_big_map(folder: Path, side: int = 1000) -> Path:
    img = np.full((side, side), 205, np.uint8)
    img[20:-20, 20:-20] = 254
    img[20:24, 20:-20] = img[-24:-20, 20:-20] = img[20:-20, 20:24] = img[20:-20, -24:-20] = 0
    rng = np.random.default_rng(0)
    for k in range(100, side - 100, 100):  # a grid of rooms with doors
        img[k:k + 2, 20:-20] = 0
        img[20:-20, k:k + 2] = 0
        for d in range(50, side - 50, 100):
            img[k:k + 2, d:d + 18] = 254
            img[d:d + 18, k:k + 2] = 254
    for _ in range(300):  # furniture
        y, x = rng.integers(40, side - 60, size=2)
        img[y:y + rng.integers(4, 20), x:x + rng.integers(4, 20)] = 0
    img[930:950, 50:90] = 254   # clear floor around the start and the bin (3-4 m, 3 m)
    img[110:130, 870:890] = 254  # and around the object (44 m, 44 m)
    (folder / "big.pgm").write_bytes(f"P5\n{side} {side}\n255\n".encode() + img.tobytes())
    (folder / "big.yaml").write_text("image: big.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return folder / "big.yaml"


def scenario(folder: Path, cell_m: str) -> Path:
    p = folder / f"s{cell_m}.yaml"
    p.write_text(f"grid: {{map: big.yaml{', cell_m: ' + cell_m if cell_m else ''}, inflate_m: 0.15}}\n"
                 "robot: {start: {m: [3.0, 3.0]}}\nreceptacles: {bin: {m: [4.0, 3.0]}}\n"
                 "objects: [{at: {m: [44.0, 44.0]}, primitive: toss, receptacle: bin}]\n")
    return p


def rss_kb() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def main() -> None:
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        write_big_map(folder)
        for cell in ("", "0.1"):
            p = scenario(folder, cell)
            r0, t0 = rss_kb(), time.perf_counter()
            sf = tp.load_scenario(p)
            t_load = time.perf_counter() - t0
            t0 = time.perf_counter()
            (sc,) = tp.load_instances(p)
            t_inst = time.perf_counter() - t0
            w, h = sf.size
            print(f"1000x1000 map -> {w}x{h} cells (cell_m {sf.grid.cell_m:g}): load_scenario {t_load:.2f} s, "
                  f"load_instances {t_inst:.2f} s, {len(sc.obstacles)} blocked cells, "
                  f"peak RSS +{(rss_kb() - r0) / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
