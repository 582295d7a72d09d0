"""The fragment join's bookkeeping over skeleton cells, compiled (numba): adding links and merging the
pieces they join (:func:`add_links`), the pieces' loose ends (:func:`loose_ends`), the cells of chosen
pieces (:func:`cells_labelled`), and the candidate cells of a search (:func:`near_any`,
:func:`near_cells`, :func:`near_passable`, :func:`passable`). Each touches the cells it is given and
their neighbourhoods, not the whole map: at 1024² they replace numpy passes and dilations over the grid.
"""

from __future__ import annotations

import numba
import numpy as np

from companion.maps.cell_search import root, row_of, union_by_size

__all__ = [
    "add_links",
    "cells_labelled",
    "label_pieces",
    "loose_ends",
    "mask_cells",
    "near_any",
    "near_cells",
    "near_passable",
    "passable",
]


_BYTE_SUM = np.uint64(0x0101010101010101)  # a word times this holds the sum of its bytes in its top byte


@numba.njit(cache=True, nogil=True)
def mask_cells(flat, words):  # type: ignore[no-untyped-def]
    """The True cells of a sparse mask, flat int64, sorted (``np.flatnonzero``'s answer).

    ``flat`` bool (n,), ``words``: its first whole eight-byte words as uint64. A zero word skips eight
    cells; the cells are counted from the words' byte sums, then written without a branch per cell (a
    skeleton's cells are too scattered for a branch to be predicted)."""
    n = 0
    for k in range(words.size):
        n += (words[k] * _BYTE_SUM) >> np.uint64(56)
    for f in range(8 * words.size, flat.size):
        n += flat[f]
    out = np.empty(n + 8, dtype=np.int64)  # room for the writes past the last cell
    n = 0
    for k in range(words.size):
        if words[k] == 0:
            continue
        for f in range(8 * k, 8 * k + 8):
            out[n] = f
            n += flat[f]
    for f in range(8 * words.size, flat.size):
        out[n] = f
        n += flat[f]
    return out[:n]


@numba.njit(cache=True, nogil=True)
def label_pieces(cells, w, labels_flat):  # type: ignore[no-untyped-def]
    """Label the 8-connected pieces of a sparse mask from its ``cells`` (flat, sorted; a grid ``w`` wide)
    into ``labels_flat`` int32 (h·w,), zeros, in place. Returns (each cell's label, int32; the count).

    The labels are 1, 2, ... in the order OpenCV's 8-connected labelling gives them: by the first 2 × 2
    block (rows and columns paired from the top-left corner) that holds a cell of the piece, in raster
    order of the blocks (no two pieces share a block). A union-find over the cells, each joined to its
    west and three upper neighbours (found by a pointer into the cells of the row above), then one sweep
    over the cells in block order to number them: the work is the cells, not a pass over the map."""
    n = cells.size
    parent = np.arange(n)
    p = 0  # the first cell at or after the current cell's north-west neighbour
    r = row_start = 0
    for i in range(n):
        f = cells[i]
        r, row_start = row_of(f, w, r, row_start)
        c = f - row_start
        if i > 0 and cells[i - 1] == f - 1 and c > 0:
            _union_first(parent, i, i - 1)
        above = f - w
        while p < i and cells[p] < above - 1:
            p += 1
        q = p
        while q < i and cells[q] <= above + 1:
            g = cells[q]
            if (g == above - 1 and c > 0) or g == above or (g == above + 1 and c + 1 < w):
                _union_first(parent, i, q)
            q += 1
    number = np.zeros(n, dtype=np.int32)  # per root
    label = np.empty(n, dtype=np.int32)
    count = 0
    i = 0
    while i < n:  # a pair of rows at a time: their cells merged by block column
        top = cells[i] // w & ~1
        mid, end = (top + 1) * w, (top + 2) * w
        j = i
        while j < n and cells[j] < mid:
            j += 1
        k = j
        while k < n and cells[k] < end:
            k += 1
        a, b = i, j
        while a < j or b < k:
            if b >= k or (a < j and (cells[a] - mid + w) >> 1 <= (cells[b] - mid) >> 1):
                t = a
                a += 1
            else:
                t = b
                b += 1
            rt = root(parent, t)
            if number[rt] == 0:
                count += 1
                number[rt] = count
            label[t] = number[rt]
            labels_flat[cells[t]] = number[rt]
        i = k
    return label, count


@numba.njit(cache=True, nogil=True)
def _union_first(parent, x, y):  # type: ignore[no-untyped-def]
    """Union keeping the smaller root (so a set's root is its first element)."""
    a, b = root(parent, x), root(parent, y)
    if a < b:
        parent[b] = a
    elif b < a:
        parent[a] = b


