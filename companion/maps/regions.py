"""Free regions of a free mask: the one labelling helper, with the connectivity always stated.

Which connectivity is right depends on what crosses between cells:

- **Paths: 4-connected.** A vehicle cannot squeeze between two occupied cells that touch at a corner: the
  roadmap's exact edge check (``companion.roadmap.collision``) rejects a segment through such a pinch, and
  grid A* forbids corner cutting. So two free cells that meet only diagonally, with obstacle on both other
  sides, lie in different regions for planning (``companion.roadmap``: query checks, repair, grid A*).
- **Skeleton topology: 8-connected.** A skeleton is an 8-connected curve (Zhang-Suen thins to one), and
  its training target treats a diagonal pinch as joined; the fragment join and the validity-range fallback
  of the SkelUnet skeletonizer (``companion.skeleton``) compare the learned skeleton with that target, so they
  count regions the way the target does. A skeleton piece that crosses a pinch is harmless to planning:
  its roadmap edges across the pinch fail the edge check, and repair works on the 4-connected regions.

Every 4-connected region lies inside exactly one 8-connected region (tested), so a path allowed by the
4-connected labels never crosses between 8-connected ones.

The labels come from one compiled pass over the map's runs of free cells (row by row, eight cells at a
time where they are all free or all not; each run joined to the runs it touches in the row above, a
union-find whose roots are the first runs, so the regions are numbered in raster order of their first
cell, exactly as ``scipy.ndimage.label`` numbers them; tested). Against OpenCV's pixel-by-pixel
labelling (SAUF, the one that numbers as scipy does), which it replaced, paired, one thread: on indoor
maps, whose free space comes in long runs, 0.47–0.65× 4-connected (a 1674 × 1006 map at 0.03 m 4.0 →
1.9 ms, the same with a scan's noise 4.3 → 2.8 ms, a 604 × 307 one 0.50 → 0.25 ms, a 1024² dungeon mosaic
2.3 → 1.3 ms) and 0.9–1.2× 8-connected; on grids of short runs it is slower (512² with 20 % random
obstacles 1.5× / 1.9×, a maze of two-cell corridors 1.2× / 1.8×: up to 1.1 ms more).
"""

from __future__ import annotations

from typing import Literal

import numba
import numpy as np

from companion.errors import InputError
from companion.maps.cell_search import root

__all__ = ["free_regions", "region_boxes", "sample_queries", "PATH_CONNECTIVITY", "SKELETON_CONNECTIVITY"]

PATH_CONNECTIVITY: Literal[4] = 4  # what a path may cross: edge neighbours only
SKELETON_CONNECTIVITY: Literal[8] = 8  # how a skeleton (and its target) counts pieces and regions


