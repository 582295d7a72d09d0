"""Navigation metrics of a path on an occupancy map, in two documented definitions.

``navigation_metrics(grid, path_xy, definition=...)`` returns five numbers that say how hard the space
around a path is: distance to the closest obstacle, average visibility, dispersion, characteristic
dimension and tortuosity. Two definitions share the names but not the arithmetic (see ``docs/metrics.md``):

``"paper"``
    The seed paper's definitions (Flores-Aquino et al., Table 5), taken over the path's own vertices.
    Rays end *on* the stopping cell (the obstacle, or the last cell inside the map); dispersion samples
    16 beam endpoints at a fixed range and is normalised by the path's arc length; tortuosity is
    chord / arc (<= 1), returned as ``tortuosity_chord_over_arc``.
``"barn"``
    Perille et al.'s BARN difficulty metrics (SSRR 2020) as their reference program computes them on a
    C-space grid: visibility counts the free cells a ray crosses, the cell itself included;
    dispersion looks for a wall within a radius along 16 directions, with wrap-around; all but
    tortuosity are averaged over the path cells; tortuosity is arc / chord (>= 1), returned as
    ``tortuosity_arc_over_chord``.

All lengths are in cells (Euclidean, between cell centres). A cell is indexed (row, col) inside; the
path is given as (x = column, y = row) image points, as on the command line.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import distance_transform_edt

from companion.errors import InputError
from companion.maps.grid import OccupancyGrid

__all__ = [
    "navigation_metrics",
    "occupancy_mask",
    "DEFINITIONS",
    "PAPER_KEYS",
    "BARN_KEYS",
    "PAPER_DISPERSION_RANGE_CELLS",
    "BARN_DISPERSION_RADIUS_CELLS",
]

#: The accepted values of ``navigation_metrics``'s ``definition``.
DEFINITIONS: tuple[str, ...] = ("paper", "barn")

#: Keys of the returned dict, in the order the definitions list them.
PAPER_KEYS = (
    "distance_to_closest_obstacle",
    "average_visibility",
    "dispersion",
    "characteristic_dimension",
    "tortuosity_chord_over_arc",
)
BARN_KEYS = (
    "distance_to_closest_obstacle",
    "average_visibility",
    "dispersion",
    "characteristic_dimension",
    "tortuosity_arc_over_chord",
)

#: The paper's dispersion beams end this many cells from the vertex.
PAPER_DISPERSION_RANGE_CELLS = 6.0
#: BARN's dispersion looks for a wall this many cells out (their program's ``disp_radius``).
BARN_DISPERSION_RADIUS_CELLS = 3.0

# The 8 ray directions as (d_row, d_col): E, NE, N, NW, W, SW, S, SE (image rows grow downwards).
_RAY_DIRS = np.array([(0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0), (1, 1)], dtype=np.int64)
# Opposite pairs of _RAY_DIRS indices: E+W, NE+SW, N+S, NW+SE.
_OPPOSITE_PAIRS = ((0, 4), (1, 5), (2, 6), (3, 7))
# BARN's 16 dispersion directions (d_row, d_col), in its circular order (see _barn_dispersion for the
# cost of each step).
_BARN_DISP_DIRS = np.array(
    [
        (0, 1), (1, 2), (1, 1), (2, 1), (1, 0), (2, -1), (1, -1), (1, -2),
        (0, -1), (-2, -1), (-1, -1), (-1, -2), (-1, 0), (-2, 1), (-1, 1), (-1, 2),
    ],
    dtype=np.int64,
)  # fmt: skip
# Largest (vertices x directions x steps) block the ray kernel builds at once.
_MAX_BLOCK = 4_000_000


def occupancy_mask(grid: OccupancyGrid | np.ndarray) -> np.ndarray:
    """Bool (H, W), True where a cell is an obstacle.

    Parameters
    ----------
    grid
        An ``OccupancyGrid`` (occupied = not ``free``, so unknown cells count as obstacles), or a 2-D
        bool / integer array where nonzero = obstacle (the paper's and BARN's convention).

    Raises
    ------
    InputError
        (a ``ValueError``) for anything that is not a non-empty 2-D bool or integer array.
    """
    if isinstance(grid, OccupancyGrid):
        return np.ascontiguousarray(~grid.free)
    arr = np.asarray(grid)
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InputError(f"grid must be a non-empty 2-D array, got shape {arr.shape}")
    if arr.dtype != np.bool_ and not np.issubdtype(arr.dtype, np.integer):
        raise InputError(f"grid must be a bool or integer array (nonzero = obstacle), got dtype {arr.dtype}")
    return np.ascontiguousarray(arr != 0)


def _path_cells(path_xy: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Validate an (N, 2) (col, row) path of whole cells on the map; return (rows, cols) int64 arrays."""
    arr = np.asarray(path_xy)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise InputError(f"path_xy must have shape (N, 2) with N >= 1, got shape {arr.shape}")
    if arr.dtype == np.bool_ or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise InputError(f"path_xy must be an integer or float array, got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.floating):
        bad = ~np.isfinite(arr) | (arr != np.round(arr))
        if bad.any():
            i = int(np.argwhere(bad)[0, 0])
            raise InputError(
                f"path_xy must hold whole cells, got X,Y = {arr[i, 0]:g},{arr[i, 1]:g} at vertex {i}"
            )
    cols = arr[:, 0].astype(np.int64)
    rows = arr[:, 1].astype(np.int64)
    h, w = shape
    outside = (cols < 0) | (cols >= w) | (rows < 0) | (rows >= h)
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise InputError(f"path vertex {i} X,Y = {cols[i]},{rows[i]} lies outside the {w}x{h} map")
    return rows, cols


def _nearest_obstacle_dist(occ: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Euclidean distance (cells) from each cell to the nearest obstacle cell; inf where there is none.

    The feature transform gives the nearest obstacle's index; the distance is computed here from the
    integer offsets so that it is exactly ``sqrt(dr**2 + dc**2)``.
    """
    if not occ.any():
        return np.full(rows.shape, np.inf)
    idx = distance_transform_edt(~occ, return_distances=False, return_indices=True)
    dr = idx[0][rows, cols].astype(np.int64) - rows
    dc = idx[1][rows, cols].astype(np.int64) - cols
    return np.sqrt((dr * dr + dc * dc).astype(np.float64))


def _free_runs(
    occ: np.ndarray, rows: np.ndarray, cols: np.ndarray, dirs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Walk from each cell along each direction, k = 0, 1, 2, ..., until an obstacle or the map edge.

    Returns
    -------
    n_free : ndarray of int64, shape (N, D)
        Number of consecutive free in-map cells starting with the cell itself (0 when it is an obstacle).
    hit : ndarray of bool, shape (N, D)
        True where the walk ended on an obstacle cell, False where it left the map.
    """
    h, w = occ.shape
    n, d = rows.size, dirs.shape[0]
    k = np.arange(max(h, w) + 1, dtype=np.int64)  # at k = max(h, w) every walk is off the map
    n_free = np.empty((n, d), dtype=np.int64)
    hit = np.empty((n, d), dtype=bool)
    chunk = max(1, _MAX_BLOCK // (d * k.size))
    for s in range(0, n, chunk):
        r = rows[s : s + chunk, None, None] + dirs[None, :, 0, None] * k
        c = cols[s : s + chunk, None, None] + dirs[None, :, 1, None] * k
        inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        on_obstacle = inside & occ[np.clip(r, 0, h - 1), np.clip(c, 0, w - 1)]
        stop = np.argmax(~inside | on_obstacle, axis=2)
        n_free[s : s + chunk] = stop
        hit[s : s + chunk] = np.take_along_axis(on_obstacle, stop[..., None], axis=2)[..., 0]
    return n_free, hit


def _arc_and_chord(rows: np.ndarray, cols: np.ndarray) -> tuple[float, float]:
    dr = np.diff(rows).astype(np.float64)
    dc = np.diff(cols).astype(np.float64)
    arc = float(np.sum(np.sqrt(dr * dr + dc * dc)))
    chord = math.hypot(float(rows[-1] - rows[0]), float(cols[-1] - cols[0]))
    return arc, chord


def _ratio(num: float, den: float) -> float:
    """num / den, with 0 / 0 = nan and x / 0 = inf for x > 0 (a path that returns to its start)."""
    if den > 0:
        return num / den
    return math.nan if num == 0 else math.inf


def _paper(
    occ: np.ndarray, rows: np.ndarray, cols: np.ndarray, dispersion_range_cells: float
) -> dict[str, float]:
    h, w = occ.shape
    n_free, hit = _free_runs(occ, rows, cols, _RAY_DIRS)
    # The ray ends on the stopping cell: the obstacle (index n_free) or the last cell inside (n_free - 1);
    # an occupied vertex stops at k = 0.
    stop_k = np.where(hit, n_free, np.maximum(n_free - 1, 0))
    step = np.sqrt((_RAY_DIRS**2).sum(axis=1).astype(np.float64))
    ray = stop_k * step  # (N, 8) cells
    char_dim = np.min(np.stack([ray[:, a] + ray[:, b] for a, b in _OPPOSITE_PAIRS], axis=1), axis=1)

    beam = 2.0 * np.pi * np.arange(16) / 16.0
    end_c = np.clip(np.round(cols[:, None] + dispersion_range_cells * np.sin(beam)), 0, w - 1).astype(
        np.int64
    )
    end_r = np.clip(np.round(rows[:, None] + dispersion_range_cells * np.cos(beam)), 0, h - 1).astype(
        np.int64
    )
    beam_hit = occ[end_r, end_c]  # (N, 16)
    changes = int(np.count_nonzero(beam_hit[:, 1:] != beam_hit[:, :-1]))  # j = 1..15, no wrap

    arc, chord = _arc_and_chord(rows, cols)
    return {
        "distance_to_closest_obstacle": float(np.mean(_nearest_obstacle_dist(occ, rows, cols))),
        "average_visibility": float(np.mean(ray.mean(axis=1))),
        "dispersion": changes / arc if arc > 0 else math.nan,  # a rate over no length is undefined
        "characteristic_dimension": float(np.mean(char_dim)),
        "tortuosity_chord_over_arc": _ratio(chord, arc),
    }


def _barn_dispersion(occ: np.ndarray, rows: np.ndarray, cols: np.ndarray, radius_cells: float) -> np.ndarray:
    """Per cell: changes wall <-> no wall around BARN's 16 directions, wrap included; -1 on an obstacle."""
    h, w = occ.shape
    # A direction takes steps while the distance counted so far is below the radius: ceil(R / cost).
    # As in BARN's program, a step costs 2 only where a component is +2: (1, 2), (2, 1), (2, -1) and
    # (-1, 2); the other four in-between directions, with a -2, cost 1 and so reach farther.
    cost = np.where((_BARN_DISP_DIRS == 2).any(axis=1), 2, 1)
    n_steps = np.ceil(radius_cells / cost).astype(np.int64)  # (16,)
    k = np.arange(1, int(n_steps.max()) + 1, dtype=np.int64)
    r = rows[:, None, None] + _BARN_DISP_DIRS[None, :, 0, None] * k
    c = cols[:, None, None] + _BARN_DISP_DIRS[None, :, 1, None] * k
    taken = k[None, None, :] <= n_steps[None, :, None]
    inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
    # Leaving the map ends the walk with no wall, so a wall counts only before the first step outside.
    before_exit = np.cumprod(inside, axis=2).astype(bool)
    wall = (taken & before_exit & occ[np.clip(r, 0, h - 1), np.clip(c, 0, w - 1)]).any(axis=2)  # (N, 16)
    changes = np.count_nonzero(wall != np.roll(wall, 1, axis=1), axis=1)
    return np.where(occ[rows, cols], -1, changes).astype(np.float64)


def _barn(
    occ: np.ndarray, rows: np.ndarray, cols: np.ndarray, dispersion_radius_cells: float
) -> dict[str, float]:
    h, _ = occ.shape
    n_free, _hit = _free_runs(occ, rows, cols, _RAY_DIRS)
    step = np.sqrt((_RAY_DIRS**2).sum(axis=1).astype(np.float64))
    visibility = (n_free * step).mean(axis=1)  # free cells crossed, the cell itself included

    # Free run along each axis in both directions, the cell itself excluded; -1 on an obstacle cell.
    beyond = np.maximum(n_free - 1, 0) * step
    axis_len = np.stack([beyond[:, a] + beyond[:, b] for a, b in _OPPOSITE_PAIRS], axis=1)
    char_dim = np.where(occ[rows, cols], -1.0, axis_len.min(axis=1))

    dist = _nearest_obstacle_dist(occ, rows, cols)
    # Their search returns (rows - 1) / 2 on a map without any obstacle.
    dist = np.where(np.isinf(dist), (h - 1) / 2, dist)

    arc, chord = _arc_and_chord(rows, cols)
    return {
        "distance_to_closest_obstacle": float(np.mean(dist)),
        "average_visibility": float(np.mean(visibility)),
        "dispersion": float(np.mean(_barn_dispersion(occ, rows, cols, dispersion_radius_cells))),
        "characteristic_dimension": float(np.mean(char_dim)),
        "tortuosity_arc_over_chord": _ratio(arc, chord),
    }


def navigation_metrics(
    grid: OccupancyGrid | np.ndarray,
    path_xy: np.ndarray,
    definition: str = "paper",
    *,
    dispersion_range_cells: float | None = None,
) -> dict[str, float]:
    """The five navigation metrics of a path on a map.

    Parameters
    ----------
    grid
        ``OccupancyGrid`` (obstacle = not free, so unknown counts as obstacle) or a 2-D bool / integer
        array, shape (H, W), where nonzero = obstacle. For ``"barn"`` pass the C-space grid.
    path_xy : array_like, shape (N, 2)
        The path's cells as (x = column, y = row), row 0 at the top; integers (or floats holding whole
        numbers). ``"paper"``: the planned vertices, not densified. ``"barn"``: the path cells.
    definition
        ``"paper"`` or ``"barn"`` (see the module docstring and ``docs/metrics.md``).
    dispersion_range_cells
        ``"paper"``: range of the dispersion beams (default 6). ``"barn"``: radius within which a wall
        counts (default 3). In cells, positive.

    Returns
    -------
    dict of str to float
        Lengths in cells. ``"paper"``: keys ``PAPER_KEYS``, tortuosity as ``tortuosity_chord_over_arc``
        (<= 1) and dispersion in changes per cell of arc length. ``"barn"``: keys ``BARN_KEYS``,
        tortuosity as ``tortuosity_arc_over_chord`` (>= 1) and dispersion in changes per path cell.
        With a zero arc length (one vertex, or all vertices equal), the paper's dispersion and both
        tortuosities are ``nan``; BARN's tortuosity of a path back at its start is ``inf``.

    Raises
    ------
    InputError
        (a ``ValueError``) naming the bad value: unknown definition, bad grid, a path of the wrong shape,
        a vertex that is not a whole cell or lies outside the map, a non-positive range.
    """
    if definition not in DEFINITIONS:
        raise InputError(f"definition must be one of {', '.join(DEFINITIONS)}, got {definition!r}")
    if dispersion_range_cells is None:
        dispersion_range_cells = (
            PAPER_DISPERSION_RANGE_CELLS if definition == "paper" else BARN_DISPERSION_RADIUS_CELLS
        )
    elif isinstance(dispersion_range_cells, bool) or not (
        math.isfinite(dispersion_range_cells) and dispersion_range_cells > 0
    ):
        raise InputError(f"dispersion_range_cells must be a positive number, got {dispersion_range_cells!r}")
    occ = occupancy_mask(grid)
    rows, cols = _path_cells(path_xy, occ.shape)
    if definition == "paper":
        return _paper(occ, rows, cols, float(dispersion_range_cells))
    return _barn(occ, rows, cols, float(dispersion_range_cells))
