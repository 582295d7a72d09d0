"""Nearest roadmap vertices, compiled (numba): the query join on large roadmaps, the roadmap's k-NN graph.

A :class:`VertexBuckets` index sorts the vertices into square buckets of ``BUCKET_CELLS`` cells (built once
per roadmap, O(V)); :meth:`VertexBuckets.nearest` visits the buckets in rings around the query cell and
stops once no unvisited bucket can hold a nearer vertex, so a query touches a few buckets, not the
roadmap. scipy's KD-tree answers the same question in ~22 µs per call from Python, which is most of a
roadmap query's time; this call takes a few microseconds.

:func:`nearest_others` gives every vertex its k nearest other vertices (the roadmap's k-NN graph,
:func:`knn_pairs`, and repair's candidate bridges): first by visiting the cells of a small disc around
each vertex, nearest first, in an index image of the vertices' box, which settles a skeleton's cells
(the few it leaves: square rings of cells farther out); the vertices whose nearest lie farther (sparse
samples) through buckets sized to the density.

Distances are exact (squared, integer); among equally near vertices the smaller index comes first, in
every function here (scipy's KD-tree leaves the order of ties unspecified).
"""

from __future__ import annotations

from functools import lru_cache

import numba
import numpy as np

from companion.maps.arrays import unique_sorted

__all__ = ["BUCKET_CELLS", "VertexBuckets", "nearest_others", "knn_pairs"]

BUCKET_CELLS = 16
# nearest_others visits the cells nearer than this radius + 1 around each vertex in an index image (when
# the image has at most this many cells a vertex), else it searches buckets.
_IMAGE_MAX_RING = 9
_IMAGE_MAX_CELLS_PER_VERTEX = 1024
# The image is used when the disc settles at least this share of a probe of the vertices, every
# _IMAGE_PROBE_STEP-th, or fewer: about _IMAGE_PROBE_MAX (a failed probe's scans are wasted); the few that
# remain then scan on until settled.
_IMAGE_MIN_SETTLED = 15 / 16
_IMAGE_PROBE_STEP = 16
_IMAGE_PROBE_MAX = 2048
# The rows of some vertices only use the index image when its box has at most this many cells a row (on
# a large map a few rows cost less in buckets than an image of the whole box).
_IMAGE_CELLS_PER_ROW = 256
# The vertices the disc leaves scan square rings of cells outward when there are at most this many, else
# they search buckets (a far vertex's rings visit thousands of empty cells).
_RINGS_MAX_VERTICES = 256


@lru_cache(maxsize=4)
def _disc_offsets(max_ring: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row, col offsets, squared lengths) int64 of the cells nearer than ``max_ring + 1`` to a cell
    (the disc that a chessboard radius of ``max_ring`` holds whole), by squared length."""
    span = np.arange(-max_ring, max_ring + 1)
    dr, dc = (a.reshape(-1) for a in np.meshgrid(span, span, indexing="ij"))
    d2 = dr * dr + dc * dc
    keep = d2 < (max_ring + 1) ** 2
    order = np.argsort(d2[keep], kind="stable")
    dr, dc, d2 = (np.ascontiguousarray(x[keep][order], dtype=np.int64) for x in (dr, dc, d2))
    return dr, dc, d2


class VertexBuckets:
    """Vertices int (V, 2) (row, col) binned in buckets of ``side_cells`` × ``side_cells`` cells."""

    def __init__(self, vertices_rc: np.ndarray, side_cells: int = BUCKET_CELLS) -> None:
        v = np.ascontiguousarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
        if v.shape[0] == 0:
            raise ValueError("no vertices to index")
        if side_cells < 1:
            raise ValueError(f"side_cells must be >= 1, got {side_cells}")
        self.side_cells = int(side_cells)
        rows, cols, r0, c0, n_r, n_c = _relative_cells(v)
        self.origin = np.array([r0, c0])
        self.shape = ((n_r - 1) // self.side_cells + 1, (n_c - 1) // self.side_cells + 1)
        # vertex indices by bucket (by index within one), and where each bucket's start
        self.order, self.start = _by_bucket(rows, cols, self.side_cells, self.shape[0], self.shape[1])
        self.rows = rows[self.order]  # relative to the origin
        self.cols = cols[self.order]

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
            self.side_cells,
        )

    def nearest_others(self, k: int) -> np.ndarray:
        """int64 (V, min(k, V - 1)): each vertex's ``k`` nearest other vertices, nearest first (ties: the
        smaller index first)."""
        n = self.rows.size
        out = np.empty((n, max(min(int(k), n - 1), 0)), dtype=np.int64)
        self.fill(np.arange(n), out)
        return out

    def fill(self, which: np.ndarray, out: np.ndarray) -> None:
        """Rows ``which`` of ``out`` (V, k): those vertices' k nearest others."""
        position = np.empty_like(self.order)
        position[self.order] = np.arange(self.order.size)
        t = position[which]
        _some_nearest(
            self.rows, self.cols, self.order, self.start, self.shape[0], self.shape[1], self.side_cells,
            which, self.rows[t], self.cols[t], out,
        )  # fmt: skip


