"""A planned path as the fewest waypoints that keep it safe: collision-free legs with the path's clearance.

A skeleton path has a vertex every cell or two; a mission wants a waypoint only where the path turns. The
waypoints are a subsequence of the path's vertices (first and last kept) such that every leg between two
consecutive waypoints i < j

* touches no cell that is not free (the exact supercover test of :mod:`companion.roadmap.collision`), and
* keeps the clearance of the stretch of path it replaces: the smallest clearance of the cells the leg
  touches is at least the smallest clearance of the cells the original legs i → i+1 → … → j touch.

Clearance is the distance (cells) from a cell's centre to the nearest cell that is not free, so the check
never lets a shortcut run closer to a wall than the path it replaces did. Among all subsequences that pass,
:func:`simplify_path` returns one with the fewest waypoints (a breadth-first search over the vertices;
each vertex's candidate legs are checked as one vectorised batch).
"""

from __future__ import annotations

import numpy as np

from companion.roadmap.collision import segments_min

__all__ = ["simplify_path", "clearance_field_px", "edge_clearance_field_px", "path_clearance_px"]


def clearance_field_px(free: np.ndarray) -> np.ndarray:
    """Float (H, W): distance (cells) from each free cell's centre to the nearest non-free cell's centre;
    0 on cells that are not free. Cells beyond the map's edge do not count as obstacles."""
    from scipy import ndimage  # imported on first use: most runs never need scipy

    return np.asarray(ndimage.distance_transform_edt(np.asarray(free, dtype=bool)), dtype=float)


def edge_clearance_field_px(free: np.ndarray) -> np.ndarray:
    """:func:`clearance_field_px` with the cells beyond the map's edge counted as obstacles too (what a
    vehicle flying near the edge of its map must keep), float (H, W)."""
    padded = np.pad(np.asarray(free, dtype=bool), 1, constant_values=False)
    return clearance_field_px(padded)[1:-1, 1:-1]


def path_clearance_px(clearance: np.ndarray, path_rc: np.ndarray) -> np.ndarray:
    """Per leg of ``path_rc`` (N, 2) cells (row, col): the least clearance of the cells it touches, (N-1,)."""
    p = np.asarray(path_rc, dtype=float).reshape(-1, 2)
    if len(p) < 2:
        return np.zeros(0)
    xy = p[:, ::-1]
    return segments_min(clearance, xy[:-1], xy[1:])


def simplify_path(
    free: np.ndarray, path_rc: np.ndarray, *, clearance: np.ndarray | None = None
) -> np.ndarray:
    """The fewest-waypoint form of ``path_rc`` (module docstring).

    Parameters
    ----------
    free : bool (H, W)
    path_rc : (N, 2) cells (row, col), integer-valued (cell centres)
    clearance : float (H, W), optional
        :func:`clearance_field_px` of ``free``, when the caller keeps one.

    Returns
    -------
    ndarray, float (M, 2), M ≤ N
        The kept vertices, first and last included.
    """
    path = np.asarray(path_rc, dtype=float).reshape(-1, 2)
    if len(path) <= 2:
        return path.copy()
    clear = clearance_field_px(free) if clearance is None else clearance
    leg = path_clearance_px(clear, path)
    n = len(path)
    xy = path[:, ::-1]
    # need[i, j] for j > i: the original stretch i..j's clearance, a running minimum of the legs.
    hops = np.full(n, n + 1, dtype=np.int64)
    parent = np.full(n, -1, dtype=np.int64)
    hops[0] = 0
    frontier = [0]
    while frontier and hops[n - 1] > n:
        nxt: list[int] = []
        for i in frontier:
            js = np.arange(i + 1, n)
            js = js[hops[js] > hops[i] + 1]
            if js.size == 0:
                continue
            need = np.minimum.accumulate(leg[i:])[js - i - 1]
            got = segments_min(clear, np.repeat(xy[i : i + 1], js.size, axis=0), xy[js])
            ok = js[got >= need - 1e-9]
            ok = ok[hops[ok] > hops[i] + 1]
            hops[ok] = hops[i] + 1
            parent[ok] = i
            nxt.extend(ok.tolist())
        frontier = sorted(set(nxt))
    keep = [n - 1]
    while keep[-1] != 0:
        keep.append(int(parent[keep[-1]]))
    return path[keep[::-1]]