@numba.njit(cache=True, nogil=True)
def add_links(path_cells, offsets, group_a, group_b, active, s_flat, s_lab_flat, cells, alive, h, w):  # type: ignore[no-untyped-def]
    """Add the links' cells to the skeleton and merge the pieces they join, in place.

    Link ``k`` (cells ``path_cells[offsets[k]:offsets[k + 1]]``) joins the pieces labelled
    ``active[group_a[k]]`` and ``active[group_b[k]]``; its cells take the first's label. A piece that a
    link's cell touches (8-neighbours, ``alive``) joins too. Each joined set keeps one label (the root of
    a union by size, ties to the piece first in ``active``): its other pieces' cells are relabelled in
    ``s_lab_flat`` and their ``alive`` cleared. ``s_flat`` bool (h·w,): the skeleton; ``cells`` int64: its
    cells before. Returns its cells after (the links' appended)."""
    n_a = active.size
    pos = np.full(alive.size, -1, dtype=np.int64)
    for j in range(n_a):
        pos[active[j]] = j
    parent = np.arange(n_a)
    size = np.ones(n_a, dtype=np.int64)
    for k in range(group_a.size):
        label = active[group_a[k]]
        for i in range(offsets[k], offsets[k + 1]):
            s_flat[path_cells[i]] = True
            s_lab_flat[path_cells[i]] = label
        union_by_size(parent, size, group_a[k], group_b[k])
    m = path_cells.size
    own = np.empty(m, dtype=np.int64)
    for i in range(m):
        own[i] = s_lab_flat[path_cells[i]]
    rows, cols = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
    for i in range(m):
        rows[i], cols[i] = path_cells[i] // w, path_cells[i] % w
    for dr in (-1, 0, 1):  # the touched pieces: direction by direction, then link cell by link cell
        for dc in (-1, 0, 1):
            if dr == 0 and dc == 0:
                continue
            for i in range(m):
                r, c = rows[i] + dr, cols[i] + dc
                if r < 0 or r >= h or c < 0 or c >= w:
                    continue
                nb = s_lab_flat[r * w + c]
                if nb != own[i] and alive[nb]:
                    union_by_size(parent, size, pos[own[i]], pos[nb])
    root_of = np.arange(alive.size)
    for j in range(n_a):
        root_of[active[j]] = active[root(parent, j)]
    out = np.empty(cells.size + m, dtype=np.int64)
    out[: cells.size] = cells
    out[cells.size :] = path_cells
    for f in out:
        s_lab_flat[f] = root_of[s_lab_flat[f]]
    for j in range(n_a):
        alive[active[j]] = root_of[active[j]] == active[j]
    return out


@numba.njit(cache=True, nogil=True)
def loose_ends(s_flat, cells, h, w):  # type: ignore[no-untyped-def]
    """The ``cells`` (flat, skeleton cells) with at most one 8-neighbour in the skeleton ``s_flat``."""
    out = np.empty(cells.size, dtype=np.int64)
    n = 0
    r = row_start = 0
    for f in cells:
        r, row_start = row_of(f, w, r, row_start)
        c = f - row_start
        if 0 < r < h - 1 and 0 < c < w - 1:  # away from the border: its 3 x 3 window, unrolled
            count = s_flat[f] + s_flat[f - w - 1] + s_flat[f - w] + s_flat[f - w + 1] + s_flat[f - 1]
            count += s_flat[f + 1] + s_flat[f + w - 1] + s_flat[f + w] + s_flat[f + w + 1]
        else:
            count = 0
            for rr in range(max(r - 1, 0), min(r + 2, h)):
                for cc in range(max(c - 1, 0), min(c + 2, w)):
                    if s_flat[rr * w + cc]:
                        count += 1
        if count <= 2:  # itself and at most one neighbour
            out[n] = f
            n += 1
    return out[:n]


