"""MAPRM baseline: a medial-axis probabilistic roadmap (Wilmarth, Amato, Stiller 1999), on the grid.

Uniform free samples are retracted onto the medial axis of the free space: each sample climbs the
distance transform (away from its nearest obstacle) until it stops rising, then snaps to the nearest
medial-axis cell it can see. The retracted cells become the vertices of a k-NN roadmap with the same exact
edge check and repair as the skeleton roadmaps.
"""

from __future__ import annotations

import time

import numpy as np

from companion.errors import InputError
from companion.maps.grid import OccupancyGrid
from companion.roadmap.build import roadmap_from_vertices
from companion.roadmap.collision import segments_collide
from companion.roadmap.graph import DEFAULT_K, Roadmap

__all__ = ["maprm_vertices", "build_maprm"]

DEFAULT_SAMPLES = 400


def maprm_vertices(free: np.ndarray, n_samples: int, rng: np.random.Generator) -> np.ndarray:
    """Retract ``n_samples`` uniform free samples onto the medial axis; unique cells int (V, 2)."""
    # Imported here: scipy.spatial and scikit-image cost a fifth of a second, which a run of another planner
    # (the planners module imports this one) should not pay.
    from scipy import ndimage
    from scipy.spatial import cKDTree
    from skimage.morphology import medial_axis

    if n_samples < 1:
        raise InputError(f"the MAPRM sample count must be at least 1, got {n_samples}")
    free = np.asarray(free, dtype=bool)
    cells = np.argwhere(free)
    if cells.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    axis = np.asarray(medial_axis(free.copy(), rng=0), dtype=bool) & free
    dist = ndimage.distance_transform_edt(free)
    p = cells[rng.integers(0, len(cells), size=n_samples)].astype(np.int64)
    h, w = free.shape
    # Hill-climb the distance transform over the 8 neighbours, all samples at once.
    offsets = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)])
    active = ~axis[p[:, 0], p[:, 1]]
    for _ in range(h + w):
        if not active.any():
            break
        cand = p[active, None, :] + offsets[None, :, :]
        cand[..., 0] = np.clip(cand[..., 0], 0, h - 1)
        cand[..., 1] = np.clip(cand[..., 1], 0, w - 1)
        d = dist[cand[..., 0], cand[..., 1]]
        best = np.argmax(d, axis=1)
        step = cand[np.arange(len(cand)), best]
        rising = d[np.arange(len(cand)), best] > dist[p[active, 0], p[active, 1]]
        idx = np.flatnonzero(active)
        p[idx[rising]] = step[rising]
        still = rising & ~axis[step[:, 0], step[:, 1]]
        active[idx] = still
    # Snap to the nearest visible medial-axis cell.
    axis_cells = np.argwhere(axis)
    if len(axis_cells):
        kk = min(4, len(axis_cells))
        _, nb = cKDTree(axis_cells).query(p, k=kk)
        nb = nb.reshape(len(p), kk)
        snapped = p.copy()
        done = axis[p[:, 0], p[:, 1]]
        for j in range(kk):
            todo = np.flatnonzero(~done)
            if todo.size == 0:
                break
            target = axis_cells[nb[todo, j]]
            ok = ~segments_collide(~free, p[todo, ::-1].astype(float), target[:, ::-1].astype(float))
            snapped[todo[ok]] = target[ok]
            done[todo[ok]] = True
        p = snapped
    return np.unique(p, axis=0)


def build_maprm(
    grid: OccupancyGrid,
    *,
    n_samples: int = DEFAULT_SAMPLES,
    rng: np.random.Generator,
    k: int = DEFAULT_K,
    repair: bool = True,
) -> Roadmap:
    """The MAPRM roadmap of ``grid`` from ``n_samples`` retracted samples."""
    t = time.perf_counter()
    vertices = maprm_vertices(grid.free, n_samples, rng)
    timings = {"sampling": (time.perf_counter() - t) * 1e3}
    return roadmap_from_vertices(grid, vertices, method="maprm", k=k, repair=repair, timings_ms=timings)
