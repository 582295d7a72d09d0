"""Algorithm 1 end to end: skeleton → vertices, k-NN graph, repair → Roadmap (polygons: on first use)."""

from __future__ import annotations

import time

import numpy as np

from companion.errors import InputError
from companion.maps.grid import OccupancyGrid
from companion.maps.regions import PATH_CONNECTIVITY, free_regions
from companion.maps.resample import resample
from companion.roadmap.graph import DEFAULT_K, Roadmap, knn_edges
from companion.roadmap.nearby import nearest_others
from companion.roadmap.repair import REPAIR_CANDIDATES, repair_roadmap
from companion.skeleton.base import Skeletonizer

__all__ = ["build_roadmap", "roadmap_from_vertices"]


def build_roadmap(
    grid: OccupancyGrid,
    skeletonizer: Skeletonizer,
    *,
    k: int = DEFAULT_K,
    repair: bool = True,
) -> Roadmap:
    """Build the one-shot-sampling roadmap of ``grid`` with ``skeletonizer``.

    Parameters
    ----------
    grid : OccupancyGrid
    skeletonizer : Skeletonizer
        Its skeleton cells become the roadmap's vertices.
    k : int
        Neighbours per vertex (the paper's k = 6).
    repair : bool
        Join components that share a free region (:mod:`companion.roadmap.repair`).

    Returns
    -------
    Roadmap
        ``timings_ms`` holds the stages: skeleton, graph, regions (the free regions' labels, which
        repair and the queries use), repair. The obstacle polygons
        (``roadmap.obstacles``) are traced on first use only: the edge check works on the grid.
    """
    timings: dict[str, float] = {}
    t = time.perf_counter()
    skeleton = _skeleton_at_its_scale(grid, skeletonizer)
    timings["skeleton"] = _lap(t)
    return roadmap_from_vertices(
        grid,
        np.argwhere(skeleton),
        method=skeletonizer.name,
        k=k,
        repair=repair,
        skeleton=skeleton,
        timings_ms=timings,
    )


def _skeleton_at_its_scale(grid: OccupancyGrid, skeletonizer: Skeletonizer) -> np.ndarray:
    """The skeleton on ``grid``'s cells. A skeletonizer with a working scale (``resolution_m``, e.g. the
    model's 0.125 m/cell) sees the map resampled to that scale (conservatively: a coarse cell is free only if
    all it covers is free), and each of its skeleton cells maps back to the fine cell under its centre."""
    scale = getattr(skeletonizer, "resolution_m", None)
    if scale is None or abs(scale - grid.resolution_m) <= 1e-9 * scale:
        skeleton = np.asarray(skeletonizer.skeletonize(grid.free), dtype=bool)
        if skeleton.shape != grid.shape:
            raise InputError(
                f"skeletonizer {skeletonizer.name!r} returned shape {skeleton.shape}, map is {grid.shape}"
            )
        return skeleton & grid.free

    coarse = resample(grid, scale)
    coarse_skeleton = np.asarray(skeletonizer.skeletonize(coarse.free), dtype=bool) & coarse.free
    cells = np.argwhere(coarse_skeleton)
    px = grid.world_to_px(coarse.px_to_world(cells[:, ::-1].astype(float)))
    rc = np.floor(px[:, ::-1] + 0.5).astype(np.int64)
    h, w = grid.shape
    inside = (rc[:, 0] >= 0) & (rc[:, 0] < h) & (rc[:, 1] >= 0) & (rc[:, 1] < w)
    skeleton = np.zeros(grid.shape, dtype=bool)
    skeleton[rc[inside, 0], rc[inside, 1]] = True
    return skeleton & grid.free


def roadmap_from_vertices(
    grid: OccupancyGrid,
    vertices_rc: np.ndarray,
    *,
    method: str,
    k: int = DEFAULT_K,
    repair: bool = True,
    skeleton: np.ndarray | None = None,
    timings_ms: dict[str, float] | None = None,
) -> Roadmap:
    """The roadmap over given free vertices (int (V, 2) cells): k-NN graph, checked edges, repair."""
    timings = dict(timings_ms or {})
    vertices_rc = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    t = time.perf_counter()
    # One neighbour search for the graph and repair's candidate bridges (the graph's k nearest are the
    # first k of repair's).
    neighbours = nearest_others(vertices_rc, max(k, REPAIR_CANDIDATES) if repair else k)
    edges = knn_edges(vertices_rc, grid.occupied, k, neighbours)
    timings["graph"] = _lap(t)
    report: dict[str, int] = {}
    t = time.perf_counter()
    regions = free_regions(grid.free, connectivity=PATH_CONNECTIVITY)  # for repair and the queries
    timings["regions"] = _lap(t)
    if repair:
        t = time.perf_counter()
        vertices_rc, edges, report = repair_roadmap(
            grid.free, regions[0], vertices_rc, edges, neighbours=neighbours
        )
        timings["repair"] = _lap(t)
    return Roadmap(
        grid,
        vertices_rc,
        edges,
        method=method,
        skeleton=skeleton,
        timings_ms=timings,
        repair_report=report,
        region_labels=regions,
    )


def _lap(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e3
