"""Free regions of a free mask: the one labelling helper, with the connectivity always stated.

Which connectivity is right depends on what crosses between cells:

- **Paths: 4-connected.** A vehicle cannot squeeze between two occupied cells that touch at a corner: the
  roadmap's exact edge check (``companion.roadmap.collision``) rejects a segment through such a pinch, and
  grid A* forbids corner cutting. So two free cells that meet only diagonally, with obstacle on both other
  sides, lie in different regions for planning (``companion.roadmap``: query checks, repair, grid A*).
- **Skeleton topology: 8-connected.** A skeleton is an 8-connected curve (Zhang-Suen thins to one), and
  its training target treats a diagonal pinch as joined; the fragment join and the too-wide fallback of the
  SkelUnet skeletonizer (``companion.skeleton``) compare the learned skeleton with that target, so they
  count regions the way the target does. A skeleton piece that crosses a pinch is harmless to planning:
  its roadmap edges across the pinch fail the edge check, and repair works on the 4-connected regions.

Every 4-connected region lies inside exactly one 8-connected region (tested), so a path allowed by the
4-connected labels never crosses between 8-connected ones.

The labels come from OpenCV's pixel-by-pixel two-pass labelling (SAUF), which numbers the regions in
raster order of their first cell, exactly as ``scipy.ndimage.label`` does (tested), in 0.45–0.65× its
time 4-connected and 0.3× 8-connected (2.5 against 4.7 ms on a 1024² dungeon mosaic, 4.3 against 7.5 ms
on a 1674 × 1006 indoor map, 4-connected, one OpenCV thread).
"""

from __future__ import annotations

from typing import Literal

import cv2
import numba
import numpy as np

from companion.errors import InputError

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
    if mask.size == 0:
        return np.zeros(mask.shape, dtype=np.int32), 0
    n, labels = cv2.connectedComponentsWithAlgorithm(
        mask.view(np.uint8), connectivity, cv2.CV_32S, cv2.CCL_SAUF
    )
    return labels, int(n) - 1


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
