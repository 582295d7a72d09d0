"""Benchmark peers that are not part of the installed package: pyastar2d (C++ grid A*).

:func:`pyastar2d_path` is *not* the problem ``companion.roadmap.grid_astar`` solves: pyastar2d charges a
diagonal step like an orthogonal one (the target cell's weight, 1 here), so it minimises the number of
steps, and it allows corner cutting (a diagonal squeezing between two blocked cells). Its paths can
therefore be shorter than the no-corner-cutting optimum in octile length, or longer than the octile optimum
where it trades diagonals for orthogonal steps; the wrapper reports the octile length of its path.

Scripts beside this file import it as ``from peers import pyastar2d_path``; tests as ``benchmarks.peers``.
"""

from __future__ import annotations

import numpy as np
import pyastar2d  # a dev dependency only, which is why this lives in benchmarks/

from companion.errors import InputError, NoPathError
from companion.roadmap.grid_astar import octile_length

__all__ = ["pyastar2d_path"]


def pyastar2d_path(
    free: np.ndarray, start_rc: tuple[int, int], goal_rc: tuple[int, int]
) -> tuple[np.ndarray, float]:
    """The grid-A* peer: pyastar2d on the same bool grid (H, W), diagonals allowed, corners cut.

    Same signature and errors as ``grid_astar`` (InputError off the grid, NoPathError when blocked or
    unreachable); returns (path int64 (N, 2) (row, col), its octile length in cells).
    """
    grid = np.asarray(free)
    if grid.ndim != 2 or grid.dtype != np.bool_ or 0 in grid.shape:
        raise InputError(f"free must be a non-empty 2-D bool array, got {grid.dtype} {grid.shape}")
    rows, cols = grid.shape
    s = (int(start_rc[0]), int(start_rc[1]))
    t = (int(goal_rc[0]), int(goal_rc[1]))
    for name, (r, c) in (("start", s), ("goal", t)):
        if not (0 <= r < rows and 0 <= c < cols):
            raise InputError(f"{name} (row, col) = ({r}, {c}) lies outside the {rows}x{cols} grid")
        if not grid[r, c]:
            raise NoPathError(f"{name} (row, col) = ({r}, {c}) is blocked")
    weights = np.where(grid, np.float32(1.0), np.float32(np.inf)).astype(np.float32)
    path = pyastar2d.astar_path(weights, s, t, allow_diagonal=True)
    if path is None:
        raise NoPathError(f"no path from (row, col) = {s} to {t}: they lie in different free regions")
    path = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    return path, octile_length(path)
