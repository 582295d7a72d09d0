"""What a SkelUnet sees: input feature planes computed from an obstacle map (numpy + OpenCV, no torch).

:func:`model_input` pads uint8/bool/float obstacle maps (N, H, W), 1 = obstacle, with obstacle as the
architecture needs (``arch.padding_for``) and stacks the planes named by ``arch.inputs`` into float32
(N, C, H', W'). Training, the torch evaluation and the onnxruntime runner all call it, so the network
sees the same input everywhere. Outside the padded map counts as obstacle, as Zhang-Suen assumes.

Planes (distances in metres at the paper's 0.125 m/cell, i.e. cells / 8, clipped at ``CLIP_CELLS``):

- ``obstacle`` / ``free``: the map itself (1 = obstacle) or its complement.
- ``dist_l1`` / ``dist_chessboard``: distance transform of the free space to the nearest obstacle cell,
  city-block and chessboard metric (a cell next to a wall: 1 cell).

(Four axis-aligned ray lengths to the walls were tried as well: no gain over the two distances, and
~0.1 ms to compute; docs/skelunet.md.)
"""

from __future__ import annotations

from typing import Any

import cv2
import numba
import numpy as np

from companion.maps.grid import PAPER_CELLS_PER_M
from companion.maps.regions import free_regions

__all__ = [
    "FEATURES",
    "CLIP_CELLS",
    "CELLS_PER_METRE",
    "model_input",
    "check_inputs",
    "wall_distance_cells",
    "region_wall_stats",
    "regions_outside",
    "training_range",
]

CLIP_CELLS = 32  # the largest distance a 64×64 training map can hold
CELLS_PER_METRE = float(PAPER_CELLS_PER_M)  # the paper's 0.125 m/cell: the distance planes are in metres
FEATURES = ("obstacle", "free", "dist_l1", "dist_chessboard")


def check_inputs(inputs: tuple[str, ...]) -> None:
    unknown = [f for f in inputs if f not in FEATURES]
    if not inputs or unknown or len(set(inputs)) != len(inputs):
        raise ValueError(f"inputs must be distinct names from {FEATURES}, got {inputs}")


def model_input(obstacle: np.ndarray, arch: Any) -> np.ndarray:
    """float32 (N, len(arch.inputs), H', W'): the padded maps' feature planes, in ``arch.inputs`` order."""
    obstacle = np.asarray(obstacle)
    n, h, w = obstacle.shape
    bh, ah = arch.padding_for(h)
    bw, aw = arch.padding_for(w)
    out = np.empty((n, len(arch.inputs), h + bh + ah, w + bw + aw), dtype=np.float32)
    # The free mask with one more obstacle ring outside the padding: distances see the edge as a wall.
    ring = np.zeros((n, h + bh + ah + 2, w + bw + aw + 2), dtype=np.uint8)
    np.equal(obstacle, 0, out=ring[:, 1 + bh : 1 + bh + h, 1 + bw : 1 + bw + w].view(bool))
    free = ring[:, 1:-1, 1:-1]
    for c, name in enumerate(arch.inputs):
        plane = out[:, c]
        if name == "free":
            plane[...] = free
        elif name == "obstacle":
            np.subtract(1.0, free, out=plane)
        else:
            for i in range(n):
                _clip_scale(
                    _ring_distance(ring[i], name, clipped=True), CLIP_CELLS, 1.0 / CELLS_PER_METRE, plane[i]
                )
    return out


def wall_distance_cells(free: np.ndarray, name: str = "dist_chessboard") -> np.ndarray:
    """float32 (H, W): each free cell's distance in cells to the nearest obstacle (``dist_l1`` or
    ``dist_chessboard``), unclipped; outside the map counts as obstacle, 0 on obstacle."""
    return _ring_distance(np.pad(np.asarray(free, dtype=np.uint8), 1), name)


