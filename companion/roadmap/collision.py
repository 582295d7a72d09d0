"""Exact segment-versus-grid collision checks, compiled (numba).

A cell (row r, col c) is the closed square [c − ½, c + ½] × [r − ½, r + ½] in image coordinates
(x = column, y = row). A segment collides when it touches any blocked cell's closed square: passing
through a blocked cell's corner counts. The kernel works on points that are cell centres or, more
generally, points with half-integer coordinates, in doubled integer coordinates, so every test is exact
integer arithmetic: no epsilon, no sampling.

Method: for each segment, sweep the columns (or rows, for steep segments) its x-range touches; over one
column the segment's y-range spans at most one cell height, so at most three rows can be touched, and
their indices come from exact floor/ceil divisions. Work is proportional to the segment's length (a
collision check stops at the first blocked cell); one compiled walk (:func:`_walk`) serves every
function here. :func:`segments_collide` on many segments first reads a summed-area table of the blocked
cells over the box that holds a segment's cells, and checks only the segments whose box holds one: a
short one between cell centres by the cells tabled for its offset (translation does not change them),
a longer one by the walk.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numba
import numpy as np

__all__ = [
    "cell_segments_collide",
    "first_free_segment",
    "doubled_segments_blocked",
    "segment_tables",
    "segments_collide",
    "segments_min",
    "touched_cells",
    "touched_cells_flat",
]

# doubled_segments_blocked reads the cells of a segment between cell centres at most this many rows and
# columns apart from a table (the cells are the same at every translation), instead of walking them.
_SHORT_SPAN = 8
# segments_collide builds a summed-area table of the blocked cells when it checks at least one segment per
# this many cells (at 1024²: the table 0.44 ms, a walk ~80 ns a segment, so it pays from ~1 per 200 cells).
_SEGMENTS_FOR_BOXES = 128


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


def _endpoints(p0: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both endpoint arrays as doubled int64 (N, 2), checked to match."""
    p0 = np.asarray(p0).reshape(-1, 2)
    p1 = np.asarray(p1).reshape(-1, 2)
    if p0.shape != p1.shape:
        raise ValueError(f"p0 and p1 must have the same shape, got {p0.shape} and {p1.shape}")
    return _to_doubled(p0), _to_doubled(p1)


