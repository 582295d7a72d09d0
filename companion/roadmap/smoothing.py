"""Optional shortcut smoothing that keeps a minimum clearance (reported apart from the paper's method).

Greedy: from each kept point, jump to the farthest later point whose straight segment keeps at least
``min_clearance_px`` from every obstacle (checked exactly against the obstacles grown by that radius).
Where the original path itself runs closer than that (a narrow door), the original points are kept.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from companion.roadmap.collision import segments_collide

__all__ = ["shortcut_smooth", "clearance_px"]


def clearance_px(free: np.ndarray) -> np.ndarray:
    """Distance (cells) from each free cell's centre to the nearest non-free cell's centre; 0 off free."""
    return np.asarray(ndimage.distance_transform_edt(free), dtype=float)


def shortcut_smooth(free: np.ndarray, path_rc: np.ndarray, *, min_clearance_px: float) -> np.ndarray:
    """Shortcut ``path_rc`` (float (N, 2) integer cells) keeping ``min_clearance_px``; returns (M, 2)."""
    path = np.asarray(path_rc, dtype=float).reshape(-1, 2)
    if len(path) <= 2:
        return path
    if min_clearance_px < 0:
        raise ValueError(f"min_clearance_px must be >= 0, got {min_clearance_px}")
    # A segment keeps the clearance if it touches no cell closer than the clearance to an obstacle.
    blocked = clearance_px(free) < min_clearance_px + 0.5 if min_clearance_px > 0 else ~free
    xy = path[:, ::-1]
    out = [0]
    i = 0
    n = len(path)
    while i < n - 1:
        cands = np.arange(n - 1, i + 1, -1)
        ok = ~segments_collide(blocked, np.repeat(xy[i : i + 1], cands.size, axis=0), xy[cands])
        j = int(cands[np.argmax(ok)]) if ok.any() else i + 1
        out.append(j)
        i = j
    return path[out]
