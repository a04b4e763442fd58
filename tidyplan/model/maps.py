"""Robot maps in the ROS ``map_server`` format: load, resample to the grid, inflate, keep one region.

A map is a YAML file (``image``, ``resolution``, ``origin``, ``negate``, ``occupied_thresh``,
``free_thresh``, optional ``mode``) naming a PGM or PNG image. Each pixel is read exactly as
map_server reads it: the mean of its colour channels ``v``, occupancy ``p = (255 - v) / 255`` (or
``v / 255`` with ``negate: 1``), occupied when ``p > occupied_thresh``, free when
``p < free_thresh``, unknown between (``trinary`` and ``scale``; in ``scale`` a pixel that is not
fully opaque is unknown too); ``raw`` takes ``v`` as the occupancy value (0 free, 100 occupied,
-1/255 unknown; other values by ``v / 100`` against the thresholds). The image's first row is the
top of the map (largest y).

Resampling to ``cell_m``: a cell is occupied when any pixel it overlaps is occupied, else unknown
when any is unknown (or it reaches past the image), else free. Cells are blocked when occupied,
and when unknown unless ``unknown: free``; ``inflate_m`` dilates blocked cells by that radius.
Only one 4-connected free region is kept (the start's, or the largest), see ``keep_region``.
Images are bounded by their header before any pixel is allocated (``MAX_MAP_PIXELS``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

import tidyplan.model.limits as L
from tidyplan.errors import ScenarioError
from tidyplan.model.hints import suggest
from tidyplan.model.points import MetreFrame

FREE, OCCUPIED, UNKNOWN = 0, 1, 2
MODES = ("trinary", "scale", "raw")
#: Largest map image read (pixels); a bigger one is refused from its header.
MAX_MAP_PIXELS = 25_000_000
#: Bytes per image pixel while it is classified (the pixels, their occupancy, the class).
_BYTES_PER_PIXEL = 4 * 2 + 8 + 2


@dataclass(frozen=True)
class MapInfo:
    """The fields of a map_server YAML file (``image`` resolved to a path)."""

    path: str
    image: str
    resolution: float
    origin: tuple[float, float, float]
    negate: bool = False
    occupied_thresh: float = 0.65
    free_thresh: float = 0.196
    mode: str = "trinary"


class MapFrame(MetreFrame):
    """A map resampled onto the grid: the metre frame of its cells and what each cell holds.

    ``classes[y, x]`` is FREE / OCCUPIED / UNKNOWN per cell (before inflation, for pictures);
    ``blocked[y, x]`` is what the planner may not enter (after the unknown rule, inflation and the
    region rule). Row ``y`` is the grid's y (0 at the bottom), as the map frame's y axis."""

    def __init__(self, origin: tuple[float, float], cell_m: float, classes: np.ndarray, blocked: np.ndarray,
                 source: str = ""):
        super().__init__(origin, cell_m)
        self.classes = classes
        self.blocked = blocked
        self.source = source

    def __deepcopy__(self, memo) -> "MapFrame":
        return self  # immutable by convention: dataclasses.asdict of a Scenario must not copy the arrays

    @property
    def width(self) -> int:
        return int(self.blocked.shape[1])

    @property
    def height(self) -> int:
        return int(self.blocked.shape[0])

    def with_blocked(self, blocked: np.ndarray) -> "MapFrame":
        return MapFrame(self.origin, self.cell_m, self.classes, blocked, self.source)

    def blocked_cells(self) -> np.ndarray:
        """Blocked cells as row-order linear indices ``y * W + x``."""
        return np.flatnonzero(self.blocked.ravel())


# ----------------------------------------------------------------------------- the YAML file
def _number(data: dict, key: str, path: str, default: Any = None, lo: float = -math.inf, hi: float = math.inf,
            open_low: bool = False) -> float:
    v = data.get(key, default)
    if v is None:
        raise ScenarioError(path, key, "required field is missing")
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ScenarioError(path, key, f"expected a number, got {L.quote(v)}")
    if v < lo or v > hi or (open_low and v == lo):
        rng = f"{'>' if open_low else '>='} {lo:g}" if hi == math.inf else f"in {lo:g}..{hi:g}"
        raise ScenarioError(path, key, f"expected a number {rng}, got {L.quote(v)}")
    return float(v)


MAP_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")


def read_map_yaml(path: Union[str, Path]) -> MapInfo:
    """A map_server YAML file as ``MapInfo``; every problem one ``ScenarioError`` naming the key."""
    from tidyplan.model.safe_yaml import load_documents, read_text

    name = str(path)
    docs = [d for d in load_documents(read_text(path), name) if d is not None]
    if len(docs) != 1 or not isinstance(docs[0], dict):
        raise ScenarioError(name, "", "expected one mapping with image, resolution, origin, negate, occupied_thresh, "
                                      "free_thresh (a ROS map_server map file)")
    data = docs[0]
    for k in data:
        if k not in MAP_KEYS:
            raise ScenarioError(name, str(k), f"unknown key {L.quote(k, 60)} in a map file{suggest(k, MAP_KEYS)}")
    image = data.get("image")
    if not isinstance(image, str) or not image:
        raise ScenarioError(name, "image", f"expected the image file name (PGM or PNG), got {L.quote(image)}")
    res = _number(data, "resolution", name, lo=0, hi=L.CELL_M[1], open_low=True)
    origin = data.get("origin")
    if not (isinstance(origin, list) and len(origin) == 3 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in origin)):
        raise ScenarioError(name, "origin", f"expected [x, y, yaw] (metres, metres, radians), got {L.quote(origin)}")
    if origin[2] != 0:
        raise ScenarioError(name, "origin", f"yaw {origin[2]!r} is not supported: tidyplan's grid is axis-aligned with "
                                            f"the map frame; re-save the map with yaw 0 (e.g. rotate the image)")
    negate = data.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise ScenarioError(name, "negate", f"expected 0 or 1, got {L.quote(negate)}")
    occ = _number(data, "occupied_thresh", name, 0.65, 0, 1)
    free = _number(data, "free_thresh", name, 0.196, 0, 1)
    if free > occ:
        raise ScenarioError(name, "free_thresh", f"{free:g} is above occupied_thresh {occ:g}; expected "
                                                 f"free_thresh <= occupied_thresh")
    mode = data.get("mode", "trinary")
    if mode not in MODES:
        raise ScenarioError(name, "mode", f"unknown mode {L.quote(mode)}{suggest(mode, MODES)}")
    img = Path(image) if Path(image).is_absolute() else Path(name).parent / image
    return MapInfo(name, str(img), res, (float(origin[0]), float(origin[1]), 0.0), bool(negate), occ, free, mode)


# ----------------------------------------------------------------------------- images
def _pixel_problem(w: int, h: int) -> Optional[str]:
    if w < 1 or h < 1:
        return f"the image has {w}x{h} pixels; expected at least one pixel"
    n = w * h
    limit = min(MAX_MAP_PIXELS, L.memory_limit() // _BYTES_PER_PIXEL)
    if n > limit:
        return (f"the image has {w}x{h} pixels, over the limit of {limit} pixels "
                f"(tidyplan.model.maps.MAX_MAP_PIXELS, or the memory available); crop the map or save it coarser")
    return None


def read_pgm(path: Union[str, Path]) -> tuple[np.ndarray, int]:
    """A PGM image (P5 binary or P2 ascii, maxval up to 65535) as (rows, cols) and its maxval.

    The header is parsed strictly and bounds the read: nothing is allocated before the size and the
    file's length agree."""
    name = str(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(1024)
            tokens: list[bytes] = []
            pos = 0
            while len(tokens) < 4:
                while pos < len(head) and head[pos:pos + 1].isspace():
                    pos += 1
                if pos < len(head) and head[pos:pos + 1] == b"#":
                    nl = head.find(b"\n", pos)
                    if nl < 0:
                        raise ScenarioError(name, "PGM header", "comment line not ended within the first 1024 bytes")
                    pos = nl + 1
                    continue
                start = pos
                while pos < len(head) and not head[pos:pos + 1].isspace() and head[pos:pos + 1] != b"#":
                    pos += 1
                if start == pos:
                    raise ScenarioError(name, "PGM header", "expected 'P5' or 'P2', width, height and maxval; the "
                                                            "header ends early")
                tokens.append(head[start:pos])
            magic = tokens[0]
            if magic not in (b"P5", b"P2"):
                raise ScenarioError(name, "PGM header", f"expected magic 'P5' (binary) or 'P2' (ascii), got "
                                                        f"{L.quote(magic.decode('latin-1'), 20)}")
            try:
                w, h, maxval = (int(t) for t in tokens[1:])
            except ValueError:
                raise ScenarioError(name, "PGM header", f"expected integer width, height and maxval, got "
                                                        f"{L.quote(b' '.join(tokens[1:]).decode('latin-1'), 40)}") from None
            if not 1 <= maxval <= 65535:
                raise ScenarioError(name, "PGM header", f"maxval {maxval} outside 1..65535")
            problem = _pixel_problem(w, h)
            if problem:
                raise ScenarioError(name, "image", problem)
            if pos >= len(head) or not head[pos:pos + 1].isspace():
                raise ScenarioError(name, "PGM header", "expected one whitespace character after maxval")
            pos += 1
            fh.seek(pos)
            n = w * h
            if magic == b"P5":
                size = 2 if maxval > 255 else 1
                raw = fh.read(n * size + 1)
                if len(raw) != n * size:
                    raise ScenarioError(name, "image", f"expected {n * size} bytes of pixels for {w}x{h} (maxval "
                                                       f"{maxval}), got {min(len(raw), n * size + 1)}{'+' if len(raw) > n * size else ''}")
                pix = np.frombuffer(raw, dtype=">u2" if size == 2 else np.uint8).astype(np.uint16)
            else:
                text = fh.read(n * 6 + 2)  # at most 5 digits and one space per pixel
                vals = text.split()
                if len(vals) != n:
                    raise ScenarioError(name, "image", f"expected {n} pixel values for {w}x{h}, got {len(vals)}")
                try:
                    pix = np.array(vals, dtype=np.int64)
                except ValueError:
                    raise ScenarioError(name, "image", "expected integer pixel values (P2)") from None
                pix = pix.astype(np.uint16) if pix.min() >= 0 else pix
            if int(pix.max()) > maxval or int(pix.min()) < 0:
                raise ScenarioError(name, "image", f"pixel values must lie in 0..{maxval} (the maxval)")
    except FileNotFoundError:
        raise ScenarioError(name, "", "image file not found; check the map file's image: (relative to the map file)") from None
    except OSError as exc:
        raise ScenarioError(name, "", f"cannot read image: {L.clip(exc)}") from None
    return pix.reshape(h, w), maxval


def read_png(path: Union[str, Path]) -> tuple[np.ndarray, int, Optional[np.ndarray]]:
    """A PNG (or other Pillow image) as grey values (rows, cols), maxval, and alpha (or None).

    The grey value is the mean of the colour channels, as map_server computes it."""
    from PIL import Image

    name = str(path)
    try:
        with Image.open(path) as im:
            problem = _pixel_problem(*im.size)
            if problem:
                raise ScenarioError(name, "image", problem)
            bands = im.getbands()
            if im.mode == "P":
                im = im.convert("RGBA" if "transparency" in im.info else "RGB")
                bands = im.getbands()
            arr = np.asarray(im)
    except FileNotFoundError:
        raise ScenarioError(name, "", "image file not found; check the map file's image: (relative to the map file)") from None
    except ScenarioError:
        raise
    except Exception as exc:  # Pillow's own decoding errors
        raise ScenarioError(name, "image", f"cannot read image: {L.clip(exc)}") from None
    maxval = 65535 if arr.dtype != np.uint8 else 255
    if arr.ndim == 2:
        return arr.astype(np.float64), maxval, None
    alpha = None
    if "A" in bands:
        alpha = arr[..., bands.index("A")]
        colour = [i for i, b in enumerate(bands) if b != "A"]
    else:
        colour = list(range(arr.shape[2]))
    return arr[..., colour].astype(np.float64).mean(axis=2), maxval, alpha


def read_image(path: Union[str, Path]) -> tuple[np.ndarray, int, Optional[np.ndarray]]:
    """Grey values (rows, cols; first row the top), maxval, alpha channel or None."""
    p = Path(path)
    with_magic = b""
    try:
        with open(p, "rb") as fh:
            with_magic = fh.read(2)
    except FileNotFoundError:
        raise ScenarioError(str(path), "", "image file not found; check the map file's image: (relative to the map "
                                           "file)") from None
    except OSError as exc:
        raise ScenarioError(str(path), "", f"cannot read image: {L.clip(exc)}") from None
    if p.suffix.lower() == ".pgm" or with_magic in (b"P5", b"P2"):
        pix, maxval = read_pgm(p)
        return pix.astype(np.float64), maxval, None
    return read_png(p)


# ----------------------------------------------------------------------------- map_server's pixel rule
def pixel_classes(grey: np.ndarray, info: MapInfo, maxval: int = 255, alpha: Optional[np.ndarray] = None) -> np.ndarray:
    """FREE / OCCUPIED / UNKNOWN per pixel (image rows, first row the top), by map_server's rule."""
    v = grey * (255.0 / maxval) if maxval != 255 else grey
    if info.negate:
        v = 255.0 - v
    out = np.full(v.shape, UNKNOWN, dtype=np.int8)
    if info.mode == "raw":
        raw = np.rint(v)
        ok = raw <= 100
        occ = raw / 100.0
        out[ok & (occ > info.occupied_thresh)] = OCCUPIED
        out[ok & (occ < info.free_thresh)] = FREE
        return out
    p = (255.0 - v) / 255.0
    out[p > info.occupied_thresh] = OCCUPIED
    out[p < info.free_thresh] = FREE
    if info.mode == "scale" and alpha is not None:
        top = 65535 if alpha.dtype != np.uint8 else 255
        out[alpha < top] = UNKNOWN
    return out


# ----------------------------------------------------------------------------- resampling
def resample(classes: np.ndarray, resolution: float, cell_m: float) -> np.ndarray:
    """Per-cell classes on a ``cell_m`` grid (rows bottom-up) from per-pixel classes (image rows,
    first row the top): OCCUPIED if any overlapped pixel is, else UNKNOWN if any is (or the cell
    reaches past the image), else FREE."""
    up = classes[::-1]
    rows, cols = up.shape
    ratio = cell_m / resolution
    if abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1:
        ratio = float(round(ratio))
    w = max(1, math.ceil(cols / ratio - 1e-9))
    h = max(1, math.ceil(rows / ratio - 1e-9))

    def spans(n_cells: int, n_px: int) -> tuple[np.ndarray, np.ndarray]:
        i = np.arange(n_cells, dtype=np.float64)
        lo = np.floor(i * ratio + 1e-9).astype(np.int64)
        hi = np.ceil((i + 1) * ratio - 1e-9).astype(np.int64)  # exclusive
        return np.minimum(lo, n_px), np.minimum(hi, n_px)

    x0, x1 = spans(w, cols)
    y0, y1 = spans(h, rows)
    out = np.full((h, w), FREE, dtype=np.int8)
    for cls in (UNKNOWN, OCCUPIED):
        s = np.zeros((rows + 1, cols + 1), dtype=np.int64)
        np.cumsum(np.cumsum(up == cls, axis=0), axis=1, out=s[1:, 1:])
        count = s[y1][:, x1] - s[y0][:, x1] - s[y1][:, x0] + s[y0][:, x0]
        out[count > 0] = cls
    short_x = np.ceil(np.arange(1, w + 1) * ratio - 1e-9) > cols
    short_y = np.ceil(np.arange(1, h + 1) * ratio - 1e-9) > rows
    edge = short_y[:, None] | short_x[None, :]
    out[edge & (out == FREE)] = UNKNOWN
    return out


def inflate(blocked: np.ndarray, radius_m: float, cell_m: float) -> np.ndarray:
    """``blocked`` dilated by ``radius_m``: every cell whose centre lies within the radius of a
    blocked cell's centre is blocked."""
    r = radius_m / cell_m
    if r < 1:
        return blocked
    from scipy.ndimage import binary_dilation

    k = int(math.floor(r + 1e-9))
    dy, dx = np.mgrid[-k:k + 1, -k:k + 1]
    disk = dx * dx + dy * dy <= r * r + 1e-9
    return binary_dilation(blocked, structure=disk)


def keep_region(blocked: np.ndarray, start: Optional[tuple[int, int]] = None) -> np.ndarray:
    """Block every free cell outside one 4-connected free region: the start's, or the largest.

    A robot moves only through orthogonally connected free cells (a diagonal move needs both
    orthogonal neighbours free), so the other regions (a SLAM map's outside noise) are unreachable."""
    from scipy.ndimage import label

    labels, n = label(~blocked)
    if n <= 1:
        return blocked
    if start is not None:
        keep = labels[start[1], start[0]]
        if keep == 0:
            return blocked
    else:
        counts = np.bincount(labels.ravel())
        counts[0] = 0
        keep = int(np.argmax(counts))
    return labels != keep


def load_map_frame(info: MapInfo, cell_m: Optional[float] = None, *, unknown_free: bool = False,
                   inflate_m: float = 0.0) -> MapFrame:
    """A map resampled to ``cell_m`` (default: its resolution), with the unknown rule and the
    inflation applied (the region rule needs the start: ``keep_region``)."""
    grey, maxval, alpha = read_image(info.image)
    pix = pixel_classes(grey, info, maxval, alpha)
    cell = info.resolution if cell_m is None else float(cell_m)
    classes = resample(pix, info.resolution, cell)
    blocked = (classes == OCCUPIED) if unknown_free else (classes != FREE)
    if inflate_m > 0:
        blocked = inflate(blocked, inflate_m, cell)
    return MapFrame(info.origin[:2], cell, classes, blocked, info.path)