def region_wall_stats(labels: np.ndarray, count: int, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per free region 1..``count`` of ``labels`` int32 (H, W) (0: obstacle), from each cell's chessboard
    wall distance ``dist`` (H, W) in cells (exact up to 2 at least, as the clipped input plane is):
    (its width, the largest distance of its cells, int64 (count + 1,); its wall share, the fraction of its
    cells next to a wall (distance 1), float64 (count + 1,)); index 0 unused (0). One compiled pass."""
    widest, near, cells = _region_wall_counts(
        np.ascontiguousarray(labels, dtype=np.int32).reshape(-1),
        np.ascontiguousarray(dist).reshape(-1),
        int(count),
    )
    return widest, near / np.maximum(cells, 1)


@numba.njit(cache=True, nogil=True)
def _region_wall_counts(labels, dist, count):  # type: ignore[no-untyped-def]
    """(widest distance, cells at distance <= 1, cells) per label 1..count (0: the obstacle, skipped)."""
    widest = np.zeros(count + 1, dtype=np.int64)
    near = np.zeros(count + 1, dtype=np.int64)
    cells = np.zeros(count + 1, dtype=np.int64)
    for f in range(labels.size):
        r = labels[f]
        if r == 0:
            continue
        d = int(dist[f])
        cells[r] += 1
        if d <= 1:
            near[r] += 1
        if d > widest[r]:
            widest[r] = d
    return widest, near, cells


def regions_outside(
    labels: np.ndarray,
    count: int,
    dist: np.ndarray,
    *,
    max_width: int | None,
    min_width: int | None,
    max_wall_share: float | None,
) -> tuple[np.ndarray, int]:
    """Which free regions 1..``count`` of ``labels`` (as :func:`region_wall_stats` measures them) lie
    outside a validity range: wider than ``max_width``, narrower than ``min_width`` or with a larger wall
    share than ``max_wall_share`` (None: no such bound). Returns (bool (count + 1,), index 0 False; how
    many). One compiled call: the statistics and the bounds together (at 64² a third of the time of
    :func:`region_wall_stats` and numpy's comparisons)."""
    return _outside_counts(
        np.ascontiguousarray(labels, dtype=np.int32).reshape(-1),
        np.ascontiguousarray(dist).reshape(-1),
        int(count),
        -1 if max_width is None else int(max_width),
        -1 if min_width is None else int(min_width),
        -1.0 if max_wall_share is None else float(max_wall_share),
    )


@numba.njit(cache=True, nogil=True)
def _outside_counts(labels, dist, count, max_width, min_width, max_share):  # type: ignore[no-untyped-def]
    """The bounds of :func:`regions_outside` (a negative bound: none) over :func:`_region_wall_counts`."""
    widest, near, cells = _region_wall_counts(labels, dist, count)
    out = np.zeros(count + 1, dtype=np.bool_)
    n = 0
    for r in range(1, count + 1):
        share = near[r] / max(cells[r], 1)  # as region_wall_stats divides
        if (
            (max_width >= 0 and widest[r] > max_width)
            or (min_width >= 0 and widest[r] < min_width)
            or (max_share >= 0.0 and share > max_share)
        ):
            out[r] = True
            n += 1
    return out, n


def training_range(obstacle: np.ndarray) -> dict[str, float | int]:
    """The free space a model trained on obstacle maps (N, H, W), 1 = obstacle, has seen, per free region
    (8-connected, as the Zhang-Suen target counts them): ``max_wall_distance_cells``, the largest
    chessboard distance in cells from a free cell to the nearest wall (the map's edge counts as one);
    ``min_region_width_cells``, the smallest region width (a region's largest wall distance);
    ``max_wall_share``, the largest fraction of a region's cells next to a wall. The runtime skeletonizer
    gives regions outside these bounds the Zhang-Suen skeleton."""
    widest_cell, narrowest, share = 0, None, 0.0
    for m in np.asarray(obstacle):
        free = m == 0
        labels, count = free_regions(free, connectivity=8)
        if count == 0:
            continue
        width, wall_share = region_wall_stats(labels, count, wall_distance_cells(free))
        widest_cell = max(widest_cell, int(width[1:].max()))
        narrowest = int(width[1:].min()) if narrowest is None else min(narrowest, int(width[1:].min()))
        share = max(share, float(wall_share[1:].max()))
    return {
        "max_wall_distance_cells": widest_cell,
        "min_region_width_cells": 0 if narrowest is None else narrowest,
        "max_wall_share": share,
    }


def _ring_distance(ring: np.ndarray, name: str, *, clipped: bool = False) -> np.ndarray:
    """The distance transform of a ringed free mask uint8 (H + 2, W + 2), cropped to (H, W): float32, or
    with ``clipped`` whatever is exact up to ``CLIP_CELLS`` (the city-block one as OpenCV's uint8 variant,
    which saturates at 255 and takes ~0.7× the float one's time)."""
    if name == "dist_l1":
        kind = cv2.CV_8U if clipped else cv2.CV_32F
        return cv2.distanceTransform(ring, cv2.DIST_L1, 3, dstType=kind)[1:-1, 1:-1]
    return cv2.distanceTransform(ring, cv2.DIST_C, 3)[1:-1, 1:-1]


@numba.njit(cache=True, nogil=True)
def _clip_scale(dist, clip, scale, out):  # type: ignore[no-untyped-def]
    """out[...] = min(dist, clip) * scale, float32, in one pass (numpy's minimum then multiply: 3-5× the
    time)."""
    h, w = dist.shape
    c = dist.dtype.type(clip)
    f = np.float32(scale)
    for r in range(h):
        for k in range(w):
            x = dist[r, k]
            out[r, k] = np.float32(x if x < c else c) * f
