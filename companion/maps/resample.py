"""Resampling an occupancy grid to another cell size, conservatively.

The rule, for both directions and any ratio: a target cell is free only if every source cell its square
overlaps (with positive area) is free and the square lies inside the source map. Downsampling by an integer
factor k therefore makes a coarse cell free only when all k×k fine cells are; upsampling by an integer factor
replicates each cell; a non-integer ratio lets a target cell straddling a free and a blocked source cell be
blocked. A target cell that is not free is *unknown* when none of the cells it overlaps is a known obstacle
(it overlaps unknown cells or lies partly outside the source map), otherwise an obstacle.

Extent: the origin (the world position of the bottom-left corner) is kept, the bottom-left cells line up,
and the target grid has ``ceil(extent / resolution_m)`` cells per axis, so it covers the whole source map and
reaches past its top/right edge by less than one target cell (that margin is unknown, hence not free).
"""

from __future__ import annotations

import math

import numpy as np

from companion.errors import InputError
from companion.maps.grid import OccupancyGrid

__all__ = ["resample"]

_TOL = 1e-9  # in source cells: ratios like 0.125 / 0.05 are not exact in binary floating point


def _spans(n_src: int, ratio: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per target cell on an axis: first and past-the-end source cell it overlaps, leaves-the-map flag."""
    n_dst = max(1, math.ceil(n_src / ratio - _TOL))
    j = np.arange(n_dst, dtype=np.float64)
    lo = np.floor(j * ratio + _TOL).astype(np.int64)
    hi = np.ceil((j + 1) * ratio - _TOL).astype(np.int64)
    outside = hi > n_src
    return np.minimum(lo, n_src), np.minimum(hi, n_src), outside


def _box_counts(
    mask: np.ndarray, r0: np.ndarray, r1: np.ndarray, c0: np.ndarray, c1: np.ndarray
) -> np.ndarray:
    """Number of True cells of ``mask`` in every box [r0[i]:r1[i], c0[j]:c1[j]], shape (len(r0), len(c0))."""
    import cv2

    # OpenCV's integral image, one compiled pass: int32 sums while they cannot overflow (twice as fast).
    depth = cv2.CV_32S if mask.size < 2**31 else cv2.CV_64F
    s = cv2.integral(np.ascontiguousarray(mask, dtype=np.uint8), sdepth=depth)
    r0, r1 = r0[:, None], r1[:, None]
    c0, c1 = c0[None, :], c1[None, :]
    return np.asarray(s[r1, c1] - s[r0, c1] - s[r1, c0] + s[r0, c0])


def resample(grid: OccupancyGrid, resolution_m: float) -> OccupancyGrid:
    """The grid at cell size ``resolution_m`` (metres), by the conservative rule of the module docstring.

    Parameters
    ----------
    grid : OccupancyGrid
    resolution_m : float
        Target side of a cell in metres, > 0.

    Returns
    -------
    OccupancyGrid
        Same ``origin_m``; shape (ceil(H·r/R), ceil(W·r/R)) for source r and target R. ``unknown`` is None
        only when the source has none and no target cell leaves the source extent.
    """
    if not (isinstance(resolution_m, int | float) and math.isfinite(resolution_m) and resolution_m > 0):
        raise InputError(f"resolution_m must be a positive number, got {resolution_m!r}")
    ratio = float(resolution_m) / grid.resolution_m
    if abs(ratio - 1.0) <= _TOL:
        return OccupancyGrid(
            free=grid.free.copy(),
            resolution_m=float(resolution_m),
            origin_m=grid.origin_m,
            unknown=None if grid.unknown is None else np.array(grid.unknown, dtype=bool),
        )

    # Work bottom-up so that row 0 is the row that touches the origin.
    free_bu = grid.free[::-1]
    blocked = ~free_bu
    if grid.unknown is None:
        known_obstacle = blocked
    else:
        known_obstacle = blocked & ~np.asarray(grid.unknown, dtype=bool)[::-1]

    r0, r1, r_out = _spans(grid.shape[0], ratio)
    c0, c1, c_out = _spans(grid.shape[1], ratio)
    outside = r_out[:, None] | c_out[None, :]
    blocked_count = _box_counts(blocked, r0, r1, c0, c1)
    free_dst = (blocked_count == 0) & ~outside
    if grid.unknown is None:  # every blocked cell is a known obstacle: the same count
        obstacle_dst = blocked_count > 0
    else:
        obstacle_dst = _box_counts(known_obstacle, r0, r1, c0, c1) > 0
    unknown_dst = ~free_dst & ~obstacle_dst

    has_unknown = grid.unknown is not None or bool(outside.any())
    return OccupancyGrid(
        free=np.ascontiguousarray(free_dst[::-1]),
        resolution_m=float(resolution_m),
        origin_m=grid.origin_m,
        unknown=np.ascontiguousarray(unknown_dst[::-1]) if has_unknown else None,
    )