def free_regions(free: np.ndarray, *, connectivity: Literal[4, 8]) -> tuple[np.ndarray, int]:
    """Label the connected regions of ``free``.

    Parameters
    ----------
    free : ndarray of bool, shape (H, W)
        True = free.
    connectivity : 4 or 8
        4: cells join through shared edges (paths, :data:`PATH_CONNECTIVITY`); 8: also through shared
        corners (skeleton topology, :data:`SKELETON_CONNECTIVITY`).

    Returns
    -------
    labels : ndarray of int32, shape (H, W)
        1..count in raster order of each region's first cell, 0 = not free.
    count : int
    """
    if connectivity not in (4, 8):
        raise InputError(f"connectivity must be 4 or 8, got {connectivity!r}")
    mask = np.ascontiguousarray(free, dtype=bool)
    if mask.ndim != 2:
        raise InputError(f"free must be a 2-D mask, got shape {mask.shape}")
    labels = np.zeros(mask.shape, dtype=np.int32)
    if mask.size == 0:
        return labels, 0
    flat = mask.reshape(-1).view(np.uint8)
    h, w = mask.shape
    most_runs = min(int(np.count_nonzero(flat)), h * ((w + 1) // 2))
    words = flat[: flat.size // 8 * 8].view(np.uint64)
    return labels, int(_label_runs(flat, words, connectivity == 8, labels, most_runs))


_ALL_FREE = np.uint64(0x0101010101010101)  # eight bool cells read as one word, all True


@numba.njit(cache=True, nogil=True)
def _label_runs(flat, words, eight, labels, most_runs):  # type: ignore[no-untyped-def]
    """Label the runs of True in ``flat`` (the mask, row-major, as bytes; ``words``: its first whole
    eight-byte words) into ``labels`` int32 (H, W), zeros, in place; returns the count. A run joins the
    runs of the row above that share a column with it (``eight``: or touch it at a corner).
    ``most_runs``: a bound on the runs (the free cells, and half of each row)."""
    h, w = labels.shape
    start = np.empty(most_runs + 1, dtype=np.int32)
    stop = np.empty(most_runs + 1, dtype=np.int32)  # exclusive
    parent = np.empty(most_runs + 1, dtype=np.int64)
    first = np.zeros(h + 1, dtype=np.int64)  # the first run of each row
    reach = 1 if eight else 0
    n = 0
    for r in range(h):
        first[r] = n
        base = r * w
        p, end = base, base + w
        inside = False
        while p < end:
            if (p & 7) == 0 and p + 8 <= end:  # a whole word: eight cells alike are one step
                v = words[p >> 3]
                if v == 0 or v == _ALL_FREE:
                    if v == 0 and inside:
                        stop[n - 1] = p - base
                        inside = False
                    elif v != 0 and not inside:
                        start[n], parent[n] = p - base, n
                        n += 1
                        inside = True
                    p += 8
                    continue
            if flat[p]:
                if not inside:
                    start[n], parent[n] = p - base, n
                    n += 1
                    inside = True
            elif inside:
                stop[n - 1] = p - base
                inside = False
            p += 1
        if inside:
            stop[n - 1] = w
        if r > 0:  # join this row's runs to the touching runs above (both lists run left to right)
            j, above_end = first[r - 1], first[r]
            for i in range(first[r], n):
                while j < above_end and stop[j] + reach <= start[i]:
                    j += 1
                k = j
                while k < above_end and start[k] < stop[i] + reach:
                    a, b = root(parent, i), root(parent, k)
                    if a < b:
                        parent[b] = a
                    elif b < a:
                        parent[a] = b
                    k += 1
    first[h] = n
    label = np.empty(n, dtype=np.int32)
    count = 0
    for i in range(n):  # roots are first runs: numbered in raster order
        if parent[i] == i:
            count += 1
            label[i] = count
        else:
            label[i] = label[root(parent, i)]
    for r in range(h):
        for i in range(first[r], first[r + 1]):
            for c in range(start[i], stop[i]):
                labels[r, c] = label[i]
    return count


def region_boxes(labels: np.ndarray, count: int) -> np.ndarray:
    """The bounding box of each label 1..``count`` of ``labels`` int (H, W): int64 (count + 1, 4) rows
    (row_start, row_stop, col_start, col_stop), stops exclusive, as ``scipy.ndimage.find_objects``
    slices them (row 0, for label 0, and labels that hold no cell: all zeros). One compiled pass."""
    lab = np.ascontiguousarray(labels)
    if lab.ndim != 2:
        raise InputError(f"labels must be 2-D, got shape {lab.shape}")
    return _boxes(lab, int(count))


@numba.njit(cache=True, nogil=True)
def _boxes(labels, count):  # type: ignore[no-untyped-def]
    h, w = labels.shape
    out = np.zeros((count + 1, 4), dtype=np.int64)
    seen = np.zeros(count + 1, dtype=np.bool_)
    for r in range(h):
        for c in range(w):
            k = labels[r, c]
            if k <= 0 or k > count:
                continue
            if not seen[k]:
                seen[k] = True
                out[k, 0], out[k, 1], out[k, 2], out[k, 3] = r, r + 1, c, c + 1
            else:
                out[k, 1] = r + 1  # rows arrive in order
                if c < out[k, 2]:
                    out[k, 2] = c
                if c + 1 > out[k, 3]:
                    out[k, 3] = c + 1
    return out


def sample_queries(
    free: np.ndarray, n: int, rng: np.random.Generator, *, connectivity: Literal[4, 8] = PATH_CONNECTIVITY
) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """``n`` random (start, goal) cell pairs (row, col) that share a free region: the one query sampler
    of the benchmarks, the skeleton evaluation and the tests.

    The start is uniform over the free cells (so a region is picked in proportion to its area), the goal
    uniform over the other cells of the start's region (the start itself only in a one-cell region).
    Regions are ``connectivity``-connected, by default as a path may cross (4). Empty list if nothing is free.
    """
    if n < 0:
        raise InputError(f"the query count must be >= 0, got {n}")
    labels, _ = free_regions(free, connectivity=connectivity)
    flat = labels.ravel()
    order = np.argsort(flat, kind="stable")
    order = order[flat[order] > 0]  # the free cells, grouped by region
    if n == 0 or order.size == 0:
        return []
    lab = flat[order]
    sizes = np.bincount(lab)
    offset = np.concatenate([[0], np.cumsum(sizes)[:-1]]) - sizes[0]  # first index of each region in order
    start = rng.integers(0, order.size, size=n)
    region = lab[start]
    size = sizes[region]
    pos = start - offset[region]
    step = 1 + np.floor(rng.random(n) * np.maximum(size - 1, 1)).astype(np.int64)
    goal = np.where(size > 1, offset[region] + (pos + step) % size, start)
    w = labels.shape[1]
    s_cells, g_cells = order[start], order[goal]
    return [
        ((int(a // w), int(a % w)), (int(b // w), int(b % w)))
        for a, b in zip(s_cells.tolist(), g_cells.tolist(), strict=True)
    ]
