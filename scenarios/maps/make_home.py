"""Write scenarios/maps/home.pgm + home.yaml: a small apartment as a SLAM map would show it.

A 10 m x 8 m flat of five rooms (living room, kitchen, bedroom, hall, bathroom) with doors and
furniture, at 5 cm a pixel, in the ROS map_server format (trinary: 254 free, 0 occupied, 205
unknown). The outside is unknown with a few specks of noise, as a real scan leaves it. Fixed
seed: running it again writes the same bytes. Usage: python scenarios/maps/make_home.py [DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

RES = 0.05                  # metres a pixel
ORIGIN = (-1.0, -1.0)       # the map frame position of the image's bottom-left corner
SIZE_M = (12.0, 10.0)       # image extent, metres
FREE, OCC, UNKNOWN = 254, 0, 205
WALL = 0.1                  # inner wall thickness, metres
OUTER = 0.15                # outer wall thickness

# the flat's inside, (x0, y0, x1, y1) metres in the map frame
FLAT = (0.0, 0.0, 10.0, 8.0)
# inner walls as (x0, y0, x1, y1) with their door gaps (same form), metres
WALLS = [
    ((0.0, 5.0, 5.0, 5.0), [(3.4, 5.0, 4.3, 5.0)]),      # living room | bedroom
    ((6.0, 0.0, 6.0, 4.0), [(6.0, 2.4, 6.0, 3.4)]),      # living room | kitchen
    ((6.0, 4.0, 10.0, 4.0), [(6.1, 4.0, 7.0, 4.0)]),     # kitchen | hall, bathroom
    ((5.0, 5.0, 5.0, 8.0), []),                          # bedroom | hall
    ((7.0, 4.0, 7.0, 8.0), [(7.0, 5.6, 7.0, 6.5)]),      # hall | bathroom
]
# furniture footprints (x0, y0, x1, y1), metres
FURNITURE = [
    (0.4, 0.3, 2.6, 1.2),    # sofa
    (3.4, 2.0, 4.6, 3.0),    # dining table
    (9.3, 0.3, 10.0, 3.6),   # kitchen counter
    (0.2, 6.0, 2.2, 7.9),    # bed
    (3.6, 7.3, 4.9, 8.0),    # wardrobe
    (8.6, 6.9, 10.0, 8.0),   # bathtub
]


def draw(img: np.ndarray, rect, value: int) -> None:
    """Fill a metre rect (map frame, y up) on the image (first row the top)."""
    x0, y0, x1, y1 = rect
    h = img.shape[0]
    c0, c1 = int(round((x0 - ORIGIN[0]) / RES)), int(round((x1 - ORIGIN[0]) / RES))
    r0, r1 = int(round((y0 - ORIGIN[1]) / RES)), int(round((y1 - ORIGIN[1]) / RES))
    img[h - max(r1, r0 + 1): h - r0, c0: max(c1, c0 + 1)] = value


def thick(rect, t: float):
    x0, y0, x1, y1 = rect
    return (x0 - t / 2, y0 - t / 2, x1 + t / 2, y1 + t / 2) if x0 == x1 or y0 == y1 else rect


def home_image() -> np.ndarray:
    w, h = int(round(SIZE_M[0] / RES)), int(round(SIZE_M[1] / RES))
    img = np.full((h, w), UNKNOWN, dtype=np.uint8)
    x0, y0, x1, y1 = FLAT
    draw(img, (x0 - OUTER, y0 - OUTER, x1 + OUTER, y1 + OUTER), OCC)
    draw(img, FLAT, FREE)
    for wall, doors in WALLS:
        draw(img, thick(wall, WALL), OCC)
        for d in doors:
            draw(img, thick(d, WALL), FREE)
    for f in FURNITURE:
        draw(img, f, OCC)
    rng = np.random.default_rng(22)  # specks of scan noise outside the walls
    outside = np.argwhere(img == UNKNOWN)
    for r, c in outside[rng.choice(len(outside), size=60, replace=False)]:
        img[r, c] = FREE if rng.random() < 0.7 else OCC
    return img


def write(folder: Path) -> list[Path]:
    img = home_image()
    h, w = img.shape
    pgm = folder / "home.pgm"
    pgm.write_bytes(f"P5\n# tidyplan home, scenarios/maps/make_home.py\n{w} {h}\n255\n".encode() + img.tobytes())
    yml = folder / "home.yaml"
    yml.write_text(f"image: home.pgm\nresolution: {RES}\norigin: [{ORIGIN[0]}, {ORIGIN[1]}, 0.0]\nnegate: 0\n"
                   "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n")
    return [pgm, yml]


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent
    for p in write(out):
        print(f"wrote {p}")
