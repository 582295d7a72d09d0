"""Classic skeletonizers: Zhang-Suen thinning (scikit-image) and the medial axis (scikit-image).

The Zhang-Suen implementation is scikit-image's ``skeletonize(method="zhang")``: the paper's published
skeletons agree with it best (shared/DESIGN.md), so it is also the SkelUnet training target. The tests
check it against OpenCV's ``ximgproc.thinning(THINNING_ZHANGSUEN)`` and against a direct implementation
of the 1984 paper's two sub-iterations. scikit-image is imported on the first call (a tenth of a second
that a SkelUnet run whose regions are all in the network's range never pays).
"""

from __future__ import annotations

import numpy as np

from companion.skeleton.base import check_free_mask, register_skeletonizer

__all__ = ["ZhangSuenSkeletonizer", "MedialAxisSkeletonizer", "zhang_suen", "medial_axis_skeleton"]


def zhang_suen(free: np.ndarray) -> np.ndarray:
    """Zhang-Suen skeleton of the free space: bool (H, W) → bool (H, W), a subset of ``free``.

    The map border counts as obstacle (scikit-image pads with background), so free space that touches
    the image edge is thinned as if a wall stood just outside it.
    """
    from skimage.morphology import skeletonize

    free = check_free_mask(free)
    return np.asarray(skeletonize(free.copy(), method="zhang"), dtype=bool) & free


def medial_axis_skeleton(free: np.ndarray) -> np.ndarray:
    """Medial axis of the free space (scikit-image): bool (H, W) → bool (H, W), a subset of ``free``."""
    from skimage.morphology import medial_axis

    free = check_free_mask(free)
    return np.asarray(medial_axis(free.copy(), rng=0), dtype=bool) & free


class ZhangSuenSkeletonizer:
    name = "zhang-suen"

    def skeletonize(self, free: np.ndarray) -> np.ndarray:
        return zhang_suen(free)


class MedialAxisSkeletonizer:
    name = "medial-axis"

    def skeletonize(self, free: np.ndarray) -> np.ndarray:
        return medial_axis_skeleton(free)


register_skeletonizer("zhang-suen", ZhangSuenSkeletonizer)
register_skeletonizer("medial-axis", MedialAxisSkeletonizer)
