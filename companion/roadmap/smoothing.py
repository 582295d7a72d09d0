"""Optional shortcut smoothing that keeps a minimum clearance (reported apart from the paper's method).

Greedy: from each kept point, jump to the farthest later point whose straight segment keeps the clearance:
every cell the segment touches (the exact supercover of :mod:`companion.roadmap.collision`) lies at least
``min_clearance_px`` from the nearest obstacle cell, centre to centre, the way the paper's "distance to
closest obstacle" metric counts. Where no shortcut keeps it (a narrow door, a start next to a wall), the
original path's next point is kept, so the result never runs closer than the original did.
"""

from __future__ import annotations

import numpy as np

from companion.roadmap.collision import segments_collide
from companion.roadmap.simplify import clearance_field_px

__all__ = ["shortcut_smooth"]


def shortcut_smooth(free: np.ndarray, path_rc: np.ndarray, *, min_clearance_px: float) -> np.ndarray:
    """Shortcut ``path_rc`` (float (N, 2) integer cells) keeping ``min_clearance_px``; returns (M, 2)."""
    path = np.asarray(path_rc, dtype=float).reshape(-1, 2)
    if len(path) <= 2:
        return path
    if min_clearance_px < 0:
        raise ValueError(f"min_clearance_px must be >= 0, got {min_clearance_px}")
    blocked = (clearance_field_px(free) < min_clearance_px) | ~free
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
