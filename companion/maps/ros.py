"""ROS map_server maps (YAML + PGM/PNG) with navigation2's semantics, read and written.

Reading follows nav2_map_server's ``loadMapYaml`` / ``loadMapFromFile``:

* keys ``image`` (relative to the YAML's folder unless absolute), ``resolution``, ``origin [x, y, yaw]``,
  ``negate`` (int or bool), ``occupied_thresh`` and ``free_thresh`` are required; ``mode`` is optional
  (default ``trinary``); other keys are ignored, as nav2 does.
* per pixel, ``shade`` = mean of the R, G, B channels on a 0..1 scale (gray images: the gray value); in
  trinary mode an alpha channel joins the mean (opaque = 1). ``occ = shade`` if negate else ``1 - shade``.
* trinary: ``occ > occupied_thresh`` → 100, ``occ < free_thresh`` → 0, else −1 (unknown). The comparisons
  are strict, as in nav2's code (shared/data/README.md writes them as ≥ / ≤; they differ only on exact ties).
* scale: a pixel that is not fully opaque → −1; else as trinary, but the band between the thresholds maps
  linearly to 0..100, rounded half to even.
* raw: ``round(shade · 255)`` if it lies in 0..100, else −1 (negate and thresholds are not used).
* the image's top row is the map's highest y: nav2's data row 0 is the image's bottom row.

On the :class:`OccupancyGrid` a cell is free only where the nav2 value is 0; −1 cells form the ``unknown``
mask; every other value (occupied, and scale/raw intermediate values) is an obstacle. The origin's yaw has
no place in an OccupancyGrid and is dropped (much of ROS ignores it too); :class:`RosMapInfo` keeps it.

Writing follows nav2's map_saver in trinary mode: free 254, occupied 0, unknown 205, ``occupied_thresh``
0.65, ``free_thresh`` 0.196, ``negate 0``; a map written here loads back to the same grid exactly.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from companion.errors import InputError, MapFormatError
from companion.maps.grid import OccupancyGrid
from companion.maps.image import check_map_file, read_pixels

__all__ = [
    "RosMapInfo",
    "parse_map_yaml",
    "read_map_yaml",
    "load_ros_occupancy",
    "load_ros_map",
    "save_ros_map",
    "OCC_FREE",
    "OCC_OCCUPIED",
    "OCC_UNKNOWN",
]

OCC_FREE = 0
OCC_OCCUPIED = 100
OCC_UNKNOWN = -1

_MODES = ("trinary", "scale", "raw")
_SAVE_FREE_PX = 254
_SAVE_OCCUPIED_PX = 0
_SAVE_UNKNOWN_PX = 205
_SAVE_OCCUPIED_THRESH = 0.65
_SAVE_FREE_THRESH = 0.196

YamlValue = str | int | float | bool | list[str | int | float | bool]


@dataclass(frozen=True)
class RosMapInfo:
    """The metadata of a map_server YAML file.

    Attributes
    ----------
    image_path : Path
        The image, resolved against the YAML's folder.
    resolution_m : float
        Side of a cell in metres.
    origin_m : tuple of float
        World (x, y) in metres of the bottom-left corner of the bottom-left pixel.
    yaw_rad : float
        The origin's yaw (not applied by the loaders).
    negate : bool
    occupied_thresh, free_thresh : float
        Thresholds on occupancy probability, 0..1.
    mode : str
        ``"trinary"``, ``"scale"`` or ``"raw"``.
    """

    image_path: Path
    resolution_m: float
    origin_m: tuple[float, float]
    yaw_rad: float
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str


# --- a strict parser for the YAML subset map_server files use -------------------------------------------

_KEY_RE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\s*:(?:\s+(.*))?$")
_INT_RE = re.compile(r"^[-+]?[0-9]+$")
_FLOAT_RE = re.compile(r"^[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?$")
_BOOLS = {"true": True, "True": True, "TRUE": True, "false": False, "False": False, "FALSE": False}


def _strip_comment(text: str) -> str:
    """Drop a trailing ``# comment`` that lies outside quotes (YAML wants blank space before the '#')."""
    quote = ""
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "\"'":
            quote = ch
        elif ch == "#" and (i == 0 or text[i - 1] in " \t"):
            return text[:i].rstrip()
    return text.rstrip()


def _scalar(text: str, where: str) -> str | int | float | bool:
    if not text:
        raise MapFormatError(f"{where}: empty value")
    if text[0] in "\"'":
        if len(text) < 2 or text[-1] != text[0] or text[0] in text[1:-1]:
            raise MapFormatError(f"{where}: badly quoted string {text!r}")
        return text[1:-1]
    if text in _BOOLS:
        return _BOOLS[text]
    if _INT_RE.match(text):
        return int(text)
    if _FLOAT_RE.match(text):
        return float(text)
    if text[0] in "[]{}&*!|>%@`,":
        raise MapFormatError(f"{where}: unsupported YAML value {text!r}")
    return text


