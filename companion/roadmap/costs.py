"""The length-versus-clearance trade-off of a roadmap query (``--clearance-weight W``).

A roadmap path P (a chain of vertices) has a length L(P) (cells) and a minimum clearance μ(P): the smallest
clearance c(e) of its edges, where an edge's clearance is the smallest distance-transform value (cells, from a
free cell's centre to the nearest cell that is not free, centre to centre) over the cells its segment touches
(the exact supercover of :mod:`companion.roadmap.collision`). A query with weight W ≥ 0 returns the path that
minimises

    J_W(P) = L(P) · (1 + W · f(μ(P))),    f(c) = 1 / c   (c in cells; every free cell has c ≥ 1)

so W = 0 is the shortest path on the roadmap, and a larger W pays more length for a wider bottleneck:
with W = 1 a door of clearance 2 costs a factor 1.5 and one of clearance 4 a factor 1.25, so a route through
the wider door wins when it is less than 20 % longer.

Why the cost takes the bottleneck rather than a sum over edges: a weighted sum Σ length(e) · (1 + W f(c(e)))
is not monotone in W (a path that runs at clearance 1.5 all along loses, as W grows, to one with a single
clearance-1 step and wide space elsewhere). With the bottleneck form, **a larger W never gives a path with a
smaller minimum clearance** (``docs/safe_flight.md`` has the proof; in short: for W' < W, optimal paths A at
W' and B at W with μ(B) < μ(A) would need g_{W'}(μA)/g_{W'}(μB) ≤ g_W(μA)/g_W(μB) for g_W(c) = 1 + W f(c),
but (1 + W a)/(1 + W b) strictly decreases in W when a < b).

Coordinates: vertices are cells (row, col); clearances and lengths in cells.
"""

from __future__ import annotations

import math

import numpy as np

from companion.errors import InputError
from companion.roadmap.collision import segments_min, touched_cells_flat
from companion.roadmap.simplify import clearance_field_px

__all__ = ["check_clearance_weight", "clearance_penalty", "path_cost", "edge_clearance_px"]


def check_clearance_weight(weight: float, what: str = "clearance weight") -> float:
    """``weight`` as a float if it is finite and ≥ 0; InputError naming ``what`` and the value otherwise."""
    try:
        w = float(weight)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number, got {weight!r}") from None
    if not (math.isfinite(w) and w >= 0.0):
        raise InputError(f"{what} must be finite and >= 0, got {weight!r}")
    return w


def clearance_penalty(clearance_px: float) -> float:
    """f(c) = 1 / c: positive and strictly decreasing for c > 0; 0 for an empty path (c = inf)."""
    if clearance_px <= 0.0:
        return math.inf
    return 1.0 / clearance_px


def path_cost(length_px: float, min_clearance_px: float, weight: float) -> float:
    """J_W = L · (1 + W · f(μ)) (module docstring)."""
    if weight == 0.0 or length_px == 0.0:
        return length_px
    return length_px * (1.0 + weight * clearance_penalty(min_clearance_px))


def edge_clearance_px(free: np.ndarray, vertices_rc: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The clearance c(e) of every roadmap edge, float (E,) cells.

    Parameters
    ----------
    free : bool (H, W)
        The grid the roadmap was built on (for a disc, its configuration space).
    vertices_rc : int (V, 2) cells (row, col)
    edges : int (E, 2) vertex indices

    Returns
    -------
    ndarray of float, shape (E,)
        The least distance-transform value over the cells each edge's segment touches (0 where an edge
        touches a cell that is not free, or leaves the map): ``segments_min`` over
        :func:`~companion.roadmap.simplify.clearance_field_px`, to the last bit.

    Notes
    -----
    The distance transform is needed only on the cells the edges touch, so it is evaluated there alone:
    the nearest non-free cell of a free cell always has a free 4-neighbour (a step from it toward the free
    cell gets closer), so a KD-tree of those boundary cells gives the same distances, a tenth of the cost
    of a whole-map transform at 1024².
    """
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if len(edges) == 0:
        return np.zeros(0)
    free = np.asarray(free, dtype=bool)
    xy = np.asarray(vertices_rc, dtype=np.int64)[:, ::-1]
    p0, p1 = xy[edges[:, 0]], xy[edges[:, 1]]
    blocked = ~free
    if not blocked.any():  # no obstacle at all: the transform's own convention
        return segments_min(clearance_field_px(free), p0, p1, outside=0.0)
    enclosed = blocked.copy()  # non-free cells whose on-map 4-neighbours are all non-free
    enclosed[1:, :] &= blocked[:-1, :]
    enclosed[:-1, :] &= blocked[1:, :]
    enclosed[:, 1:] &= blocked[:, :-1]
    enclosed[:, :-1] &= blocked[:, 1:]
    boundary = blocked & ~enclosed  # non-free cells with a free 4-neighbour
    seg, rows, cols = touched_cells_flat(p0, p1)
    h, w = free.shape
    values = np.zeros(seg.size)
    on = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    on[on] = free[rows[on], cols[on]]
    cells, inverse = np.unique(rows[on] * w + cols[on], return_inverse=True)
    from scipy.spatial import cKDTree  # imported here: a quarter second that most runs never pay

    dist, _ = cKDTree(np.argwhere(boundary)).query(np.stack([cells // w, cells % w], axis=1))
    values[on] = dist[inverse.reshape(-1)]
    out = np.full(len(edges), np.inf)
    np.minimum.at(out, seg, values)
    return out
