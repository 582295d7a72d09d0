"""BUILD_GRAPH and the multi-query roadmap.

Every skeleton cell becomes a vertex; each vertex is joined to its k nearest neighbours (exact, ties to
the smaller index: :func:`companion.roadmap.nearby.knn_pairs`), and an edge is kept only if its segment
touches no occupied cell (the exact check of :mod:`companion.roadmap.collision`). The roadmap is built
once and answers many queries: start and goal are joined to the nearest vertex they can see, then A*
searches the graph with the Euclidean distance, an admissible heuristic because every edge weighs its
Euclidean length.

Coordinates: vertices are cells (row, col); lengths are in cells (multiply by the grid's resolution_m).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from companion.errors import InputError, MapFormatError, NoPathError
from companion.maps.grid import OccupancyGrid
from companion.maps.gridpaths import nearest_path
from companion.maps.regions import PATH_CONNECTIVITY, free_regions
from companion.roadmap.collision import cell_segments_collide, first_free_segment
from companion.roadmap.components import component_ids
from companion.roadmap.costs import edge_clearance_px
from companion.roadmap.nearby import VertexBuckets, knn_pairs
from companion.roadmap.search import RoadmapSearch, astar_lists

if TYPE_CHECKING:
    import networkx as nx
    from scipy.spatial import cKDTree
    from shapely.geometry import Polygon

__all__ = ["Roadmap", "RoadmapPath", "knn_edges", "check_query", "DEFAULT_K"]

DEFAULT_K = 6
_BRUTE_FORCE_MAX_VERTICES = 1024


def knn_edges(
    vertices_rc: np.ndarray, occupied: np.ndarray, k: int, neighbours: np.ndarray | None = None
) -> np.ndarray:
    """Join every vertex to its k nearest neighbours where the segment is collision-free.

    ``neighbours``: the vertices' ``nearest_others`` for k or more, where the caller has them.
    Returns edges int64 (E, 2) with i < j, sorted.
    """
    if k < 1:
        raise InputError(f"k must be at least 1, got {k}")
    n = vertices_rc.shape[0]
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    lo, hi = knn_pairs(vertices_rc, k, neighbours)
    ok = ~cell_segments_collide(occupied, vertices_rc, lo, hi)
    return np.stack([lo[ok], hi[ok]], axis=1)


def check_query(
    grid: OccupancyGrid, labels: np.ndarray, start_rc: tuple[int, int], goal_rc: tuple[int, int]
) -> tuple[tuple[int, int], tuple[int, int]]:
    """Validate a query's cells: on the map (else InputError), free and in one free region (else
    NoPathError with the reason). ``labels``: the grid's free regions, 4-connected
    (``companion.maps.regions``, :data:`PATH_CONNECTIVITY`). Returns the cells as int tuples."""
    cells = []
    h, w = grid.shape
    for cell, what in ((start_rc, "start"), (goal_rc, "goal")):
        r, c = int(cell[0]), int(cell[1])
        if not (0 <= r < h and 0 <= c < w):
            raise InputError(f"{what} X,Y = {c},{r} lies outside the {w}x{h} map")
        if not grid.free[r, c]:
            raise NoPathError(f"{what} {c},{r} lies in an obstacle or unknown cell")
        cells.append((r, c))
    s, g = cells
    if labels[s] != labels[g]:
        raise NoPathError(f"start {s[1]},{s[0]} and goal {g[1]},{g[0]} lie in different free regions")
    return s, g


@dataclass(frozen=True)
class RoadmapPath:
    """A planned path: ``path_rc`` float (N, 2) cell (row, col) points, ``length_px`` its length in cells."""

    path_rc: np.ndarray
    length_px: float
    vertex_ids: tuple[int, ...]
    timings_ms: dict[str, float] = field(default_factory=dict)


class Roadmap:
    """A built roadmap over one occupancy grid; answers queries with :meth:`query`.

    Parameters
    ----------
    grid : OccupancyGrid
    vertices_rc : ndarray of int, shape (V, 2)
    edges : ndarray of int, shape (E, 2)
    method : str
        The skeletonizer or sampler that produced the vertices.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        vertices_rc: np.ndarray,
        edges: np.ndarray,
        *,
        method: str,
        skeleton: np.ndarray | None = None,
        timings_ms: dict[str, float] | None = None,
        repair_report: dict[str, int] | None = None,
        region_labels: tuple[np.ndarray, int] | None = None,
        robot_radius_m: float = 0.0,
    ) -> None:
        self.grid = grid
        # The disc the roadmap was built for; ``grid`` is then its configuration space (roadmap.cspace).
        self.robot_radius_m = float(robot_radius_m)
        self.vertices_rc = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
        self.edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        self.method = method
        self.skeleton = skeleton
        self.timings_ms = dict(timings_ms or {})
        self.repair_report = dict(repair_report or {})
        self._occupied = grid.occupied
        self._labels, self.region_count = (
            free_regions(grid.free, connectivity=PATH_CONNECTIVITY)
            if region_labels is None
            else region_labels
        )
        self.vertex_region = (
            self._labels[self.vertices_rc[:, 0], self.vertices_rc[:, 1]]
            if len(self.vertices_rc)
            else np.zeros(0, dtype=np.int32)
        )
        self._xy = self.vertices_rc[:, ::-1].astype(np.float64)
        self._xy_int = np.ascontiguousarray(self.vertices_rc[:, ::-1])

    @cached_property
    def _buckets(self) -> VertexBuckets:
        """The vertices binned for the query's nearest-vertex look-up on large roadmaps (first use)."""
        return VertexBuckets(self.vertices_rc)

    @cached_property
    def _kdtree(self) -> cKDTree:
        """A KD-tree of the vertices for the query's wider look-ups, when none of the nearest is visible
        (built on first use; scipy.spatial is imported then, a quarter second that most runs never pay)."""
        from scipy.spatial import cKDTree

        return cKDTree(self.vertices_rc)

    # ----------------------------------------------------------------------------------------------
    @cached_property
    def _adjacency(self) -> tuple[list[int], list[int], list[float]]:
        """CSR adjacency as plain lists (indptr, neighbour, length) for the pure-Python reference A*
        (:meth:`_astar`), built on its first use."""
        n = len(self.vertices_rc)
        src = np.concatenate([self.edges[:, 0], self.edges[:, 1]])
        dst = np.concatenate([self.edges[:, 1], self.edges[:, 0]])
        order = np.argsort(src, kind="stable")
        src, dst = src[order], dst[order]
        d = self.vertices_rc[src] - self.vertices_rc[dst]
        indptr = np.searchsorted(src, np.arange(n + 1))
        return indptr.tolist(), dst.tolist(), np.hypot(d[:, 0], d[:, 1]).tolist()

    @cached_property
    def search(self) -> RoadmapSearch:
        """The graph as a compiled-search kernel (:mod:`companion.roadmap.search`), built on first use; edge
        clearances for ``clearance_weight`` > 0 are computed on the first such query."""
        lengths = np.hypot(*(self.vertices_rc[self.edges[:, 0]] - self.vertices_rc[self.edges[:, 1]]).T)
        return RoadmapSearch(
            self.vertex_count,
            self.edges,
            lengths.astype(np.float64),
            edge_clearance=lambda: edge_clearance_px(self.grid.free, self.vertices_rc, self.edges),
            vertices_xy=self._xy,
        )

    @cached_property
    def obstacles(self) -> list[Polygon]:
        """The obstacles as exact polygons (SEEK_CORNERS + CONNECT_POLYGON, image frame, cells), traced on
        first use: the edge check works on the grid itself, so a build does not need them (nor a plan
        the import of shapely)."""
        from companion.roadmap.polygons import obstacle_polygons

        return obstacle_polygons(self._occupied)

    @property
    def vertex_count(self) -> int:
        return int(len(self.vertices_rc))

    @property
    def edge_count(self) -> int:
        return int(len(self.edges))

    def component_labels(self) -> np.ndarray:
        """A component id per vertex, int (V,): equal ids = connected."""
        return component_ids(self.vertex_count, self.edges)

    def to_networkx(self, grid: OccupancyGrid | None = None) -> nx.Graph:
        """This roadmap as a ``networkx.Graph``: nodes with (row, col) and metres, edges with length and
        clearance in cells and metres (:func:`companion.roadmap.export.roadmap_to_networkx`; ``grid``: the
        map as drawn, for the clearances, default this roadmap's own grid; networkx is imported here, not
        with the planner)."""
        from companion.roadmap.export import roadmap_to_networkx

        return roadmap_to_networkx(self, grid)

    # ----------------------------------------------------------------------------------------------
    def query(
        self, start_rc: tuple[int, int], goal_rc: tuple[int, int], *, clearance_weight: float = 0.0
    ) -> RoadmapPath:
        """Plan from cell ``start_rc`` to cell ``goal_rc`` (row, col) on this roadmap.

        ``clearance_weight`` W ≥ 0 trades length for clearance (:mod:`companion.roadmap.costs`): 0 gives
        the shortest path on the roadmap.

        Raises
        ------
        InputError
            A cell outside the map.
        NoPathError
            Start or goal in an obstacle, in different free regions, or not joined by the roadmap.
        """
        t0 = time.perf_counter()
        s, g = check_query(self.grid, self._labels, start_rc, goal_rc)
        rs = rg = int(self._labels[s])
        if s == g:
            return RoadmapPath(np.array([s], dtype=float), 0.0, (), {"connect": _ms(t0), "search": 0.0})
        s_v, s_lead = self._join(s, rs, "start")
        g_v, g_lead = self._join(g, rg, "goal")
        t1 = time.perf_counter()
        chain = self.search.path(s_v, g_v, clearance_weight=clearance_weight).chain
        t2 = time.perf_counter()
        pts = np.concatenate(
            [
                np.asarray(s_lead).reshape(-1, 2),
                self.vertices_rc[chain],
                np.asarray(g_lead[::-1]).reshape(-1, 2),
            ]
        )
        keep = np.ones(len(pts), dtype=bool)
        keep[1:] = (pts[1:] != pts[:-1]).any(axis=1)  # a query point that is itself a vertex appears twice
        path = pts[keep].astype(float)
        length = float(np.hypot(*np.diff(path, axis=0).T).sum()) if len(path) > 1 else 0.0
        timings = {"connect": (t1 - t0) * 1e3, "search": (t2 - t1) * 1e3}
        return RoadmapPath(path, length, tuple(chain), timings)

    def _join(self, cell: tuple[int, int], region: int, what: str) -> tuple[int, list[tuple[int, int]]]:
        """The vertex a query point joins: the nearest visible one of its region, or, when it sees none,
        the nearest one reached by a grid path. Returns (vertex, leading points from the cell)."""
        if self.vertex_count == 0:
            raise NoPathError(f"the roadmap has no vertex in the free region of the {what}")
        xy = (cell[1], cell[0])
        # The nearest few are checked first (usually the first is visible), then a larger neighbourhood. On
        # small roadmaps a brute-force distance; on large ones the compiled bucket search (the KD-tree's
        # call from Python costs ~22 µs, most of a query; ties there: the smaller vertex index).
        kk = min(4, self.vertex_count)
        if self.vertex_count <= _BRUTE_FORCE_MAX_VERTICES:
            d2 = (self.vertices_rc[:, 0] - cell[0]) ** 2 + (self.vertices_rc[:, 1] - cell[1]) ** 2
            near = np.argpartition(d2, kk - 1)[:kk] if kk < self.vertex_count else np.arange(kk)
            near = near[np.argsort(d2[near], kind="stable")]
        else:
            near = self._buckets.nearest(cell, kk)
        near = near[self.vertex_region[near] == region]
        if near.size:
            first = first_free_segment(self._occupied, xy, self._xy_int[near])
            if first >= 0:
                return int(near[first]), [cell]
        k = 32
        total = self.vertex_count
        while True:
            kk = min(k, total)
            _, idx = self._kdtree.query([cell], k=kk)
            idx = np.atleast_1d(idx.reshape(-1))
            idx = idx[self.vertex_region[idx] == region]
            if idx.size:
                first = first_free_segment(self._occupied, xy, self._xy_int[idx])
                if first >= 0:
                    return int(idx[first]), [cell]
            if kk == total:
                break
            k *= 4
        # Nobody in sight: walk the grid to the nearest vertex of the region.
        in_region = np.flatnonzero(self.vertex_region == region)
        if in_region.size == 0:
            raise NoPathError(f"the roadmap has no vertex in the free region of the {what}")
        # The nearest by grid path (8-connected, no corner cutting), one compiled multi-target search.
        found = nearest_path(self._labels == region, cell, self.vertices_rc[in_region])
        if found is None:  # cannot happen: the region's vertices lie in the region
            raise NoPathError(f"no grid path from the {what} to the roadmap")
        grid_path, nearest = found
        return int(in_region[nearest]), [(int(r), int(c)) for r, c in grid_path[:-1].tolist()]

    def _astar(self, s: int, g: int) -> tuple[list[int], float]:
        """The pure-Python A* from vertex s to vertex g on this roadmap's lengths (the reference the search
        kernel is tested against). Returns (vertex chain, length in cells)."""
        found = astar_lists(*self._adjacency, self._xy, s, g)
        if found is None:
            raise NoPathError("the roadmap does not join start and goal (its components are not repaired)")
        return found

    # ----------------------------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write the roadmap (grid included) to a compressed ``.npz`` file."""
        np.savez_compressed(
            Path(path),
            format=np.array("skelnav-roadmap-1"),
            free=self.grid.free,
            resolution_m=np.array(self.grid.resolution_m),
            origin_m=np.array(self.grid.origin_m),
            vertices_rc=self.vertices_rc,
            edges=self.edges,
            method=np.array(self.method),
            robot_radius_m=np.array(self.robot_radius_m),
        )

    @classmethod
    def load(cls, path: str | Path) -> Roadmap:
        """Read a roadmap written by :meth:`save`."""
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                if str(data["format"]) != "skelnav-roadmap-1":
                    raise MapFormatError(f"{path}: not a SkelNav roadmap file")
                grid = OccupancyGrid(
                    free=data["free"].astype(bool),
                    resolution_m=float(data["resolution_m"]),
                    origin_m=(float(data["origin_m"][0]), float(data["origin_m"][1])),
                )
                # files from before the robot radius was recorded were built for a point
                radius = float(data["robot_radius_m"]) if "robot_radius_m" in data.files else 0.0
                return cls(
                    grid,
                    data["vertices_rc"],
                    data["edges"],
                    method=str(data["method"]),
                    robot_radius_m=radius,
                )
        except (OSError, KeyError, ValueError) as exc:
            if isinstance(exc, MapFormatError):
                raise
            raise MapFormatError(f"{path}: cannot read roadmap ({exc})") from None


def _ms(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e3