def parse_map_yaml(text: str, *, source: str = "<string>") -> dict[str, YamlValue]:
    """Parse the YAML subset of map_server files: ``key: value`` lines, ``[a, b, c]`` lists, comments.

    Values are numbers, booleans, quoted or bare strings, or a one-line flow list of those. Anything else
    (nesting, multi-line values, anchors, duplicate keys) raises MapFormatError naming ``source`` and line.
    """
    out: dict[str, YamlValue] = {}
    for lineno, raw in enumerate(text.splitlines(), start=1):
        where = f"{source} line {lineno}"
        line = _strip_comment(raw)
        if not line.strip():
            continue
        if line[0] in " \t":
            raise MapFormatError(f"{where}: indented or nested YAML is not supported: {raw.strip()!r}")
        m = _KEY_RE.match(line)
        if m is None:
            raise MapFormatError(f"{where}: expected 'key: value', got {raw.strip()!r}")
        key, value = m.group(1), (m.group(2) or "").strip()
        if key in out:
            raise MapFormatError(f"{where}: duplicate key {key!r}")
        if value.startswith("["):
            if not value.endswith("]"):
                raise MapFormatError(f"{where}: unterminated list {value!r}")
            inner = value[1:-1].strip()
            items = [] if not inner else [s.strip() for s in inner.split(",")]
            out[key] = [_scalar(s, f"{where} ({key!r} item)") for s in items]
        else:
            out[key] = _scalar(value, f"{where} ({key!r})")
    if not out:
        raise MapFormatError(f"{source}: no 'key: value' entries")
    return out


def _number(doc: dict[str, YamlValue], key: str, source: str) -> float:
    if key not in doc:
        raise MapFormatError(f"{source}: missing required key {key!r}")
    v = doc[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise MapFormatError(f"{source}: {key!r} must be a finite number, got {v!r}")
    return float(v)


def read_map_yaml(path: str | Path) -> RosMapInfo:
    """Read and validate a map_server YAML file; MapFormatError names the file and the bad key."""
    p = check_map_file(path)
    src = str(p)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise MapFormatError(f"map YAML {src!r} cannot be read: {exc}") from exc
    doc = parse_map_yaml(text, source=src)

    image = doc.get("image")
    if "image" not in doc:
        raise MapFormatError(f"{src}: missing required key 'image'")
    if not isinstance(image, str) or not image:
        raise MapFormatError(f"{src}: 'image' must be a non-empty file name, got {image!r}")
    image_path = Path(image) if Path(image).is_absolute() else p.parent / image

    resolution = _number(doc, "resolution", src)
    if resolution <= 0:
        raise MapFormatError(f"{src}: 'resolution' must be positive, got {resolution!r}")

    origin = doc.get("origin")
    if "origin" not in doc:
        raise MapFormatError(f"{src}: missing required key 'origin'")
    if not isinstance(origin, list) or len(origin) != 3:
        raise MapFormatError(f"{src}: 'origin' must be a list [x, y, yaw] of 3 numbers, got {origin!r}")
    if any(isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) for v in origin):
        raise MapFormatError(f"{src}: 'origin' must hold finite numbers, got {origin!r}")
    ox, oy, yaw = (float(v) for v in origin)

    if "negate" not in doc:
        raise MapFormatError(f"{src}: missing required key 'negate'")
    negate = doc["negate"]
    if not isinstance(negate, bool | int):
        raise MapFormatError(f"{src}: 'negate' must be an integer or a boolean, got {negate!r}")

    occupied_thresh = _number(doc, "occupied_thresh", src)
    free_thresh = _number(doc, "free_thresh", src)
    if not (0.0 <= free_thresh < occupied_thresh <= 1.0):
        raise MapFormatError(
            f"{src}: need 0 <= free_thresh < occupied_thresh <= 1, got {free_thresh!r}, {occupied_thresh!r}"
        )

    mode = doc.get("mode", "trinary")
    if mode not in _MODES:
        raise MapFormatError(f"{src}: 'mode' must be one of {', '.join(_MODES)}, got {mode!r}")

    return RosMapInfo(
        image_path=image_path,
        resolution_m=resolution,
        origin_m=(ox, oy),
        yaw_rad=yaw,
        negate=bool(negate),
        occupied_thresh=occupied_thresh,
        free_thresh=free_thresh,
        mode=str(mode),
    )


# --- pixels → nav2 occupancy ------------------------------------------------------------------------------


