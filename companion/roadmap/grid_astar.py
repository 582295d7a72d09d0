"""Grid A*, the paper's baseline planner: 8-connected, octile costs, no corner cutting.

Moves go to the 8 neighbours; an orthogonal step costs 1 cell, a diagonal step sqrt(2). A diagonal step is
allowed only when both orthogonal cells it passes between are free (no corner cutting), which is the
MovingAI benchmark's rule, so the lengths returned here are its optimal lengths. The octile distance
``max(|dr|, |dc|) + (sqrt(2) − 1)·min(|dr|, |dc|)`` is the exact cost on an empty grid, so with obstacles
it bounds every path's length from below.

The search itself is compiled: :func:`companion.maps.gridpaths.shortest_path` is an A* in numba with the
octile heuristic, so the length returned is optimal (the path among equally short ones may differ from
another A*'s).

The benchmark peer pyastar2d (C++) solves a different problem (diagonal steps cost 1, corners may be
cut); its wrapper is ``benchmarks/peers.py``, outside the installed package.
"""

from __future__ import annotations

import math

import numpy as np

from companion.errors import InputError, NoPathError
from companion.maps.gridpaths import shortest_path

__all__ = ["grid_astar", "octile_length", "SQRT2"]

SQRT2 = math.sqrt(2.0)


def _check_query(free: np.ndarray, start_rc: tuple[int, int], goal_rc: tuple[int, int]) -> np.ndarray:
    grid = np.asarray(free)
    if grid.ndim != 2 or grid.shape[0] == 0 or grid.shape[1] == 0:
        raise InputError(f"free must be a non-empty 2-D array, got shape {grid.shape}")
    if grid.dtype != np.bool_:
        raise InputError(f"free must be a bool array, got dtype {grid.dtype}")
    rows, cols = grid.shape
    for name, rc in (("start", start_rc), ("goal", goal_rc)):
        if len(rc) != 2:
            raise InputError(f"{name} must be a (row, col) pair, got {rc!r}")
        r, c = int(rc[0]), int(rc[1])
        if not (0 <= r < rows and 0 <= c < cols):
            raise InputError(f"{name} (row, col) = ({r}, {c}) lies outside the {rows}x{cols} grid")
    sr, sc = int(start_rc[0]), int(start_rc[1])
    gr, gc = int(goal_rc[0]), int(goal_rc[1])
    if not grid[sr, sc]:
        raise NoPathError(f"start (row, col) = ({sr}, {sc}) is blocked")
    if not grid[gr, gc]:
        raise NoPathError(f"goal (row, col) = ({gr}, {gc}) is blocked")
    return grid


def octile_length(path_rc: np.ndarray) -> float:
    """Length in cells of a path of 8-neighbour steps, (N, 2) (row, col): orthogonal 1, diagonal sqrt(2)."""
    p = np.asarray(path_rc, dtype=np.int64).reshape(-1, 2)
    if len(p) < 2:
        return 0.0
    steps = np.abs(np.diff(p, axis=0))
    diagonal = int(np.count_nonzero((steps[:, 0] == 1) & (steps[:, 1] == 1)))
    return float(len(steps) - diagonal) + diagonal * SQRT2


def grid_astar(
    free: np.ndarray, start_rc: tuple[int, int], goal_rc: tuple[int, int]
) -> tuple[np.ndarray, float]:
    """Shortest 8-connected path without corner cutting on a bool grid.

    Parameters
    ----------
    free : ndarray of bool, shape (H, W)
        True where a cell can be entered.
    start_rc, goal_rc : (int, int)
        (row, col) of the start and goal cells.

    Returns
    -------
    path_rc : ndarray of int64, shape (N, 2)
        (row, col) of every cell from start to goal inclusive; consecutive cells are 8-neighbours.
    length_cells : float
        Path length in cells (orthogonal step 1, diagonal sqrt(2)); 0.0 when start == goal.

    Raises
    ------
    InputError
        ``free`` is not a 2-D bool array, or start / goal lies outside it.
    NoPathError
        The start or goal is blocked, or the goal is unreachable; ``reason`` says which.
    """
    grid = _check_query(free, start_rc, goal_rc)
    s = (int(start_rc[0]), int(start_rc[1]))
    t = (int(goal_rc[0]), int(goal_rc[1]))
    path = shortest_path(grid, s, t)
    if path is None:
        raise NoPathError(f"no path from (row, col) = {s} to {t}: they lie in different free regions")
    return path, octile_length(path)
