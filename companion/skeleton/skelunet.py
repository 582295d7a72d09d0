"""The runtime skeletonizer ``"skelunet"``: the shipped SkelUnet ONNX graph run by onnxruntime.

:class:`SkelUnetSkeletonizer` thresholds the network's probabilities (``companion.skeleton.inference``),
joins the pieces of each free region (``companion.skeleton.join``) and gives free space wider than the
model was trained on the Zhang-Suen skeleton instead. No torch: the architectures are in
``companion.skeleton.arch``, the torch model (training) in ``companion.learning.model``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from companion.errors import InputError
from companion.maps.grid import PAPER_RESOLUTION_M
from companion.maps.regions import SKELETON_CONNECTIVITY, free_regions
from companion.skeleton.base import check_free_mask, register_skeletonizer
from companion.skeleton.classic import zhang_suen
from companion.skeleton.features import CLIP_CELLS, wall_distance_cells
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


# The validity range: a model's export records the largest chessboard distance from a free cell to the
# nearest wall in its training maps (``max_wall_distance_cells`` in its metadata: 25 cells, 3.1 m, for
# the two dungeon-trained shipped models, where 99 % of maps stay under 19; 32 for skelunet-indoor, whose
# house rooms span the map). Free space wider than that is outside what the network has seen: it
# extrapolates there (blobs in large halls), so the runtime skeletonizer gives such regions the Zhang-Suen
# skeleton, the network's own target, instead.
RANGE_FROM_MODEL = "model"


class SkelUnetSkeletonizer:
    """The ``"skelunet"`` skeletonizer: the shipped ONNX model run by onnxruntime.

    ``skeletonize(free)``: bool (H, W), True = free, at 0.125 m/cell → bool (H, W) skeleton ⊂ free.
    ``resolution_m`` is the model's working scale: the roadmap builder resamples other maps to it.
    Free regions with a cell farther than ``max_wall_distance_cells`` (chessboard) from every wall are
    outside the network's training range and get the Zhang-Suen skeleton (``"model"``: the range the
    model's export records, none if it records none; ``None``: never); the last call's count of such
    regions is ``fallback_regions``. ``device``: where the network runs (``"auto"``: CUDA if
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
        if max_wall_distance_cells == RANGE_FROM_MODEL:
            recorded = self.runner.meta.get("max_wall_distance_cells")
            max_wall_distance_cells = None if recorded is None else int(recorded)
        elif max_wall_distance_cells is not None and (
            isinstance(max_wall_distance_cells, bool)
            or not isinstance(max_wall_distance_cells, int)
            or max_wall_distance_cells < 0
        ):
            raise InputError(
                f"max_wall_distance_cells must be a cell count >= 0, {RANGE_FROM_MODEL!r} or None, "
                f"got {max_wall_distance_cells!r}"
            )
        self.max_wall_distance_cells: int | None = max_wall_distance_cells

    def probability(self, free: np.ndarray) -> np.ndarray:
        """Skeleton probability, float32 (H, W) in [0, 1]."""
        return self.runner.probability(check_free_mask(free))

    def skeletonize(self, free: np.ndarray) -> np.ndarray:
        """Cells with probability >= ``threshold``; with ``join``, one piece per free region
        (``join.join_fragments``), as the Zhang-Suen target has; too-wide regions: Zhang-Suen. The network
        runs only around the regions in range (not at all if there are none); the join sees probability 0
        in the too-wide regions (their Zhang-Suen skeleton is one piece per region, so it does not join
        there in practice)."""
        free = check_free_mask(free)
        planes = self.runner.input_planes(free)
        wide = self._too_wide(free, self.runner.wall_distance_of_input(planes, free.shape))
        within = None if wide is None else free & ~wide[0]
        prob = self.runner.probability_of_input(planes, free.shape, within=within)
        skel = (prob >= self.threshold) & free
        self.fallback_regions = 0
        if wide is not None:
            wide_mask, self.fallback_regions = wide
            skel[wide_mask] = zhang_suen(free & wide_mask)[wide_mask]
        return join_fragments(skel, prob, free) if self.join else skel

    def _too_wide(self, free: np.ndarray, dist: np.ndarray | None = None) -> tuple[np.ndarray, int] | None:
        """(cells of the free regions wider than the training range, their count), or None if none is.
        ``dist``: the cells' wall distances as the network's input plane holds them (clipped at
        ``CLIP_CELLS``), used where the range lies below the clip; else a distance transform of its own."""
        limit = self.max_wall_distance_cells
        if limit is None:
            return None
        if dist is None or limit >= CLIP_CELLS:
            dist = wall_distance_cells(free)  # outside the map is wall, as for Zhang-Suen
        beyond = dist > limit
        if not beyond.any():
            return None
        # Regions as the Zhang-Suen target counts them (8-connected, companion.maps.regions).
        labels, n = free_regions(free, connectivity=SKELETON_CONNECTIVITY)
        too_wide = np.zeros(n + 1, dtype=bool)  # a region is too wide where any of its cells is
        too_wide[labels[beyond]] = True
        too_wide[0] = False
        return too_wide[labels], int(too_wide.sum())


register_skeletonizer("skelunet", SkelUnetSkeletonizer)
