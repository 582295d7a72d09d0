"""Exact, vectorized segment-versus-grid collision checks.

A cell (row r, col c) is the closed square [c − ½, c + ½] × [r − ½, r + ½] in image coordinates
(x = column, y = row). A segment collides when it touches any blocked cell's closed square: passing
through a blocked cell's corner counts. The kernel works on points that are cell centres or, more
generally, points with half-integer coordinates, in doubled integer coordinates, so every test is exact
integer arithmetic: no epsilon, no sampling.

Method: for each segment, sweep the columns (or rows, for steep segments) its x-range touches; over one
column the segment's y-range spans at most one cell height, so at most three rows can be touched, and
their indices come from exact floor/ceil divisions. Work is proportional to the segment's length, and
all segments of a batch are handled in one set of array operations.
"""

from __future__ import annotations

import numpy as np

__all__ = ["segments_collide", "segment_collides", "segments_min", "touched_cells", "touched_cells_flat"]


def _to_doubled(points: np.ndarray) -> np.ndarray:
    """Points (N, 2) as (x, y) with integer or half-integer coordinates → doubled int64 coordinates."""
    points = np.asarray(points)
    if np.issubdtype(points.dtype, np.integer):
        return points.astype(np.int64) * 2
    doubled = points.astype(np.float64) * 2.0
    rounded = np.rint(doubled)
    if not np.allclose(doubled, rounded, atol=1e-9):
        raise ValueError("segment endpoints must have integer or half-integer coordinates")
    return rounded.astype(np.int64)