@numba.njit(cache=True, nogil=True)
def near_any(points, targets, h, w, reach):  # type: ignore[no-untyped-def]
    """Bool per flat cell of ``points``: is one of the flat ``targets`` within ``reach`` (chessboard)? The
    targets are binned in blocks of reach + 1 cells, so a point looks at the targets of 3 × 3 blocks."""
    side = reach + 1
    n_br, n_bc = (h + side - 1) // side, (w + side - 1) // side
    start = np.zeros(n_br * n_bc + 1, dtype=np.int64)
    for f in targets:
        start[(f // w) // side * n_bc + (f % w) // side + 1] += 1
    for b in range(n_br * n_bc):
        start[b + 1] += start[b]
    fill = start[:-1].copy()
    binned = np.empty(targets.size, dtype=np.int64)
    for f in targets:
        b = (f // w) // side * n_bc + (f % w) // side
        binned[fill[b]] = f
        fill[b] += 1
    out = np.zeros(points.size, dtype=np.bool_)
    for i in range(points.size):
        r, c = points[i] // w, points[i] % w
        for br in range(max(r - reach, 0) // side, min(r + reach, h - 1) // side + 1):
            for bc in range(max(c - reach, 0) // side, min(c + reach, w - 1) // side + 1):
                b = br * n_bc + bc
                for t in range(start[b], start[b + 1]):
                    if abs(binned[t] // w - r) <= reach and abs(binned[t] % w - c) <= reach:
                        out[i] = True
                        break
                if out[i]:
                    break
            if out[i]:
                break
    return out


@numba.njit(cache=True, nogil=True)
def near_cells(cells, mask_flat, h, w, reach):  # type: ignore[no-untyped-def]
    """Mark in ``mask_flat`` (bool (h·w,), in place) every cell within ``reach`` (chessboard) of one of the
    flat ``cells``; returns the cells newly marked (flat, in no order)."""
    room = 0  # the windows' cells: an upper bound (the buffer's untouched pages cost nothing)
    for f in cells:
        r, c = f // w, f % w
        room += (min(r + reach + 1, h) - max(r - reach, 0)) * (min(c + reach + 1, w) - max(c - reach, 0))
    out = np.empty(room, dtype=np.int64)
    n = 0
    for f in cells:
        r, c = f // w, f % w
        for rr in range(max(r - reach, 0), min(r + reach + 1, h)):
            for cc in range(max(c - reach, 0), min(c + reach + 1, w)):
                g = rr * w + cc
                if not mask_flat[g]:
                    mask_flat[g] = True
                    out[n] = g
                    n += 1
    return out[:n]


@numba.njit(cache=True, nogil=True)
def near_passable(cells, h, w, reach, free_flat, s_flat, r_flat, split):  # type: ignore[no-untyped-def]
    """The passable cells (as :func:`passable`) within ``reach`` (chessboard) of the flat ``cells`` (sorted),
    sorted: a dilation by rows (the cells' row spans merged) then by columns (a sweep counting, per column,
    the spans of the rows within reach), so the work is the spans and the dilated rows, not a window per
    cell."""
    if cells.size == 0:
        return np.empty(0, dtype=np.int64)
    order = cells  # sorted by the caller (numba's sort takes seconds to compile)
    lo = np.empty(order.size, dtype=np.int64)  # merged spans [lo, hi] of each row, rows ascending
    hi = np.empty(order.size, dtype=np.int64)
    row = np.empty(order.size, dtype=np.int64)
    n = 0
    r = row_start = 0
    for f in order:
        r, row_start = row_of(f, w, r, row_start)
        c = f - row_start
        a, b = max(c - reach, 0), min(c + reach, w - 1)
        if n > 0 and row[n - 1] == r and a <= hi[n - 1] + 1:
            hi[n - 1] = max(hi[n - 1], b)
        else:
            row[n], lo[n], hi[n] = r, a, b
            n += 1
    c_lo, c_hi = lo[:n].min(), hi[:n].max()
    r_lo, r_hi = max(row[0] - reach, 0), min(row[n - 1] + reach, h - 1)
    count = np.zeros(w, dtype=np.int64)
    out = np.empty((r_hi - r_lo + 1) * (c_hi - c_lo + 1), dtype=np.int64)  # a bound: untouched pages are free
    m = 0
    enter = leave = 0  # next span to count in, next to count out
    live = 0
    for r in range(r_lo, r_hi + 1):
        while enter < n and row[enter] <= r + reach:
            for c in range(lo[enter], hi[enter] + 1):
                count[c] += 1
            live += 1
            enter += 1
        while leave < n and row[leave] < r - reach:
            for c in range(lo[leave], hi[leave] + 1):
                count[c] -= 1
            live -= 1
            leave += 1
        if live == 0:
            continue
        for c in range(c_lo, c_hi + 1):
            f = r * w + c
            if count[c] > 0 and free_flat[f] and not s_flat[f] and split[r_flat[f]]:
                out[m] = f
                m += 1
    return out[:m]


@numba.njit(cache=True, nogil=True)
def passable(cells, free_flat, s_flat, r_flat, split):  # type: ignore[no-untyped-def]
    """The ``cells`` (flat) a join may run through: free, not skeleton, in a region still ``split``."""
    out = np.empty(cells.size, dtype=np.int64)
    n = 0
    for f in cells:
        if free_flat[f] and not s_flat[f] and split[r_flat[f]]:
            out[n] = f
            n += 1
    return out[:n]


@numba.njit(cache=True, nogil=True)
def cells_labelled(cells, s_lab_flat, flag):  # type: ignore[no-untyped-def]
    """The flat ``cells`` whose label in ``s_lab_flat`` has ``flag`` (bool per label) set, in order."""
    out = np.empty(cells.size, dtype=np.int64)
    n = 0
    for f in cells:
        if flag[s_lab_flat[f]]:
            out[n] = f
            n += 1
    return out[:n]
