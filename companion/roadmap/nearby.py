"""The nearest roadmap vertices to a query cell, compiled (numba): the query's join on large roadmaps.

A :class:`VertexBuckets` index sorts the vertices into square buckets of ``BUCKET_CELLS`` cells (built once
per roadmap, O(V)); :meth:`VertexBuckets.nearest` visits the buckets in rings around the query cell and
stops once no unvisited bucket can hold a nearer vertex, so a query touches a few buckets, not the
roadmap. Distances are exact (squared, integer); among equally near vertices the smaller index comes
first. scipy's KD-tree answers the same question in ~22 µs per call from Python, which is most of a
roadmap query's time; this call takes a few microseconds.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["BUCKET_CELLS", "VertexBuckets"]

BUCKET_CELLS = 16


class VertexBuckets:
    """Vertices int (V, 2) (row, col) binned in buckets of ``BUCKET_CELLS`` × ``BUCKET_CELLS`` cells."""

    def __init__(self, vertices_rc: np.ndarray) -> None:
        v = np.ascontiguousarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
        if v.shape[0] == 0:
            raise ValueError("no vertices to index")
        self.origin = v.min(axis=0)
        span = v.max(axis=0) - self.origin
        self.shape = (int(span[0]) // BUCKET_CELLS + 1, int(span[1]) // BUCKET_CELLS + 1)
        b = ((v - self.origin) // BUCKET_CELLS) @ np.array([self.shape[1], 1])
        self.order = np.argsort(b, kind="stable").astype(np.int64)  # vertex indices by bucket
        self.start = np.searchsorted(b[self.order], np.arange(self.shape[0] * self.shape[1] + 1))
        self.rows = np.ascontiguousarray(v[self.order, 0] - self.origin[0])  # relative to the origin
        self.cols = np.ascontiguousarray(v[self.order, 1] - self.origin[1])

    def nearest(self, cell: tuple[int, int], k: int) -> np.ndarray:
        """The indices int64 of the ``k`` vertices nearest to ``cell`` (row, col), nearest first (ties: the
        smaller index first); all of them if there are fewer."""
        return _nearest(
            self.rows,
            self.cols,
            self.order,
            self.start,
            self.shape[0],
            self.shape[1],
            int(cell[0]) - int(self.origin[0]),
            int(cell[1]) - int(self.origin[1]),
            int(k),
            BUCKET_CELLS,
        )


@numba.njit(cache=True, nogil=True)
def _before(d_a, i_a, d_b, i_b):  # type: ignore[no-untyped-def]
    return d_a < d_b or (d_a == d_b and i_a < i_b)


@numba.njit(cache=True, nogil=True)
def _visit(b, rows, cols, order, start, r, c, k, best_d, best_i, found):  # type: ignore[no-untyped-def]
    """Offer bucket ``b``'s vertices to the sorted best-k lists; returns how many the lists hold."""
    for t in range(start[b], start[b + 1]):
        dr, dc = rows[t] - r, cols[t] - c
        d, i = dr * dr + dc * dc, order[t]
        if found == k and not _before(d, i, best_d[k - 1], best_i[k - 1]):
            continue
        j = found if found < k else k - 1
        while j > 0 and _before(d, i, best_d[j - 1], best_i[j - 1]):
            best_d[j], best_i[j] = best_d[j - 1], best_i[j - 1]
            j -= 1
        best_d[j], best_i[j] = d, i
        if found < k:
            found += 1
    return found


@numba.njit(cache=True, nogil=True)
def _nearest(rows, cols, order, start, n_br, n_bc, r, c, k, side):  # type: ignore[no-untyped-def]
    """Ring-by-ring bucket search; ``r``, ``c`` relative to the index's origin (may lie outside it)."""
    k = min(k, rows.size)
    best_d = np.empty(k, dtype=np.int64)
    best_i = np.empty(k, dtype=np.int64)
    found = 0
    br0 = min(max(r // side, 0), n_br - 1)  # the nearest bucket to the query (clamped into the index)
    bc0 = min(max(c // side, 0), n_bc - 1)
    ring = 0
    while True:
        for br in range(max(br0 - ring, 0), min(br0 + ring, n_br - 1) + 1):
            if br == br0 - ring or br == br0 + ring:  # a whole row of the ring
                for bc in range(max(bc0 - ring, 0), min(bc0 + ring, n_bc - 1) + 1):
                    found = _visit(br * n_bc + bc, rows, cols, order, start, r, c, k, best_d, best_i, found)
            else:  # its two ends
                if bc0 - ring >= 0:
                    b = br * n_bc + bc0 - ring
                    found = _visit(b, rows, cols, order, start, r, c, k, best_d, best_i, found)
                if bc0 + ring < n_bc and ring > 0:
                    b = br * n_bc + bc0 + ring
                    found = _visit(b, rows, cols, order, start, r, c, k, best_d, best_i, found)
        up, down = br0 - ring > 0, br0 + ring < n_br - 1
        left, right = bc0 - ring > 0, bc0 + ring < n_bc - 1
        if not (up or down or left or right):
            break  # every bucket seen
        if found == k:
            # Every unseen bucket lies beyond the seen square: no nearer than the gap to its nearest side.
            gap = np.iinfo(np.int64).max
            if up:
                gap = min(gap, r - (br0 - ring) * side + 1)
            if down:
                gap = min(gap, (br0 + ring + 1) * side - r)
            if left:
                gap = min(gap, c - (bc0 - ring) * side + 1)
            if right:
                gap = min(gap, (bc0 + ring + 1) * side - c)
            if gap > 0 and gap * gap > best_d[k - 1]:
                break
        ring += 1
    return best_i[:found]