def _sweep(
    x0: np.ndarray, y0: np.ndarray, x1: np.ndarray, y1: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cells touched by shallow segments (|dx| >= |dy|, x0 <= x1), doubled coordinates.

    Returns (segment index, column, first row, last row), one entry per (segment, column) pair; the
    touched rows of that column are first..last, at most three of them.
    """
    c_lo = -((1 - x0) // 2)  # ceil((x0 - 1) / 2)
    c_hi = (x1 + 1) // 2
    counts = c_hi - c_lo + 1
    seg = np.repeat(np.arange(x0.size), counts)
    starts = np.cumsum(counts) - counts
    col = c_lo[seg] + (np.arange(seg.size) - starts[seg])
    dx = (x1 - x0)[seg]
    dy = (y1 - y0)[seg]
    sx0 = x0[seg]
    sy0 = y0[seg]
    xa = np.maximum(sx0, 2 * col - 1)
    xb = np.minimum(x1[seg], 2 * col + 1)
    point = dx == 0
    dxs = np.where(point, 1, dx)
    # y(X) = (y0·dx + (X − x0)·dy) / dx: numerators at both ends of the column's x-interval.
    na = sy0 * dxs + (xa - sx0) * dy
    nb = sy0 * dxs + (xb - sx0) * dy
    n_min = np.minimum(na, nb)
    n_max = np.maximum(na, nb)
    r_lo = -((dxs - n_min) // (2 * dxs))  # ceil((y_min − 1) / 2)
    r_hi = (n_max + dxs) // (2 * dxs)  # floor((y_max + 1) / 2)
    return seg, col, r_lo, r_hi


def touched_cells(p0: np.ndarray, p1: np.ndarray) -> list[np.ndarray]:
    """For each segment, the (row, col) cells whose closed squares it touches, as int arrays (K, 2).

    Slow reference-friendly form of the kernel; ``segments_collide`` is the fast path.
    """
    seg, rows, cols = touched_cells_flat(np.atleast_2d(p0), np.atleast_2d(p1))
    n = np.atleast_2d(p0).shape[0]
    return [np.stack([rows[seg == i], cols[seg == i]], axis=1) for i in range(n)]


def touched_cells_flat(p0: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every (segment, cell) pair a batch of segments touches, flat: (segment index, row, col) int arrays;
    the kernel behind :func:`segments_collide`, for callers that reduce a field over the touched cells."""
    a = _to_doubled(p0)
    b = _to_doubled(p1)
    ax, ay, bx, by = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
    steep = np.abs(by - ay) > np.abs(bx - ax)
    # Steep segments are swept along rows: swap the axes, then order every segment by its sweep axis.
    u0 = np.where(steep, ay, ax)
    v0 = np.where(steep, ax, ay)
    u1 = np.where(steep, by, bx)
    v1 = np.where(steep, bx, by)
    flip = u1 < u0
    u0, u1 = np.where(flip, u1, u0), np.where(flip, u0, u1)
    v0, v1 = np.where(flip, v1, v0), np.where(flip, v0, v1)
    seg, major, m_lo, m_hi = _sweep(u0, v0, u1, v1)
    span = m_hi - m_lo + 1
    segs = [seg, seg, seg]
    majors = [major, major, major]
    minors = [m_lo, m_lo + 1, m_lo + 2]
    keep = [span >= 1, span >= 2, span >= 3]
    seg_all = np.concatenate([s[k] for s, k in zip(segs, keep, strict=True)])
    major_all = np.concatenate([s[k] for s, k in zip(majors, keep, strict=True)])
    minor_all = np.concatenate([s[k] for s, k in zip(minors, keep, strict=True)])
    st = steep[seg_all]
    rows = np.where(st, major_all, minor_all)
    cols = np.where(st, minor_all, major_all)
    return seg_all, rows, cols


def segments_collide(blocked: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Whether each segment touches a blocked cell.

    Parameters
    ----------
    blocked : ndarray of bool, shape (H, W)
        True for cells a segment may not touch. Cells outside the map count as blocked.
    p0, p1 : ndarray, shape (N, 2)
        Segment endpoints as (x = column, y = row), integer or half-integer.

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    p0 = np.asarray(p0).reshape(-1, 2)
    p1 = np.asarray(p1).reshape(-1, 2)
    if p0.shape != p1.shape:
        raise ValueError(f"p0 and p1 must have the same shape, got {p0.shape} and {p1.shape}")
    n = p0.shape[0]
    if n == 0:
        return np.zeros(0, dtype=bool)
    seg, rows, cols = touched_cells_flat(p0, p1)
    h, w = blocked.shape
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    hit = np.ones(seg.size, dtype=bool)
    hit[inside] = blocked[rows[inside], cols[inside]]
    return np.bincount(seg[hit], minlength=n) > 0


def segment_collides(blocked: np.ndarray, p0: tuple[float, float], p1: tuple[float, float]) -> bool:
    """Single-segment form of :func:`segments_collide`, in plain Python: the same integer sweep, without
    the array set-up that dominates for one short segment (a query's start/goal join)."""
    x0, y0 = round(2 * p0[0]), round(2 * p0[1])
    x1, y1 = round(2 * p1[0]), round(2 * p1[1])
    h, w = blocked.shape
    if abs(y1 - y0) > abs(x1 - x0):  # steep: sweep rows
        x0, y0, x1, y1 = y0, x0, y1, x1
        n_major, n_minor = h, w

        def is_blocked(major: int, minor: int) -> bool:
            return bool(blocked[major, minor])
    else:
        n_major, n_minor = w, h

        def is_blocked(major: int, minor: int) -> bool:
            return bool(blocked[minor, major])

    if x1 < x0:
        x0, y0, x1, y1 = x1, y1, x0, y0
    dx, dy = x1 - x0, y1 - y0
    dxs = dx if dx else 1
    for col in range(-((1 - x0) // 2), (x1 + 1) // 2 + 1):
        xa = max(x0, 2 * col - 1)
        xb = min(x1, 2 * col + 1)
        na = y0 * dxs + (xa - x0) * dy
        nb = y0 * dxs + (xb - x0) * dy
        r_lo = -((dxs - min(na, nb)) // (2 * dxs))
        r_hi = (max(na, nb) + dxs) // (2 * dxs)
        for row in range(r_lo, r_hi + 1):
            if not (0 <= col < n_major and 0 <= row < n_minor) or is_blocked(col, row):
                return True
    return False


def segments_min(field: np.ndarray, p0: np.ndarray, p1: np.ndarray, *, outside: float = 0.0) -> np.ndarray:
    """The smallest value of ``field`` (H, W) over the cells each segment touches (the same exact cells
    as :func:`segments_collide`); a touched cell off the map counts as ``outside``. Float (N,)."""
    p0 = np.asarray(p0).reshape(-1, 2)
    p1 = np.asarray(p1).reshape(-1, 2)
    if p0.shape != p1.shape:
        raise ValueError(f"p0 and p1 must have the same shape, got {p0.shape} and {p1.shape}")
    n = p0.shape[0]
    out = np.full(n, np.inf)
    if n == 0:
        return out
    seg, rows, cols = touched_cells_flat(p0, p1)
    h, w = field.shape
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    values = np.full(seg.size, float(outside))
    values[inside] = field[rows[inside], cols[inside]]
    np.minimum.at(out, seg, values)
    return out
