"""The robot's size in ``python -m ground_tools benchmark``: the radius flag, the planner variants (the
methods and a sweep of SkelUnet's clearance weight), what the disc's configuration space says of each query,
and the planned path's least clearance (docs/benchmark.md, "The robot's size").

The queries are sampled on the map as drawn, the same for every method and every radius: a start or goal
closer than R to a wall, or a goal behind a passage the disc cannot pass, is *refused* by every planner
(``NoPathError``), and counted as a failure. :func:`cspace_labels` says which queries the disc can fly at
all (``cspace_reachable``): grid A* on the same configuration space solves exactly those.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.errors import InputError
from companion.maps.grid import OccupancyGrid
from companion.maps.regions import PATH_CONNECTIVITY, free_regions
from companion.roadmap.costs import check_clearance_weight
from companion.roadmap.cspace import RobotSpace, segment_square_distance

__all__ = [
    "VEHICLE",
    "vehicle_radius_m",
    "parse_robot_radius",
    "parse_weights",
    "Variant",
    "variants",
    "cspace_labels",
    "path_clearance_m",
    "PATH_CLEARANCE_CAP_M",
]

#: The word ``--robot-radius-m`` takes for the daemon's default radius.
VEHICLE = "vehicle"
#: The least clearance of a path is searched up to this far (m); a path farther from every wall gets it.
PATH_CLEARANCE_CAP_M = 3.0


def vehicle_radius_m() -> float:
    """The daemon's default radius: half the vehicle's span plus the tracking margin
    (``PlannerConfig().radius_m()``, 0.285 m with ``configs/vehicle.toml``)."""
    from companion.daemon.config import PlannerConfig  # the daemon's config: only when asked for

    return PlannerConfig().radius_m()


def parse_robot_radius(text: str, flag: str) -> float:
    """``--robot-radius-m``: metres >= 0, or ``vehicle`` for :func:`vehicle_radius_m`."""
    if text.strip().lower() == VEHICLE:
        return vehicle_radius_m()
    try:
        r = float(text)
    except ValueError:
        raise InputError(f"{flag} takes metres >= 0 or {VEHICLE!r}, got {text!r}") from None
    if not (math.isfinite(r) and r >= 0):
        raise InputError(f"{flag} takes metres >= 0 or {VEHICLE!r}, got {text!r}")
    return r


def parse_weights(text: str, flag: str) -> tuple[float, ...]:
    """Comma-separated clearance weights, each finite and >= 0, none repeated."""
    try:
        ws = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise InputError(f"{flag} takes comma-separated weights >= 0, got {text!r}") from None
    for w in ws:
        check_clearance_weight(w, flag)
    if len(set(ws)) != len(ws):
        raise InputError(f"{flag}: a weight is repeated in {text!r}")
    return ws


@dataclass(frozen=True)
class Variant:
    """One planner the benchmark runs: ``label`` (the ``method`` column), the method, its weight."""

    label: str
    method: str
    clearance_weight: float


def variants(
    methods: tuple[str, ...], clearance_weight: float, sweep: tuple[float, ...]
) -> tuple[Variant, ...]:
    """The methods at ``clearance_weight``, then SkelUnet at each weight of ``sweep`` as ``skelunet-w<W>``."""
    out = [Variant(m, m, clearance_weight) for m in methods]
    out += [Variant(f"skelunet-w{w:g}", "skelunet", w) for w in sweep]
    return tuple(out)


def cspace_labels(grid: OccupancyGrid, robot_radius_m: float) -> np.ndarray:
    """Free regions (4-connected, as paths cross) of the disc's configuration space, int (H, W), 0 blocked."""
    labels, _ = free_regions(RobotSpace(grid, robot_radius_m).cgrid.free, connectivity=PATH_CONNECTIVITY)
    return labels


def path_clearance_m(grid: OccupancyGrid, path_rc: np.ndarray) -> float:
    """The least distance from the path's polyline to an occupied cell's square, metres (map as drawn, off
    the map occupied), exact (``segment_square_distance``), capped at :data:`PATH_CLEARANCE_CAP_M`.

    Parameters
    ----------
    path_rc : ndarray, shape (N, 2)
        The path's vertices, cells (row, col); N >= 1.
    """
    xy = np.asarray(path_rc, dtype=float).reshape(-1, 2)[:, ::-1]
    if len(xy) == 1:
        xy = np.concatenate([xy, xy])
    cap_px = PATH_CLEARANCE_CAP_M / grid.resolution_m
    d = segment_square_distance(grid.occupied, xy[:-1], xy[1:], max_px=cap_px)
    return float(d.min()) * grid.resolution_m