def nearest_others(vertices_rc: np.ndarray, k: int, which: np.ndarray | None = None) -> np.ndarray:
    """int64 (V, min(k, V - 1)): the ``k`` nearest other vertices of each vertex int (V, 2) (row, col),
    nearest first; among equally near ones the smaller index first (a duplicate of a vertex is its
    nearest other vertex). ``which`` int (M,): only those vertices' rows, (M, min(k, V - 1))."""
    v = np.ascontiguousarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    n = v.shape[0]
    k = max(min(int(k), n - 1), 0)
    targets = np.arange(n) if which is None else np.asarray(which, dtype=np.int64).reshape(-1)
    if k == 0 or targets.size == 0:
        return np.zeros((targets.size, k), dtype=np.int64)
    rows, cols, _, _, n_r, n_c = _relative_cells(v)
    out = np.empty((n, k), dtype=np.int64)
    image = n_r * n_c <= _IMAGE_MAX_CELLS_PER_VERTEX * n
    if which is not None:  # some vertices' rows (repair's few): an image of the box where they pay for it
        image = image and n_r * n_c <= _IMAGE_CELLS_PER_ROW * targets.size
    if image:
        head, after = _index_image(rows, cols, n_r, n_c)
        disc = _disc_offsets(_IMAGE_MAX_RING)
        if which is None:  # every vertex: a probe first tells whether they lie close enough together
            step = max(_IMAGE_PROBE_STEP, n // _IMAGE_PROBE_MAX)
            probe = targets[::step]
            settled = _scan_disc(head, after, rows, cols, n_c, *disc, probe, out)
            close = settled.mean() >= _IMAGE_MIN_SETTLED
            rest, todo = probe[settled == 0], targets[np.arange(targets.size) % step != 0]
        else:  # whatever their spread: the rings and buckets below take the far ones
            close, rest, todo = True, targets[:0], targets
        if close:
            done = _scan_disc(head, after, rows, cols, n_c, *disc, todo, out)
            rest = np.concatenate([rest, todo[done == 0]])  # the few far ones
            if rest.size > _RINGS_MAX_VERTICES:  # many (specks of noise): buckets skip the empty cells
                _buckets_for(v, k).fill(rest, out)
            elif rest.size:
                _scan_rings(head, after, rows, cols, n_c, max(n_r, n_c), rest, out)
            return out if which is None else out[targets]
    _buckets_for(v, k).fill(targets, out)
    return out if which is None else out[targets]


def _buckets_for(v: np.ndarray, k: int) -> VertexBuckets:
    """Buckets holding about k vertices each if the vertices were spread evenly, made smaller while the
    buckets that hold any vertex hold more than 2k on average (vertices along a few lines), but never
    more than 16 buckets a vertex."""
    n = v.shape[0]
    rows, cols, _, _, n_r, n_c = _relative_cells(v)
    area = n_r * n_c
    side = int(np.clip(np.sqrt(k * area / n), 1, max(n_r, n_c)))
    side_min = max(int(np.ceil(np.sqrt(area / (16 * n)))), 1)
    while side > side_min:
        ids = rows // side * (n_c // side + 1) + cols // side
        if n <= 2 * k * unique_sorted(ids).size:
            break
        side = max(side // 2, side_min)
    return VertexBuckets(v, side)


def knn_pairs(
    vertices_rc: np.ndarray, k: int, neighbours: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The k-NN graph's vertex pairs (lo, hi), int64, lo < hi, sorted by (lo, hi), each pair once: two
    vertices are joined when either is among the other's ``k`` nearest (:func:`nearest_others`).
    ``neighbours``: the vertices' :func:`nearest_others` for k or more, where the caller has them (their
    first k columns are the k nearest)."""
    nbr = nearest_others(vertices_rc, k) if neighbours is None else neighbours[:, : max(int(k), 0)]
    return _undirected_pairs(np.ascontiguousarray(nbr, dtype=np.int64))


@numba.njit(cache=True, nogil=True)
def _by_bucket(rows, cols, side, n_br, n_bc):  # type: ignore[no-untyped-def]
    """A counting sort of the vertices by bucket (row-major, ``side`` cells a side): (vertex indices
    int64 (V,), bucket by bucket, by index within one; each bucket's start in them int64 (B + 1,))."""
    start = np.zeros(n_br * n_bc + 1, dtype=np.int64)
    bucket = np.empty(rows.size, dtype=np.int64)
    for i in range(rows.size):
        bucket[i] = rows[i] // side * n_bc + cols[i] // side
        start[bucket[i] + 1] += 1
    for b in range(n_br * n_bc):
        start[b + 1] += start[b]
    fill = start[:-1].copy()
    order = np.empty(rows.size, dtype=np.int64)
    for i in range(rows.size):
        order[fill[bucket[i]]] = i
        fill[bucket[i]] += 1
    return order, start


@numba.njit(cache=True, nogil=True)
def _relative_cells(v):  # type: ignore[no-untyped-def]
    """Cells int64 (V >= 1, 2) relative to their box: (rows, cols int64 (V,), the box's first row and
    column, its rows and columns). One pass (numpy's reductions over a two-column axis are ~20× slower)."""
    n = v.shape[0]
    r0, c0, r1, c1 = v[0, 0], v[0, 1], v[0, 0], v[0, 1]
    for i in range(1, n):
        r0, r1 = min(r0, v[i, 0]), max(r1, v[i, 0])
        c0, c1 = min(c0, v[i, 1]), max(c1, v[i, 1])
    rows = np.empty(n, dtype=np.int64)
    cols = np.empty(n, dtype=np.int64)
    for i in range(n):
        rows[i], cols[i] = v[i, 0] - r0, v[i, 1] - c0
    return rows, cols, r0, c0, r1 - r0 + 1, c1 - c0 + 1


@numba.njit(cache=True, nogil=True)
def _before(d_a, i_a, d_b, i_b):  # type: ignore[no-untyped-def]
    return d_a < d_b or (d_a == d_b and i_a < i_b)


@numba.njit(cache=True, nogil=True)
def _visit(b, rows, cols, order, start, r, c, k, best_d, best_i, found):  # type: ignore[no-untyped-def]
    """Offer bucket ``b``'s vertices to the sorted best-k lists; returns how many the lists hold."""
    for t in range(start[b], start[b + 1]):
        dr, dc = rows[t] - r, cols[t] - c
        found = _offer(dr * dr + dc * dc, order[t], k, best_d, best_i, found)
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


@numba.njit(cache=True, nogil=True)
def _some_nearest(rows, cols, order, start, n_br, n_bc, side, which, at_r, at_c, out):  # type: ignore[no-untyped-def]
    """Rows ``which`` of ``out`` (V, k): those vertices' (at ``at_r``, ``at_c`` relative to the index)
    nearest others, by the bucket search."""
    k = out.shape[1]
    for q in range(which.size):
        i = which[q]
        got = _nearest(rows, cols, order, start, n_br, n_bc, at_r[q], at_c[q], k + 1, side)
        m = 0
        for j in got:
            if j != i and m < k:
                out[i, m] = j
                m += 1


@numba.njit(cache=True, nogil=True)
def _offer(d, j, k, best_d, best_i, found):  # type: ignore[no-untyped-def]
    """Insert (d, j) into the sorted best-k lists holding ``found`` entries; returns how many they hold."""
    if found == k and not _before(d, j, best_d[k - 1], best_i[k - 1]):
        return found
    q = found if found < k else k - 1
    while q > 0 and _before(d, j, best_d[q - 1], best_i[q - 1]):
        best_d[q], best_i[q] = best_d[q - 1], best_i[q - 1]
        q -= 1
    best_d[q], best_i[q] = d, j
    return found + 1 if found < k else found


@numba.njit(cache=True, nogil=True)
def _index_image(rows, cols, n_r, n_c):  # type: ignore[no-untyped-def]
    """The vertices (``rows``/``cols`` relative to their box (n_r, n_c)) as an image: (head int32
    (n_r * n_c,), the smallest vertex index at each cell or -1; after int64 (V,), the next vertex at the
    same cell or -1)."""
    head = np.full(n_r * n_c, -1, dtype=np.int32)
    after = np.full(rows.size, -1, dtype=np.int64)
    for i in range(rows.size - 1, -1, -1):
        cell = rows[i] * n_c + cols[i]
        after[i] = head[cell]
        head[cell] = i
    return head, after


@numba.njit(cache=True, nogil=True)
def _scan_rings(head, after, rows, cols, n_c, max_ring, which, out):  # type: ignore[no-untyped-def]
    """The k = out.shape[1] nearest others of the vertices ``which``, by square rings of cells around each
    in the image (:func:`_index_image`). Ring rho holds the cells at chessboard distance rho, whose
    vertices are at least rho away, so a vertex is settled after ring rho once k are found and
    (rho + 1)² exceeds the k-th squared distance (or the rings cover the box). Returns uint8
    (len(which),): 1 where settled within ``max_ring`` rings (its row of ``out`` written)."""
    n_r = head.size // n_c
    k = out.shape[1]
    settled = np.zeros(which.size, dtype=np.uint8)
    best_d = np.empty(k, dtype=np.int64)
    best_i = np.empty(k, dtype=np.int64)
    for q in range(which.size):
        i = which[q]
        r0, c0 = rows[i], cols[i]
        whole_box = max(r0, n_r - 1 - r0, c0, n_c - 1 - c0)  # the ring that reaches the box's far corner
        found = 0
        for rho in range(max_ring + 1):
            for r in range(max(r0 - rho, 0), min(r0 + rho, n_r - 1) + 1):
                dr = r - r0
                whole_row = r == r0 - rho or r == r0 + rho
                c = c0 - rho
                while c <= c0 + rho:
                    if 0 <= c < n_c:
                        j = head[r * n_c + c]
                        while j >= 0:
                            if j != i:
                                found = _offer(dr * dr + (c - c0) * (c - c0), j, k, best_d, best_i, found)
                            j = after[j]
                    c += 1 if whole_row else 2 * rho  # else only the ring's two ends on this row
            if found == k and ((rho + 1) * (rho + 1) > best_d[k - 1] or rho >= whole_box):
                settled[q] = 1
                for m in range(k):
                    out[i, m] = best_i[m]
                break
    return settled


@numba.njit(cache=True, nogil=True)
def _scan_disc(head, after, rows, cols, n_c, off_r, off_c, off_d2, which, out):  # type: ignore[no-untyped-def]
    """:func:`_scan_rings` within a disc: the cells at offsets (``off_r``, ``off_c``) around each vertex,
    in order of their squared length ``off_d2`` (:func:`_disc_offsets`), so that the vertices come nearest
    first, and a vertex is settled once k are found when every cell as near as the k-th has been seen
    (fewer cells than the square rings: a disc, and no ring beyond the k-th distance). Returns uint8
    (len(which),): 1 where settled within the disc (its row of ``out`` written)."""
    n_r = head.size // n_c
    k = out.shape[1]
    settled = np.zeros(which.size, dtype=np.uint8)
    best_d = np.empty(k, dtype=np.int64)
    best_i = np.empty(k, dtype=np.int64)
    n_off = off_r.size
    for q in range(which.size):
        i = which[q]
        r0, c0 = rows[i], cols[i]
        found = 0
        t = 0
        while t < n_off:
            d2 = off_d2[t]
            while t < n_off and off_d2[t] == d2:  # every cell at this distance
                r, c = r0 + off_r[t], c0 + off_c[t]
                if 0 <= r < n_r and 0 <= c < n_c:
                    j = head[r * n_c + c]
                    while j >= 0:
                        if j != i:
                            found = _offer(d2, j, k, best_d, best_i, found)
                        j = after[j]
                t += 1
            if found == k:
                settled[q] = 1
                for m in range(k):
                    out[i, m] = best_i[m]
                break
    return settled


@numba.njit(cache=True, nogil=True)
def _undirected_pairs(nbr):  # type: ignore[no-untyped-def]
    """The pairs {i, j} with j in nbr[i] or i in nbr[j], as (lo, hi) arrays sorted by (lo, hi)."""
    n, k = nbr.shape
    # the pairs a larger vertex lists: reverse lists, indexed by the smaller vertex (CSR)
    count = np.zeros(n + 1, dtype=np.int64)
    for j in range(n):
        for q in range(k):
            i = nbr[j, q]
            if i < j:
                count[i + 1] += 1
    for i in range(n):
        count[i + 1] += count[i]
    rev = np.empty(count[n], dtype=np.int64)
    fill = count[:-1].copy()
    for j in range(n):
        for q in range(k):
            i = nbr[j, q]
            if i < j:
                rev[fill[i]] = j
                fill[i] += 1
    lo = np.empty(n * k, dtype=np.int64)
    hi = np.empty(n * k, dtype=np.int64)
    m = 0
    his = np.empty(k + n, dtype=np.int64)
    for i in range(n):
        h = 0
        for q in range(k):
            if nbr[i, q] > i:
                his[h] = nbr[i, q]
                h += 1
        for t in range(count[i], count[i + 1]):
            his[h] = rev[t]
            h += 1
        for a in range(1, h):  # insertion sort: a vertex has few partners
            x = his[a]
            b = a
            while b > 0 and his[b - 1] > x:
                his[b] = his[b - 1]
                b -= 1
            his[b] = x
        for a in range(h):
            if a == 0 or his[a] != his[a - 1]:
                lo[m] = i
                hi[m] = his[a]
                m += 1
    return lo[:m], hi[:m]