def _occupancy_from_pixels(pixels: np.ndarray, info: RosMapInfo) -> np.ndarray:
    """nav2 occupancy values, int8 (H, W), in image order (row 0 = top)."""
    full_scale = float(np.iinfo(pixels.dtype).max)
    px = pixels.astype(np.float64) / full_scale
    if px.ndim == 2:
        color = [px, px, px]
        alpha = None
    elif px.shape[2] == 2:
        color = [px[:, :, 0]] * 3
        alpha = px[:, :, 1]
    else:
        color = [px[:, :, 0], px[:, :, 1], px[:, :, 2]]
        alpha = px[:, :, 3] if px.shape[2] == 4 else None

    if info.mode == "trinary" and alpha is not None:
        shade = (color[0] + color[1] + color[2] + alpha) / 4.0
    else:
        shade = (color[0] + color[1] + color[2]) / 3.0

    if info.mode == "raw":
        value = np.floor(shade * 255.0 + 0.5)
        return np.where((value >= 0) & (value <= 100), value, OCC_UNKNOWN).astype(np.int8)

    occ = shade if info.negate else 1.0 - shade
    out = np.full(shade.shape, OCC_UNKNOWN, dtype=np.int8)
    occupied = info.occupied_thresh < occ
    free = occ < info.free_thresh
    if info.mode == "scale":
        band = ~occupied & ~free
        scaled = np.rint((occ - info.free_thresh) / (info.occupied_thresh - info.free_thresh) * 100.0)
        out[band] = scaled[band].astype(np.int8)
    out[occupied] = OCC_OCCUPIED
    out[free] = OCC_FREE
    if info.mode == "scale" and alpha is not None:
        out[alpha < 1.0] = OCC_UNKNOWN
    return out


def load_ros_occupancy(yaml_path: str | Path) -> tuple[np.ndarray, RosMapInfo]:
    """The nav_msgs/OccupancyGrid data navigation2's map_server would publish for this YAML.

    Returns
    -------
    occupancy : ndarray of int8, shape (H, W)
        0 free, 100 occupied, −1 unknown (scale/raw modes: also 1..99). Row 0 is the BOTTOM row of the
        image (nav2's data order, row-major).
    info : RosMapInfo
    """
    info = read_map_yaml(yaml_path)
    try:
        pixels = read_pixels(info.image_path)
    except MapFormatError as exc:
        raise MapFormatError(f"{yaml_path}: its image: {exc}") from exc
    return _occupancy_from_pixels(pixels, info)[::-1].copy(), info


def load_ros_map(yaml_path: str | Path) -> OccupancyGrid:
    """Load a map_server YAML + image as an OccupancyGrid (free only where nav2 says 0; −1 → ``unknown``)."""
    occ_bottom_up, info = load_ros_occupancy(yaml_path)
    occ = occ_bottom_up[::-1]
    return OccupancyGrid(
        free=np.ascontiguousarray(occ == OCC_FREE),
        resolution_m=info.resolution_m,
        origin_m=info.origin_m,
        unknown=np.ascontiguousarray(occ == OCC_UNKNOWN),
    )


def _yaml_float(x: float) -> str:
    """Shortest text that reads back to the same float."""
    return repr(float(x))


def save_ros_map(grid: OccupancyGrid, yaml_path: str | Path, *, image_name: str | None = None) -> Path:
    """Write ``grid`` as map_saver does in trinary mode: ``<name>.yaml`` plus a PGM beside it.

    Free cells are written 254, unknown cells (``grid.unknown`` and not free) 205, all others 0, with
    ``occupied_thresh`` 0.65, ``free_thresh`` 0.196, ``negate 0``, ``origin [x, y, 0.0]``. ``image_name``
    (default: the YAML's stem + ``.pgm``) is a bare file name in the YAML's folder. Returns the YAML path.
    """
    yp = Path(yaml_path)
    if yp.suffix.lower() not in (".yaml", ".yml"):
        raise InputError(f"save_ros_map writes a .yaml file, got {str(yp)!r}")
    name = image_name if image_name is not None else yp.stem + ".pgm"
    if Path(name).name != name or not name:
        raise InputError(f"image_name must be a bare file name, got {name!r}")
    if Path(name).suffix.lower() not in (".pgm", ".png"):
        raise InputError(f"image_name must end in .pgm or .png, got {name!r}")

    pixels = np.full(grid.shape, _SAVE_OCCUPIED_PX, dtype=np.uint8)
    if grid.unknown is not None:
        pixels[np.asarray(grid.unknown, dtype=bool)] = _SAVE_UNKNOWN_PX
    pixels[grid.free] = _SAVE_FREE_PX

    image_path = yp.parent / name
    ok, encoded = cv2.imencode(Path(name).suffix.lower(), pixels)
    if not ok:
        raise MapFormatError(f"could not encode map image {str(image_path)!r}")
    ox, oy = grid.origin_m
    text = (
        f"image: {name}\n"
        "mode: trinary\n"
        f"resolution: {_yaml_float(grid.resolution_m)}\n"
        f"origin: [{_yaml_float(ox)}, {_yaml_float(oy)}, 0.0]\n"
        "negate: 0\n"
        f"occupied_thresh: {_SAVE_OCCUPIED_THRESH}\n"
        f"free_thresh: {_SAVE_FREE_THRESH}\n"
    )
    try:
        encoded.tofile(image_path)
        yp.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise MapFormatError(f"could not write ROS map {str(yp)!r}: {exc.strerror}") from exc
    return yp
