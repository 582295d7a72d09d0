"""Collisions of a flown trajectory with the map: the vehicle's footprint disc laid along the path.

The trajectory is densified so that no step is longer than half a cell: every point of the flown line
is then within a quarter cell of a sample, so a square closer than radius - res / 4 to the line is
always found, however far apart the recorded fixes are. At every sample the footprint disc is tested
against each occupied cell's square *exactly* (the distance from the disc's centre to the closed square,
not a sampling of the disc). A sample collides when that distance is at most the footprint radius
(touching counts); it is a near-collision when the distance is above the radius but at most
radius + ``near_margin_m``, as in the seed paper's Figure 1.

Everything is in metres in the map frame (the ROS convention: x right, y up; ``OccupancyGrid.origin_m``
is the bottom-left corner of the map). Cell (row, col) covers
x in [x0 + col * res, x0 + (col + 1) * res] and y in [y0 + (H - 1 - row) * res, y0 + (H - row) * res].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import distance_transform_edt

from companion.errors import InputError
from companion.maps.grid import OccupancyGrid
from companion.roadmap.cspace import DEFAULT_VEHICLE_CONFIG, vehicle_half_span_m
from ground_tools.tracking import as_points_xy

__all__ = [
    "FootprintOptions",
    "CollisionReport",
    "footprint_collisions",
    "footprint_collisions_px",
    "densify",
    "disc_square_distance_m",
    "vehicle_footprint_radius_m",
    "VEHICLE_CONFIG",
    "DEFAULT_NEAR_MARGIN_M",
]

#: ``configs/vehicle.toml`` at the repository root, where the vehicle's size is stated.
VEHICLE_CONFIG = DEFAULT_VEHICLE_CONFIG
#: A sample closer than footprint radius + this to an obstacle (and not colliding) is a near-collision.
DEFAULT_NEAR_MARGIN_M = 0.1
# Largest (samples x window cells) block evaluated at once.
_MAX_BLOCK = 2_000_000


def vehicle_footprint_radius_m(config_path: str | Path | None = None) -> float:
    """Half the vehicle's span (rotor tip to rotor tip), from ``[physical]`` of ``configs/vehicle.toml``: the
    companion's own reader (:func:`companion.roadmap.cspace.vehicle_half_span_m`), so the planner's disc and
    the footprint judged here come from one place. InputError on a missing file or span."""
    return vehicle_half_span_m(config_path)


@dataclass(frozen=True, kw_only=True)
class FootprintOptions:
    """How the footprint is laid along the trajectory.

    Attributes
    ----------
    radius_m
        Footprint disc radius in metres; ``None``: half the vehicle's span (``vehicle_footprint_radius_m``).
    collision_margin_m
        Added to the radius for the collision test (a safety margin), metres, >= 0.
    near_margin_m
        A sample whose clearance is above the collision radius but within it + this is a near-collision.
    max_step_cells
        Longest step between samples after densifying, in cells, in (0, 0.5] so no cell is skipped.
    outside_is_obstacle
        Whether the space beyond the map's edge counts as occupied (like unknown cells) or as free.
    """

    radius_m: float | None = None
    collision_margin_m: float = 0.0
    near_margin_m: float = DEFAULT_NEAR_MARGIN_M
    max_step_cells: float = 0.5
    outside_is_obstacle: bool = True

    def __post_init__(self) -> None:
        if self.radius_m is not None and not _positive(self.radius_m):
            raise InputError(f"radius_m must be a positive number of metres, got {self.radius_m!r}")
        for name in ("collision_margin_m", "near_margin_m"):
            value = getattr(self, name)
            if not _number(value) or not value >= 0:
                raise InputError(f"{name} must be a number >= 0, got {value!r}")
        if not _positive(self.max_step_cells) or self.max_step_cells > 0.5:
            raise InputError(f"max_step_cells must be in (0, 0.5], got {self.max_step_cells!r}")


def _number(x: object) -> bool:
    return not isinstance(x, bool) and isinstance(x, int | float) and math.isfinite(x)


def _positive(x: object) -> bool:
    return _number(x) and x > 0  # type: ignore[operator]


@dataclass(frozen=True, eq=False)
class CollisionReport:
    """Footprint test of every densified sample.

    Attributes
    ----------
    samples_xy_m : ndarray of float, shape (M, 2)
        The densified trajectory, world (x, y) metres; the input points are among them.
    segment_index : ndarray of int, shape (M,)
        Index i of the input segment (point i to i + 1) a sample lies on; the last point gets N - 1.
    clearance_m : ndarray of float, shape (M,)
        Distance from the sample to the nearest occupied cell's square (0 inside one); ``inf`` where none
        lies within collision radius + near margin.
    collision, near : ndarray of bool, shape (M,)
        ``clearance_m <= radius_m``; ``radius_m < clearance_m <= radius_m + near_margin_m``.
    radius_m, near_margin_m : float
        The collision radius used (footprint radius + collision margin) and the near margin.
    """

    samples_xy_m: np.ndarray
    segment_index: np.ndarray
    clearance_m: np.ndarray
    collision: np.ndarray
    near: np.ndarray
    radius_m: float
    near_margin_m: float

    @property
    def n_samples(self) -> int:
        return int(self.collision.size)

    @property
    def n_collisions(self) -> int:
        """Number of colliding samples."""
        return int(np.count_nonzero(self.collision))

    @property
    def n_near(self) -> int:
        """Number of near-collision samples (not colliding, within the near margin)."""
        return int(np.count_nonzero(self.near))

    @property
    def n_collision_events(self) -> int:
        """Number of runs of consecutive colliding samples."""
        c = self.collision.astype(np.int8)
        return int(np.count_nonzero(np.diff(c, prepend=0) == 1))

    def summary(self) -> dict[str, float | int]:
        return {
            "n_samples": self.n_samples,
            "n_collisions": self.n_collisions,
            "n_collision_events": self.n_collision_events,
            "n_near": self.n_near,
            "radius_m": self.radius_m,
            "near_margin_m": self.near_margin_m,
            "min_clearance_m": float(self.clearance_m.min()),
        }


def densify(points: np.ndarray, max_step: float) -> tuple[np.ndarray, np.ndarray]:
    """Resample a polyline so that no step exceeds ``max_step`` (same unit as the points).

    Each segment of length L is cut into ceil(L / max_step) equal steps (at least one); the input points
    are kept. Returns the samples, shape (M, 2), and the segment index of each, shape (M,).
    """
    pts = as_points_xy(points, "points")
    if not _positive(max_step):
        raise InputError(f"max_step must be a positive number, got {max_step!r}")
    if pts.shape[0] == 1:
        return pts.copy(), np.zeros(1, dtype=np.int64)
    seg = np.diff(pts, axis=0)
    n = np.maximum(1, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / max_step)).astype(np.int64)
    index = np.repeat(np.arange(n.size), n)
    start = np.repeat(np.cumsum(n) - n, n)
    t = (np.arange(index.size) - start) / n[index]
    samples = pts[index] + t[:, None] * seg[index]
    return np.vstack([samples, pts[-1:]]), np.append(index, n.size)


def disc_square_distance_m(
    xy_m: np.ndarray, lo_m: np.ndarray, hi_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Exact distance from points to closed axis-aligned squares (rectangles), broadcasting.

    Parameters
    ----------
    xy_m : ndarray, shape (..., 2)
        Points (disc centres).
    lo_m, hi_m : ndarray, shape (..., 2)
        The rectangles' lower-left and upper-right corners.

    Returns
    -------
    dist_m, dist2_m2 : ndarray
        The distance (0 inside) and its square; a disc of radius r overlaps the square iff dist2 <= r**2.
    """
    d = np.maximum(np.maximum(lo_m - xy_m, xy_m - hi_m), 0.0)
    dist2 = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]
    return np.sqrt(dist2), dist2


