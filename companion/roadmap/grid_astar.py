"""Grid A*, the paper's baseline planner: 8-connected, octile costs, no corner cutting.

Moves go to the 8 neighbours; an orthogonal step costs 1 cell, a diagonal step sqrt(2). A diagonal step is
allowed only when both orthogonal cells it passes between are free (no corner cutting), which is the
MovingAI benchmark's rule, so the lengths returned here are its optimal lengths. The octile distance
``max(|dr|, |dc|) + (sqrt(2) − 1)·min(|dr|, |dc|)`` is the exact cost on an empty grid, hence admissible and
consistent: a cell is expanded at most once and the first time the goal is popped its cost is optimal.

Why the kernel looks the way it does (pure Python, every statement in the inner loop counts):

* the grid is padded with one blocked cell on every side, so neighbours need no bounds checks;
* cells are flat indices into the padded grid; neighbour offsets are precomputed;
* the heuristic of every cell is computed once with numpy;
* g-costs, parents and the heuristic are plain Python lists in the loop: a list element read is several
  times faster than a numpy scalar read (the arrays are made with numpy and converted once);
* the heap holds ``(f, −g, cell)``: among equal f it pops the deepest node first (larger g), which expands
  far fewer cells on open ground, where many nodes tie.

:func:`pyastar2d_path` wraps pyastar2d (C++), the benchmark peer. It is *not* the same problem: pyastar2d
charges a diagonal step like an orthogonal one (the target cell's weight, 1 here), so it minimises the
number of steps, and it allows corner cutting (a diagonal squeezing between two blocked cells). Its paths
can therefore be shorter than the no-corner-cutting optimum in octile length, or longer than the octile
optimum where it trades diagonals for orthogonal steps; the wrapper reports the octile length of its path.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from companion.errors import InputError, NoPathError

__all__ = ["grid_astar", "pyastar2d_path", "octile_length", "SQRT2"]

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


def _astar_kernel(free: np.ndarray, start_rc: tuple[int, int], goal_rc: tuple[int, int]) -> list[int] | None:
    """Flat padded indices from start to goal, or None when the goal is unreachable."""
    rows, cols = free.shape
    w = cols + 2
    padded = np.zeros((rows + 2, w), dtype=np.uint8)
    padded[1:-1, 1:-1] = free
    free_flat = padded.tobytes()  # side checks for diagonals (bytes indexing is fast)
    open_ok = bytearray(free_flat)  # free and not yet expanded

    gr, gc = goal_rc[0] + 1, goal_rc[1] + 1
    dr = np.abs(np.arange(rows + 2, dtype=np.float64) - gr)[:, None]
    dc = np.abs(np.arange(w, dtype=np.float64) - gc)[None, :]
    h: list[float] = (np.maximum(dr, dc) + (SQRT2 - 1.0) * np.minimum(dr, dc)).ravel().tolist()

    n = (rows + 2) * w
    g: list[float] = [math.inf] * n
    parent: list[int] = [-1] * n
    start = (start_rc[0] + 1) * w + start_rc[1] + 1
    goal = gr * w + gc

    ortho = (-w, w, -1, 1)
    # (offset, first side, second side): both sides must be free (no corner cutting)
    diag = ((-w - 1, -w, -1), (-w + 1, -w, 1), (w - 1, w, -1), (w + 1, w, 1))
    heappush, heappop = heapq.heappush, heapq.heappop
    sqrt2 = SQRT2

    g[start] = 0.0
    heap: list[tuple[float, float, int]] = [(h[start], -0.0, start)]
    while heap:
        _, neg_g, u = heappop(heap)
        if not open_ok[u]:
            continue  # stale entry of a cell already expanded
        if u == goal:
            break
        open_ok[u] = 0
        gu = -neg_g
        nv = gu + 1.0
        for d in ortho:
            v = u + d
            if open_ok[v] and nv < g[v]:
                g[v] = nv
                parent[v] = u
                heappush(heap, (nv + h[v], -nv, v))
        nv = gu + sqrt2
        for d, a, b in diag:
            v = u + d
            if open_ok[v] and free_flat[u + a] and free_flat[u + b] and nv < g[v]:
                g[v] = nv
                parent[v] = u
                heappush(heap, (nv + h[v], -nv, v))
    else:
        return None

    out = [goal]
    while out[-1] != start:
        out.append(parent[out[-1]])
    out.reverse()
    return out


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
    flat = _astar_kernel(grid, s, t)
    if flat is None:
        raise NoPathError(f"no path from (row, col) = {s} to {t}: they lie in different free regions")
    w = grid.shape[1] + 2
    idx = np.asarray(flat, dtype=np.int64)
    path = np.stack([idx // w - 1, idx % w - 1], axis=1)
    return path, octile_length(path)


def pyastar2d_path(
    free: np.ndarray, start_rc: tuple[int, int], goal_rc: tuple[int, int]
) -> tuple[np.ndarray, float]:
    """The benchmark peer: pyastar2d (C++) on the same grid, diagonals allowed.

    Same signature and errors as :func:`grid_astar`, but a different problem (module docstring): each step
    costs 1 whether diagonal or not, and corners may be cut. The length returned is the octile length
    (orthogonal 1, diagonal sqrt(2)) of the path pyastar2d found, so the two can be compared.
    """
    import pyastar2d  # the peer is a dev dependency only

    grid = _check_query(free, start_rc, goal_rc)
    weights = np.where(grid, np.float32(1.0), np.float32(np.inf)).astype(np.float32)
    s = (int(start_rc[0]), int(start_rc[1]))
    t = (int(goal_rc[0]), int(goal_rc[1]))
    path = pyastar2d.astar_path(weights, s, t, allow_diagonal=True)
    if path is None:
        raise NoPathError(f"no path from (row, col) = {s} to {t}: they lie in different free regions")
    path = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    return path, octile_length(path)