@numba.njit(cache=True, nogil=True)
def _walk(x0, y0, x1, y1, rows, cols):  # type: ignore[no-untyped-def]
    """The cells (row, col) one segment touches, doubled coordinates, written to ``rows``, ``cols`` (room
    for ``_room``); returns how many."""
    steep = abs(y1 - y0) > abs(x1 - x0)
    if steep:  # swept along rows: swap the axes
        x0, y0, x1, y1 = y0, x0, y1, x1
    if x1 < x0:
        x0, y0, x1, y1 = x1, y1, x0, y0
    dx, dy = x1 - x0, y1 - y0
    dxs = dx if dx != 0 else 1
    m = 0
    for major in range(-((1 - x0) // 2), (x1 + 1) // 2 + 1):  # ceil((x0 - 1) / 2) .. floor((x1 + 1) / 2)
        xa = max(x0, 2 * major - 1)
        xb = min(x1, 2 * major + 1)
        # y(X) = (y0·dx + (X − x0)·dy) / dx: numerators at both ends of the column's x-interval.
        na = y0 * dxs + (xa - x0) * dy
        nb = y0 * dxs + (xb - x0) * dy
        lo = -((dxs - min(na, nb)) // (2 * dxs))  # ceil((y_min − 1) / 2)
        hi = (max(na, nb) + dxs) // (2 * dxs)  # floor((y_max + 1) / 2)
        for minor in range(lo, hi + 1):
            if steep:
                rows[m], cols[m] = major, minor
            else:
                rows[m], cols[m] = minor, major
            m += 1
    return m


@numba.njit(cache=True, nogil=True)
def _room_for(longest):  # type: ignore[no-untyped-def]
    """Cells one walk can write at most for segments whose longer side spans at most ``longest`` in
    doubled coordinates: 3 per column or row."""
    return 3 * (longest // 2 + 3)


@numba.njit(cache=True, nogil=True)
def _room(a, b):  # type: ignore[no-untyped-def]
    """:func:`_room_for` the longest of the segments (doubled a, b (N, 2))."""
    longest = 0
    for i in range(a.shape[0]):
        longest = max(longest, abs(b[i, 0] - a[i, 0]), abs(b[i, 1] - a[i, 1]))
    return _room_for(longest)


@numba.njit(cache=True, nogil=True)
def doubled_segments_blocked(blocked, tables, a, b):  # type: ignore[no-untyped-def]
    """Whether each segment (doubled endpoints ``a``, ``b`` int64 (N, 2), x then y) touches a blocked cell
    or leaves the map, for compiled callers; ``tables``: :func:`segment_tables` of ``blocked``. (One loop
    for all: a compiled helper per segment costs more than the check, for the arrays it is handed.)"""
    h, w = blocked.shape
    n = a.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    boxes, start, walk_rows, walk_cols = tables
    room = _room(a, b)
    rows = np.empty(room, dtype=np.int64)
    cols = np.empty(room, dtype=np.int64)
    for i in range(n):
        x0, y0, x1, y1 = a[i, 0], a[i, 1], b[i, 0], b[i, 1]
        if boxes.shape[0]:
            # The walk's cells lie in the box of columns ceil((x_min - 1) / 2) .. floor((x_max + 1) / 2)
            # and the rows alike (doubled coordinates); inside the map and free of blocked cells: clear.
            c_lo, c_hi = -((1 - min(x0, x1)) // 2), (max(x0, x1) + 1) // 2
            r_lo, r_hi = -((1 - min(y0, y1)) // 2), (max(y0, y1) + 1) // 2
            if r_lo >= 0 and c_lo >= 0 and r_hi < h and c_hi < w:
                inside = (
                    boxes[r_hi + 1, c_hi + 1]
                    - boxes[r_lo, c_hi + 1]
                    - boxes[r_hi + 1, c_lo]
                    + boxes[r_lo, c_lo]
                )
                if inside == 0:
                    continue
        dr, dc = (y1 - y0) // 2, (x1 - x0) // 2
        if (x0 | y0 | x1 | y1) & 1 == 0 and abs(dr) <= _SHORT_SPAN and abs(dc) <= _SHORT_SPAN:
            # centre to centre, short: its cells from the table
            r0, c0 = y0 // 2, x0 // 2
            t = (dr + _SHORT_SPAN) * (2 * _SHORT_SPAN + 1) + dc + _SHORT_SPAN
            for u in range(start[t], start[t + 1]):
                r, c = r0 + walk_rows[u], c0 + walk_cols[u]
                if r < 0 or r >= h or c < 0 or c >= w or blocked[r, c]:
                    out[i] = True
                    break
            continue
        m = _walk(x0, y0, x1, y1, rows, cols)
        for j in range(m):
            r, c = rows[j], cols[j]
            if r < 0 or r >= h or c < 0 or c >= w or blocked[r, c]:
                out[i] = True
                break
    return out


@numba.njit(cache=True, nogil=True)
def _minimum(field, a, b, outside):  # type: ignore[no-untyped-def]
    h, w = field.shape
    n = a.shape[0]
    out = np.full(n, np.inf)
    room = _room(a, b)
    rows = np.empty(room, dtype=np.int64)
    cols = np.empty(room, dtype=np.int64)
    for i in range(n):
        m = _walk(a[i, 0], a[i, 1], b[i, 0], b[i, 1], rows, cols)
        best = np.inf
        for j in range(m):
            r, c = rows[j], cols[j]
            value = outside if r < 0 or r >= h or c < 0 or c >= w else np.float64(field[r, c])
            best = min(best, value)
        out[i] = best
    return out


@numba.njit(cache=True, nogil=True)
def _flat(a, b):  # type: ignore[no-untyped-def]
    n = a.shape[0]
    room = _room(a, b)
    rows = np.empty(room, dtype=np.int64)
    cols = np.empty(room, dtype=np.int64)
    total = 0
    for i in range(n):
        total += _walk(a[i, 0], a[i, 1], b[i, 0], b[i, 1], rows, cols)
    seg = np.empty(total, dtype=np.int64)
    out_r = np.empty(total, dtype=np.int64)
    out_c = np.empty(total, dtype=np.int64)
    at = 0
    for i in range(n):
        m = _walk(a[i, 0], a[i, 1], b[i, 0], b[i, 1], rows, cols)
        seg[at : at + m] = i
        out_r[at : at + m] = rows[:m]
        out_c[at : at + m] = cols[:m]
        at += m
    return seg, out_r, out_c


def touched_cells(p0: np.ndarray, p1: np.ndarray) -> list[np.ndarray]:
    """For each segment, the (row, col) cells whose closed squares it touches, as int arrays (K, 2)."""
    seg, rows, cols = touched_cells_flat(np.atleast_2d(p0), np.atleast_2d(p1))
    n = np.atleast_2d(p0).shape[0]
    bounds = np.searchsorted(seg, np.arange(n + 1))  # by segment, in order
    cells = np.stack([rows, cols], axis=1)
    return [cells[bounds[i] : bounds[i + 1]] for i in range(n)]


def touched_cells_flat(p0: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every (segment, cell) pair a batch of segments touches, flat and by segment: (segment index, row,
    col) int64 arrays, for callers that reduce a field over the touched cells."""
    a, b = _endpoints(p0, p1)
    return _flat(a, b)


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
    a, b = _endpoints(p0, p1)
    blocked = np.ascontiguousarray(blocked, dtype=bool)
    return doubled_segments_blocked(blocked, segment_tables(blocked, a.shape[0]), a, b)


def cell_segments_collide(
    blocked: np.ndarray, cells_rc: np.ndarray, a: np.ndarray, b: np.ndarray
) -> np.ndarray:
    """:func:`segments_collide` of the segments between the centres of cells ``cells_rc`` int (V, 2) (row,
    col) ``a[i]`` and ``b[i]`` (int indices (N,)): bool (N,). The doubled endpoints come from one compiled
    pass instead of numpy's gathers of (x, y) rows and :func:`_endpoints`' checks (a 1024² skeleton's
    92,435 k-NN edges: 1.4 against 10.2 ms; 184,137 on the warehouse stand-in: 2.9 against 8.1)."""
    blocked = np.ascontiguousarray(blocked, dtype=bool)
    cells = np.ascontiguousarray(cells_rc, dtype=np.int64).reshape(-1, 2)
    p0, p1 = _doubled_cell_ends(cells, np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64))
    return doubled_segments_blocked(blocked, segment_tables(blocked, p0.shape[0]), p0, p1)


@numba.njit(cache=True, nogil=True)
def _doubled_cell_ends(cells, a, b):  # type: ignore[no-untyped-def]
    """The doubled (x, y) endpoints int64 (N, 2) of the segments from cell ``a[i]`` to cell ``b[i]``."""
    p0 = np.empty((a.size, 2), dtype=np.int64)
    p1 = np.empty((a.size, 2), dtype=np.int64)
    for i in range(a.size):
        p0[i, 0], p0[i, 1] = 2 * cells[a[i], 1], 2 * cells[a[i], 0]
        p1[i, 0], p1[i, 1] = 2 * cells[b[i], 1], 2 * cells[b[i], 0]
    return p0, p1


def segment_tables(
    blocked: np.ndarray, n_segments: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What :func:`doubled_segments_blocked` reads besides ``blocked`` bool (H, W, contiguous): the
    blocked cells' summed-area table int32 (H + 1, W + 1) where ``n_segments`` segments make it pay, else
    an empty one (with many segments, a roadmap's k-NN edges, it clears in O(1) every segment whose cells'
    box holds no blocked cell: all but 0.3–0.6 % of a skeleton's edges); and the cells of every short
    segment between cell centres (up to ``_SHORT_SPAN`` rows and columns), read instead of walked."""
    if blocked.size and n_segments * _SEGMENTS_FOR_BOXES >= blocked.size:
        boxes = cv2.integral(blocked.view(np.uint8), sdepth=cv2.CV_32S)
    else:
        boxes = np.zeros((0, 0), dtype=np.int32)
    return (boxes, *_short_walk_table())


@lru_cache(maxsize=1)
def _short_walk_table() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cells (row, col offsets) each segment from a cell centre to another at most ``_SHORT_SPAN`` rows
    and columns away touches, by offset ((dr + span) · (2 span + 1) + dc + span): CSR (start, rows,
    cols), int64. Exact in integers: a cell's closed square [c − ½, c + ½] × [r − ½, r + ½] is touched
    when it meets the segment's box and its corners do not all lie strictly on one side of the segment's
    line (in numpy, not compiled: the table is made once per process, and a kernel would cost a second
    of compilation)."""
    span = _SHORT_SPAN
    side = 2 * span + 1
    d = np.arange(-span, span + 1)
    dr, dc = (x.reshape(-1, 1) for x in np.meshgrid(d, d, indexing="ij"))  # the offsets, (side², 1)
    r, c = (x.reshape(1, -1) for x in np.meshgrid(d, d, indexing="ij"))  # the candidate cells, (1, side²)
    box = (
        (2 * r - 1 <= 2 * np.maximum(dr, 0))
        & (2 * r + 1 >= 2 * np.minimum(dr, 0))
        & (2 * c - 1 <= 2 * np.maximum(dc, 0))
        & (2 * c + 1 >= 2 * np.minimum(dc, 0))
    )
    # Twice the cross product of the segment (dc, dr) with each corner (2c ± 1, 2r ± 1) / 2.
    cross = np.stack([dc * (2 * r + sy) - dr * (2 * c + sx) for sx in (-1, 1) for sy in (-1, 1)], axis=0)
    touched = box & (cross.min(axis=0) <= 0) & (cross.max(axis=0) >= 0)
    offset, cell = np.nonzero(touched)  # by offset, in the candidates' order
    start = np.searchsorted(offset, np.arange(side * side + 1))
    return start.astype(np.int64), r[0, cell].astype(np.int64), c[0, cell].astype(np.int64)


def first_free_segment(blocked: np.ndarray, start_xy: tuple[int, int], ends_xy: np.ndarray) -> int:
    """The index of the first of the segments from one cell centre ``start_xy`` (x = column, y = row) to the
    cell centres ``ends_xy`` int (N, 2) that touches no blocked cell (as :func:`segments_collide`), -1 if
    every one does: the query's join to the nearest visible vertex, in one compiled call that stops at the
    first free segment."""
    ends = np.asarray(ends_xy)
    if not np.issubdtype(ends.dtype, np.integer):
        raise ValueError("first_free_segment takes integer cell centres")
    ends = np.ascontiguousarray(ends, dtype=np.int64).reshape(-1, 2)
    return int(_first_free(np.asarray(blocked, dtype=bool), int(start_xy[0]), int(start_xy[1]), ends))


@numba.njit(cache=True, nogil=True)
def _first_free(blocked, x, y, ends):  # type: ignore[no-untyped-def]
    h, w = blocked.shape
    longest = 0
    for i in range(ends.shape[0]):
        longest = max(longest, abs(ends[i, 0] - x), abs(ends[i, 1] - y))
    room = _room_for(2 * longest)  # doubled coordinates
    rows = np.empty(room, dtype=np.int64)
    cols = np.empty(room, dtype=np.int64)
    for i in range(ends.shape[0]):
        m = _walk(2 * x, 2 * y, 2 * ends[i, 0], 2 * ends[i, 1], rows, cols)
        hit = False
        for j in range(m):
            r, c = rows[j], cols[j]
            if r < 0 or r >= h or c < 0 or c >= w or blocked[r, c]:
                hit = True
                break
        if not hit:
            return i
    return -1


def segments_min(field: np.ndarray, p0: np.ndarray, p1: np.ndarray, *, outside: float = 0.0) -> np.ndarray:
    """The smallest value of ``field`` (H, W) over the cells each segment touches (the same exact cells
    as :func:`segments_collide`); a touched cell off the map counts as ``outside``. Float (N,)."""
    a, b = _endpoints(p0, p1)
    return _minimum(np.asarray(field), a, b, float(outside))