def _clearance(
    grid: OccupancyGrid, xy_m: np.ndarray, reach_m: float, outside_is_obstacle: bool
) -> np.ndarray:
    """Squared distance from each sample to the nearest occupied square within ``reach_m``; inf beyond."""
    occ = ~grid.free
    h, w = grid.shape
    res = grid.resolution_m
    x0, y0 = grid.origin_m
    u = np.floor((xy_m[:, 0] - x0) / res).astype(np.int64)  # column of the sample
    v = np.floor((xy_m[:, 1] - y0) / res).astype(np.int64)  # row counted from the bottom
    m = int(math.ceil(reach_m / res)) + 1  # every square within reach_m lies in this window
    off = np.arange(-m, m + 1, dtype=np.int64)
    dc = np.tile(off, off.size)  # column offsets of the (2m + 1)^2 window
    dv = np.repeat(off, off.size)  # row offsets, counted upwards
    out = np.full(xy_m.shape[0], np.inf)
    todo = np.flatnonzero(_maybe_within(occ, u, h - 1 - v, reach_m / res, outside_is_obstacle))
    chunk = max(1, _MAX_BLOCK // dc.size)
    for s in range(0, todo.size, chunk):
        i = todo[s : s + chunk]
        col = u[i, None] + dc[None, :]
        vb = v[i, None] + dv[None, :]
        row = h - 1 - vb
        inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
        occupied = np.where(inside, occ[np.clip(row, 0, h - 1), np.clip(col, 0, w - 1)], outside_is_obstacle)
        lo = np.stack([x0 + col * res, y0 + vb * res], axis=-1)
        hi = np.stack([x0 + (col + 1) * res, y0 + (vb + 1) * res], axis=-1)
        _, dist2 = disc_square_distance_m(xy_m[i, None, :], lo, hi)
        dist2 = np.where(occupied & (dist2 <= reach_m * reach_m), dist2, np.inf)
        out[i] = dist2.min(axis=1)
    return out


def _maybe_within(
    occ: np.ndarray, col: np.ndarray, row: np.ndarray, reach_cells: float, outside_is_obstacle: bool
) -> np.ndarray:
    """Which samples may have an occupied square within ``reach_cells``: a cheap, safe pre-filter.

    From a sample in cell A to the square of an obstacle cell B is at least |centre A - centre B| - sqrt2
    cells (half a diagonal at each end), so a sample whose cell is farther than reach + sqrt2 from every
    obstacle cell centre cannot be within reach. Samples off the map are always kept.
    """
    h, w = occ.shape
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    # The nearest cells beyond the edge are the ring just outside it.
    ring = np.pad(occ, 1, constant_values=outside_is_obstacle)
    if not ring.any():
        return ~inside
    cc = distance_transform_edt(~ring)[1:-1, 1:-1]  # cells from each centre to the nearest obstacle centre
    near = cc[np.clip(row, 0, h - 1), np.clip(col, 0, w - 1)] <= reach_cells + math.sqrt(2.0) + 1e-9
    return ~inside | near


def footprint_collisions(
    grid: OccupancyGrid, traj_xy_m: np.ndarray, options: FootprintOptions | None = None
) -> CollisionReport:
    """Lay the footprint disc along a flown trajectory and flag collisions and near-collisions.

    Parameters
    ----------
    grid
        The map (occupied = not free, unknown included); its resolution and origin place the cells.
    traj_xy_m : array_like, shape (N, 2)
        The flown positions, world (x, y) metres in the map frame, in order.
    options
        ``FootprintOptions``; default: half the vehicle's span, no collision margin, 0.1 m near margin.

    Returns
    -------
    CollisionReport

    Raises
    ------
    InputError
        (a ``ValueError``) for a trajectory of the wrong shape or with non-finite points, bad options.
    """
    if not isinstance(grid, OccupancyGrid):
        raise InputError(
            f"grid must be an OccupancyGrid (it places cells in metres), got {type(grid).__name__}"
        )
    opts = FootprintOptions() if options is None else options
    traj = as_points_xy(traj_xy_m, "traj_xy_m")
    footprint_m = vehicle_footprint_radius_m() if opts.radius_m is None else float(opts.radius_m)
    radius_m = footprint_m + float(opts.collision_margin_m)
    near_m = float(opts.near_margin_m)
    samples, segment = densify(traj, opts.max_step_cells * grid.resolution_m)
    dist2 = _clearance(grid, samples, radius_m + near_m, opts.outside_is_obstacle)
    # Squared distances against squared radii (no square root in between): a disc exactly touching a
    # square collides.
    collision = dist2 <= radius_m * radius_m
    near = ~collision & (dist2 <= (radius_m + near_m) ** 2)
    return CollisionReport(
        samples_xy_m=samples,
        segment_index=segment,
        clearance_m=np.sqrt(dist2),
        collision=collision,
        near=near,
        radius_m=radius_m,
        near_margin_m=near_m,
    )


def footprint_collisions_px(
    grid: OccupancyGrid, traj_px: np.ndarray, options: FootprintOptions | None = None
) -> CollisionReport:
    """``footprint_collisions`` for a trajectory given as image points (N, 2) (x = column, y = row)."""
    return footprint_collisions(grid, grid.px_to_world(as_points_xy(traj_px, "traj_px")), options)
