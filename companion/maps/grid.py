"""The occupancy grid every planner works on.

Cells are indexed (row, col) with row 0 at the top of the image. The world frame is the ROS map frame
(x right, y up, metres); ``origin_m`` is the world position of the bottom-left corner of the bottom-left
cell, as in a ROS map_server YAML file.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from companion.errors import InputError

__all__ = ["OccupancyGrid", "PAPER_RESOLUTION_M", "PAPER_CELLS_PER_M"]

#: The paper's (and the model's) scale: 8 cells per metre.
PAPER_CELLS_PER_M = 8  # the paper's map scale, and the SkelUnet models' working scale
PAPER_RESOLUTION_M = 1.0 / PAPER_CELLS_PER_M  # 0.125 m per cell (exact in binary)


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A 2-D occupancy grid.

    Attributes
    ----------
    free : ndarray of bool, shape (H, W)
        True where the cell is known to be free. Unknown cells are not free.
    resolution_m : float
        Side of a cell in metres.
    origin_m : tuple of float
        World (x, y) in metres of the bottom-left corner of the bottom-left cell.
    """

    free: np.ndarray
    resolution_m: float = PAPER_RESOLUTION_M
    origin_m: tuple[float, float] = (0.0, 0.0)
    unknown: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        free = np.asarray(self.free)
        if free.ndim != 2 or free.shape[0] == 0 or free.shape[1] == 0:
            raise InputError(f"an occupancy grid must be a non-empty 2-D array, got shape {free.shape}")
        if free.dtype != np.bool_:
            raise InputError(f"OccupancyGrid.free must be a bool array, got dtype {free.dtype}")
        if not (np.isfinite(self.resolution_m) and self.resolution_m > 0):
            raise InputError(f"resolution_m must be a positive number, got {self.resolution_m!r}")
        free = np.ascontiguousarray(free)
        free.flags.writeable = False
        object.__setattr__(self, "free", free)
        object.__setattr__(self, "origin_m", (float(self.origin_m[0]), float(self.origin_m[1])))

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        return (int(self.free.shape[0]), int(self.free.shape[1]))

    @property
    def occupied(self) -> np.ndarray:
        """Bool (H, W): True where a cell is not free (obstacle or unknown)."""
        return ~self.free

    def contains_px(self, x_px: float, y_px: float) -> bool:
        """Whether image point (x = column, y = row) lies on the map (cell centres are integers)."""
        rows, cols = self.shape
        return bool(-0.5 <= x_px < cols - 0.5 and -0.5 <= y_px < rows - 0.5)

    def px_to_cell(self, x_px: float, y_px: float) -> tuple[int, int]:
        """(row, col) of the cell holding image point (x, y); raises InputError outside the map."""
        if not (np.isfinite(x_px) and np.isfinite(y_px)) or not self.contains_px(x_px, y_px):
            raise InputError(
                f"point X,Y = {x_px:g},{y_px:g} lies outside the {self.shape[1]}x{self.shape[0]} map"
            )
        return int(np.floor(y_px + 0.5)), int(np.floor(x_px + 0.5))

    def px_to_world(self, px: np.ndarray) -> np.ndarray:
        """Image points (N, 2) as (x = col, y = row) → world (N, 2) as (x_m, y_m)."""
        px = np.asarray(px, dtype=float).reshape(-1, 2)
        rows = self.shape[0]
        x_m = self.origin_m[0] + (px[:, 0] + 0.5) * self.resolution_m
        y_m = self.origin_m[1] + (rows - 0.5 - px[:, 1]) * self.resolution_m
        return np.stack([x_m, y_m], axis=1)

    def world_to_px(self, xy_m: np.ndarray) -> np.ndarray:
        """World (N, 2) as (x_m, y_m) → image points (N, 2) as (x = col, y = row), not rounded."""
        xy_m = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        rows = self.shape[0]
        x_px = (xy_m[:, 0] - self.origin_m[0]) / self.resolution_m - 0.5
        y_px = rows - 0.5 - (xy_m[:, 1] - self.origin_m[1]) / self.resolution_m
        return np.stack([x_px, y_px], axis=1)

    @classmethod
    def from_obstacles(
        cls,
        obstacle: np.ndarray,
        *,
        resolution_m: float = PAPER_RESOLUTION_M,
        origin_m: tuple[float, float] = (0.0, 0.0),
    ) -> OccupancyGrid:
        """Grid from an obstacle mask (nonzero = obstacle), the paper's convention."""
        return cls(free=np.asarray(obstacle) == 0, resolution_m=resolution_m, origin_m=origin_m)
