"""Roadmap repair, beyond the paper: a learned skeleton breaks, so join what it broke.

Wherever a free region holds more than one roadmap component, the components are joined: first by the
shortest collision-free straight bridges between their vertices (Kruskal over candidate pairs from a KD-tree,
shortest first), then, for components that no straight segment can join (around a corner), by a grid path
from one component to the nearest other, whose cells become vertices. A free region without any vertex gets
one at its most open cell (the maximum of the distance transform). Afterwards every free region holds
exactly one component, so every query whose start and goal share a free region has a path.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from companion.roadmap.collision import segments_collide
from companion.roadmap.components import UnionFind, component_ids

__all__ = ["repair_roadmap"]

_CANDIDATES_PER_VERTEX = 8
_NEIGHBOURS_8 = ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))


def repair_roadmap(
    free: np.ndarray, labels: np.ndarray, vertices_rc: np.ndarray, edges: np.ndarray
) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
    """Join the roadmap's components within each free region.

    Parameters
    ----------
    free : bool (H, W)
    labels : int (H, W)
        4-connected free-region labels, 0 = not free.
    vertices_rc : int (V, 2)
    edges : int (E, 2)

    Returns
    -------
    vertices_rc, edges, report
        The repaired graph (old vertices keep their indices) and counts of what was added.
    """
    occupied = ~free
    v_arr = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    e_arr = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    report = {"seeded_regions": 0, "straight_bridges": 0, "grid_bridges": 0, "grid_bridge_vertices": 0}
    n_regions = int(labels.max()) if labels.size else 0
    region_of = labels[v_arr[:, 0], v_arr[:, 1]]
    # Free regions with no vertex at all get one at their most open cell.
    present = np.zeros(n_regions + 1, dtype=bool)
    present[region_of] = True
    missing = np.flatnonzero(~present[1:]) + 1
    if missing.size:
        dist = ndimage.distance_transform_edt(free)
        best = np.asarray(ndimage.maximum_position(dist, labels, missing), dtype=np.int64).reshape(-1, 2)
        v_arr = np.concatenate([v_arr, best])
        region_of = labels[v_arr[:, 0], v_arr[:, 1]]
        report["seeded_regions"] = int(missing.size)
    comp = component_ids(len(v_arr), e_arr)
    # Regions whose vertices span several components.
    pairs = np.unique(region_of.astype(np.int64) * (len(v_arr) + 1) + comp)
    regions, per_region = np.unique(pairs // (len(v_arr) + 1), return_counts=True)
    broken = regions[per_region > 1]
    if broken.size == 0:
        return v_arr, e_arr, report
    verts = [(int(r), int(c)) for r, c in v_arr.tolist()]
    uf = UnionFind(len(v_arr))
    for a, b in e_arr.tolist():
        uf.union(a, b)
    new_edges: list[tuple[int, int]] = []
    vertex_of = {cell: i for i, cell in enumerate(verts)}
    xy = v_arr[:, ::-1].astype(np.float64)
    for region in broken.tolist():
        idx = np.flatnonzero(region_of == region)
        # Candidate straight bridges: each vertex to its nearest vertices of the region in other components.
        kk = min(_CANDIDATES_PER_VERTEX + 1, idx.size)
        d, nb = cKDTree(v_arr[idx]).query(v_arr[idx], k=kk)
        src = np.repeat(idx, kk)
        dst = idx[nb.reshape(-1)]
        dd = d.reshape(-1)
        cross = comp[src] != comp[dst]
        src, dst, dd = src[cross], dst[cross], dd[cross]
        order = np.argsort(dd, kind="stable")
        src, dst = src[order], dst[order]
        ok = ~segments_collide(occupied, xy[src], xy[dst]) if src.size else np.zeros(0, dtype=bool)
        for a, b in zip(src[ok].tolist(), dst[ok].tolist(), strict=True):
            if uf.union(a, b):
                new_edges.append((min(a, b), max(a, b)))
                report["straight_bridges"] += 1
        # What straight segments could not join: grid paths, nearest other component first.
        while True:
            roots = {uf.find(int(i)) for i in idx}
            if len(roots) <= 1:
                break
            root = uf.find(int(idx[0]))
            path = _grid_bridge(free, v_arr, idx, [uf.find(int(i)) == root for i in idx])
            if path is None:  # cannot happen inside one 4-connected region; stop rather than loop
                break
            cells, hit_vertex = path
            prev = vertex_of[cells[0]]
            for cell in [*cells[1:], None]:
                if cell is None:
                    cell_vertex = hit_vertex
                elif cell in vertex_of:
                    cell_vertex = vertex_of[cell]
                else:
                    verts.append(cell)
                    cell_vertex = vertex_of[cell] = len(verts) - 1
                    uf.parent.append(cell_vertex)
                    report["grid_bridge_vertices"] += 1
                new_edges.append((min(prev, cell_vertex), max(prev, cell_vertex)))
                uf.union(prev, cell_vertex)
                prev = cell_vertex
            report["grid_bridges"] += 1
            if len(verts) != len(v_arr):
                v_arr = np.asarray(verts, dtype=np.int64)
                comp = np.concatenate([comp, np.full(len(v_arr) - len(comp), -1)])
                region_of = np.concatenate([region_of, np.full(len(v_arr) - len(region_of), region)])
                idx = np.flatnonzero(region_of == region)
    all_edges = np.concatenate([e_arr, np.asarray(new_edges, dtype=np.int64).reshape(-1, 2)])
    return np.asarray(verts, dtype=np.int64).reshape(-1, 2), np.unique(all_edges, axis=0), report


def _grid_bridge(
    free: np.ndarray, v_arr: np.ndarray, idx: np.ndarray, in_group: list[bool]
) -> tuple[list[tuple[int, int]], int] | None:
    """Breadth-first search over free cells (8-connected, no corner cutting) from the group's vertices to
    the nearest vertex outside it. Returns (cells from a group vertex to the cell before the hit vertex, the
    hit vertex index)."""
    h, w = free.shape
    target: dict[tuple[int, int], int] = {}
    parent: dict[tuple[int, int], tuple[int, int] | None] = {}
    queue: deque[tuple[int, int]] = deque()
    for i, member in zip(idx.tolist(), in_group, strict=True):
        cell = (int(v_arr[i, 0]), int(v_arr[i, 1]))
        if member:
            if cell not in parent:
                parent[cell] = None
                queue.append(cell)
        else:
            target[cell] = i
    while queue:
        r, c = queue.popleft()
        for dr, dc in _NEIGHBOURS_8:
            nr, nc = r + dr, c + dc
            if not (0 <= nr < h and 0 <= nc < w) or not free[nr, nc] or (nr, nc) in parent:
                continue
            if dr and dc and not (free[r + dr, c] and free[r, c + dc]):
                continue
            parent[(nr, nc)] = (r, c)
            if (nr, nc) in target:
                cells = []
                cur: tuple[int, int] | None = (r, c)
                while cur is not None:
                    cells.append(cur)
                    cur = parent[cur]
                return cells[::-1], target[(nr, nc)]
            queue.append((nr, nc))
    return None
