"""The runtime skeletonizer ``"skelunet"``: the shipped SkelUnet ONNX graph run by onnxruntime.

:class:`SkelUnetSkeletonizer` thresholds the network's probabilities (``companion.skeleton.inference``),
joins the pieces of each free region (``companion.skeleton.join``) and gives free space wider than the
model was trained on the Zhang-Suen skeleton instead. No torch: the architectures are in
``companion.skeleton.arch``, the torch model (training) in ``companion.learning.model``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from companion.errors import InputError
from companion.maps.grid import PAPER_RESOLUTION_M
from companion.maps.regions import SKELETON_CONNECTIVITY
from companion.skeleton.base import check_free_mask, register_skeletonizer
from companion.skeleton.classic import zhang_suen
from companion.skeleton.features import CLIP_CELLS, regions_outside, wall_distance_cells
from companion.skeleton.inference import DEFAULT_DEVICE, load_runner
from companion.skeleton.join import join_fragments

__all__ = [
    "SkelUnetSkeletonizer",
    "MODELS_DIR",
    "DEFAULT_MODEL_PATH",
    "DEFAULT_THRESHOLD",
    "RANGE_FROM_MODEL",
]

DEFAULT_THRESHOLD = 0.5  # skeleton cells: probability >= this (the paper's)
MODELS_DIR = Path(__file__).resolve().parent / "models"
DEFAULT_MODEL_PATH = MODELS_DIR / "skelunet.onnx"


# The validity range: a model's export records the free space its training maps held, per free region
# (``features.training_range``): the largest chessboard distance from a free cell to the nearest wall
# (``max_wall_distance_cells``: 25 cells, 3.1 m, for the two dungeon-trained shipped models, where 99 % of
# maps stay under 19), the smallest region width, a region's largest wall distance
# (``min_region_width_cells``: 4, the dungeons' corridors are 7-13 cells wide), and the largest share of a
# region's cells next to a wall (``max_wall_share``: 0.364; mazes, scattered obstacles and shelving reach
# 0.5-1). skelunet-indoor records 32, 1 and 1.0: it has seen 1-cell passages, so only its too-wide bound can
# act. Outside the range the network extrapolates (blobs in large halls; F1 0.2-0.8 against Zhang-Suen
# in 2-6-cell mazes and scattered obstacles, where its broken output also costs the join several times
# the network's time), so the runtime skeletonizer gives such regions the Zhang-Suen skeleton, the
# network's own target, instead.
RANGE_FROM_MODEL = "model"


class SkelUnetSkeletonizer:
    """The ``"skelunet"`` skeletonizer: the shipped ONNX model run by onnxruntime.

    ``skeletonize(free)``: bool (H, W), True = free, at 0.125 m/cell → bool (H, W) skeleton ⊂ free.
    ``resolution_m`` is the model's working scale: the roadmap builder resamples other maps to it.
    Free regions (8-connected) outside the network's training range get the Zhang-Suen skeleton: those with
    a cell farther than ``max_wall_distance_cells`` (chessboard) from every wall, those whose widest cell
    lies closer than ``min_region_width_cells`` to a wall, and those with a larger share than
    ``max_wall_share`` of their cells next to a wall (each bound ``"model"``: the one the model's export
    records, none if it records none; ``None``: never; or a value); the last call's count of such regions
    is ``fallback_regions``. ``device``: where the network runs (``"auto"``: CUDA if
    onnxruntime has it, else the CPU; ``"cpu"``; ``"cuda"``, an InputError without it); ``threads``:
    onnxruntime's intra-op CPU threads.
    """

    name = "skelunet"
    resolution_m = PAPER_RESOLUTION_M

    def __init__(
        self,
        model_path: Path | None = None,
        *,
        threshold: float = DEFAULT_THRESHOLD,
        join: bool = True,
        max_wall_distance_cells: int | str | None = RANGE_FROM_MODEL,
        min_region_width_cells: int | str | None = RANGE_FROM_MODEL,
        max_wall_share: float | str | None = RANGE_FROM_MODEL,
        device: str = DEFAULT_DEVICE,
        threads: int = 1,
    ) -> None:
        if not 0.0 < threshold < 1.0:
            raise InputError(f"threshold must lie in (0, 1), got {threshold}")
        self.threshold = float(threshold)
        self.join = bool(join)
        self.fallback_regions = 0
        self.runner = load_runner(
            DEFAULT_MODEL_PATH if model_path is None else Path(model_path), device=device, threads=threads
        )
        self.max_wall_distance_cells: int | None = self._bound(
            "max_wall_distance_cells", max_wall_distance_cells, int
        )
        self.min_region_width_cells: int | None = self._bound(
            "min_region_width_cells", min_region_width_cells, int
        )
        self.max_wall_share: float | None = self._bound("max_wall_share", max_wall_share, float)

    def _bound(self, key: str, value: object, kind: type) -> Any:
        """One bound of the validity range, ``kind`` int (cells) or float (a fraction): the model's record
        (None if it has none) for ``"model"``, else the value given (None: no such bound)."""
        if value == RANGE_FROM_MODEL:
            recorded = self.runner.meta.get(key)
            return None if recorded is None else kind(recorded)
        if value is None:
            return None
        allowed = (int, float) if kind is float else int
        if isinstance(value, bool) or not isinstance(value, allowed) or value < 0:
            what = "a fraction >= 0" if kind is float else "a cell count >= 0"
            raise InputError(f"{key} must be {what}, {RANGE_FROM_MODEL!r} or None, got {value!r}")
        return kind(value)

    def probability(self, free: np.ndarray) -> np.ndarray:
        """Skeleton probability, float32 (H, W) in [0, 1]."""
        return self.runner.probability(check_free_mask(free))

    def skeletonize(self, free: np.ndarray) -> np.ndarray:
        """Cells with probability >= ``threshold``; with ``join``, one piece per free region
        (``join.join_fragments``), as the Zhang-Suen target has; regions outside the validity range:
        Zhang-Suen. The network runs only around the regions in range (not at all if there are none); the
        join sees probability 0 in the others (their Zhang-Suen skeleton is one piece per region, so it
        does not join there in practice)."""
        free = check_free_mask(free)
        planes = self.runner.input_planes(free)
        flags, regions = self._out_of_range(free, self.runner.wall_distance_of_input(planes, free.shape))
        self.fallback_regions = 0
        if flags is None:
            prob = self.runner.probability_of_input(planes, free.shape)
            skel = (prob >= self.threshold) & free
        else:
            assert regions is not None  # flags come with the labels they index
            labels = regions[0]
            # The regions in range, renumbered 1..k: the pieces the network's windows are made for.
            keep = ~flags
            keep[0] = False
            pieces = (np.cumsum(keep, dtype=np.int32) * keep)[labels]
            prob = self.runner.probability_of_input(planes, free.shape, pieces=(pieces, int(keep.sum())))
            skel = (prob >= self.threshold) & free
            outside_mask = flags[labels]
            skel[outside_mask] = zhang_suen(free & outside_mask)[outside_mask]
            self.fallback_regions = int(flags.sum())
        return join_fragments(skel, prob, free, regions=regions) if self.join else skel

    def outside_range(self, free: np.ndarray) -> np.ndarray:
        """bool (H, W): the cells of the free regions outside the validity range, which
        :meth:`skeletonize` gives the Zhang-Suen skeleton."""
        free = check_free_mask(free)
        flags, regions = self._out_of_range(free)
        if flags is None or regions is None:
            return np.zeros(free.shape, dtype=bool)
        return flags[regions[0]]

    def _out_of_range(
        self, free: np.ndarray, dist: np.ndarray | None = None
    ) -> tuple[np.ndarray | None, tuple[np.ndarray, int] | None]:
        """(bool (count + 1,): which free regions lie outside the validity range, or None if none does;
        the free regions (8-connected labels, count) where they were labelled, else None).

        ``dist``: the cells' wall distances as the network's input plane holds them (clipped at
        ``CLIP_CELLS``), used where the too-wide bound lies below the clip; else a distance transform of
        its own."""
        wide, narrow, share = self.max_wall_distance_cells, self.min_region_width_cells, self.max_wall_share
        if wide is None and narrow is None and share is None:
            return None, None
        if dist is None or (wide is not None and wide >= CLIP_CELLS):
            dist = wall_distance_cells(free)  # outside the map is wall, as for Zhang-Suen
        if narrow is None and share is None and not (dist > wide).any():
            return None, None  # only the too-wide bound, and no cell beyond it: no labelling
        # Regions as the Zhang-Suen target counts them (8-connected; OpenCV's labelling, 4× faster than
        # companion.maps.regions.free_regions, whose raster-order numbering nothing here needs).
        mask = np.ascontiguousarray(free).view(np.uint8)
        n, labels = cv2.connectedComponents(mask, connectivity=SKELETON_CONNECTIVITY)
        n -= 1  # label 0 is the obstacle
        flags, count = regions_outside(
            labels, n, dist, max_width=wide, min_width=narrow, max_wall_share=share
        )
        return (flags if count else None), (labels, n)


register_skeletonizer("skelunet", SkelUnetSkeletonizer)
