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
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from scipy import ndimage

from companion.errors import InputError

__all__ = ["free_regions", "PATH_CONNECTIVITY", "SKELETON_CONNECTIVITY"]

PATH_CONNECTIVITY: Literal[4] = 4  # what a path may cross: edge neighbours only
SKELETON_CONNECTIVITY: Literal[8] = 8  # how a skeleton (and its target) counts pieces and regions

_STRUCTURES = {4: ndimage.generate_binary_structure(2, 1), 8: ndimage.generate_binary_structure(2, 2)}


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
    structure = _STRUCTURES.get(connectivity)
    if structure is None:
        raise InputError(f"connectivity must be 4 or 8, got {connectivity!r}")
    labels, count = ndimage.label(np.asarray(free, dtype=bool), structure=structure)
    return labels.astype(np.int32, copy=False), int(count)
