"""One entry point for every map file format, chosen by the file's extension.

| extension | reader | convention |
|---|---|---|
| ``.png``, ``.bmp`` | ``image.load_image`` | paper: nonzero / white = obstacle (``invert`` flips) |
| ``.yaml``, ``.yml`` | ``ros.load_ros_map`` | ROS map_server / nav2 (resolution, origin from the file) |
| ``.map`` | ``movingai.load_movingai_map`` | MovingAI: ``.`` ``G`` ``S`` passable |
| ``.npy`` | ``npy.load_npy`` | nonzero = obstacle (``invert`` flips) |

A bare ``.pgm`` is refused here: a ROS PGM is white = free, the paper's images are white = obstacle, and
guessing wrong silently inverts the map. Load its YAML, or call ``load_image(path, invert=...)`` directly.
"""

from __future__ import annotations

from pathlib import Path

from companion.errors import InputError, MapFormatError
from companion.maps.grid import PAPER_RESOLUTION_M, OccupancyGrid
from companion.maps.image import load_image
from companion.maps.movingai import load_movingai_map
from companion.maps.npy import load_npy
from companion.maps.ros import load_ros_map

__all__ = ["load_map", "MAP_SUFFIXES"]

MAP_SUFFIXES = (".png", ".bmp", ".yaml", ".yml", ".map", ".npy")


def load_map(
    path: str | Path,
    *,
    invert: bool = False,
    resolution_m: float | None = None,
    origin_m: tuple[float, float] | None = None,
) -> OccupancyGrid:
    """Load a map file as an OccupancyGrid, the format chosen by its extension (see the module docstring).

    Parameters
    ----------
    path
        The map file.
    invert
        For images and ``.npy``: dark / zero = obstacle instead. Refused for ROS YAML (it has ``negate``)
        and MovingAI maps.
    resolution_m, origin_m
        Cell size in metres and world (x, y) of the bottom-left corner; default 0.125 m and (0, 0). Refused
        for ROS YAML, whose file states them.

    Raises
    ------
    MapFormatError
        Unknown extension, or a missing / empty / malformed file.
    InputError
        An option the format does not take.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in (".yaml", ".yml"):
        if invert:
            raise InputError(f"invert does not apply to ROS map {str(p)!r}: set 'negate' in its YAML")
        if resolution_m is not None or origin_m is not None:
            raise InputError(f"ROS map {str(p)!r} states its own resolution and origin; do not pass them")
        return load_ros_map(p)
    res = PAPER_RESOLUTION_M if resolution_m is None else resolution_m
    origin = (0.0, 0.0) if origin_m is None else origin_m
    if suffix in (".png", ".bmp"):
        return load_image(p, invert=invert, resolution_m=res, origin_m=origin)
    if suffix == ".npy":
        return load_npy(p, invert=invert, resolution_m=res, origin_m=origin)
    if suffix == ".map":
        if invert:
            raise InputError(f"invert does not apply to MovingAI map {str(p)!r}")
        return load_movingai_map(p, resolution_m=res, origin_m=origin)
    if suffix == ".pgm":
        raise MapFormatError(
            f"{str(p)!r}: a bare .pgm is ambiguous (ROS PGMs are white = free); load its .yaml, "
            "or call companion.maps.image.load_image with the right 'invert'"
        )
    if suffix == ".scen":
        raise MapFormatError(f"{str(p)!r} is a MovingAI scenario list, not a map: use load_scenarios")
    raise MapFormatError(
        f"{str(p)!r}: unknown map format {suffix or '(no extension)'!r}; "
        f"expected one of {', '.join(MAP_SUFFIXES)}"
    )
