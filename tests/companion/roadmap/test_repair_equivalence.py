"""Repair against the implementation it replaced (kept below as the reference, breadth-first grid bridges in
pure Python): on fresh dungeons, indoor maps and the shared ROS and MovingAI maps, with skeletons broken at
random, the repaired roadmap has one component per free region that holds a vertex, every added vertex is
free, every grid-bridge step is an 8-neighbour step without corner cutting, every added edge is collision-
free, queries succeed exactly where the reference's do, and the grid bridges are not longer."""

from __future__ import annotations

from collections import deque

import numpy as np
from scipy import ndimage
from scipy.cluster.hierarchy import DisjointSet
from scipy.spatial import cKDTree

from companion.errors import NoPathError
from companion.maps.dungeon import generate_dungeons
from companion.maps.grid import OccupancyGrid
from companion.maps.indoor import generate_indoor_maps
from companion.maps.io import load_map
from companion.maps.maze import generate_maze
from companion.maps.regions import PATH_CONNECTIVITY, free_regions, sample_queries
from companion.roadmap.collision import segments_collide
from companion.roadmap.components import component_ids
from companion.roadmap.graph import Roadmap, knn_edges
from companion.roadmap.repair import repair_roadmap
from companion.skeleton.classic import zhang_suen
from tests.shared_data import SHARED_DATA

_NEIGHBOURS_8 = ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))


def reference_repair(free, labels, vertices_rc, edges):
    """The repair this project shipped before the compiled kernel (union-find swapped for scipy's)."""
    occupied = ~free
    v_arr = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    e_arr = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    report = {"seeded_regions": 0, "straight_bridges": 0, "grid_bridges": 0, "grid_bridge_vertices": 0}
    n_regions = int(labels.max()) if labels.size else 0
    region_of = labels[v_arr[:, 0], v_arr[:, 1]]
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
    pairs = np.unique(region_of.astype(np.int64) * (len(v_arr) + 1) + comp)
    regions, per_region = np.unique(pairs // (len(v_arr) + 1), return_counts=True)
    broken = regions[per_region > 1]
    if broken.size == 0:
        return v_arr, e_arr, report
    verts = [(int(r), int(c)) for r, c in v_arr.tolist()]
    uf = DisjointSet(range(len(v_arr)))
    for a, b in e_arr.tolist():
        uf.merge(a, b)
    new_edges = []
    vertex_of = {cell: i for i, cell in enumerate(verts)}
    xy = v_arr[:, ::-1].astype(np.float64)
    for region in broken.tolist():
        idx = np.flatnonzero(region_of == region)
        kk = min(9, idx.size)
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
            if uf.merge(a, b):
                new_edges.append((min(a, b), max(a, b)))
                report["straight_bridges"] += 1
        while True:
            roots = {uf[int(i)] for i in idx}
            if len(roots) <= 1:
                break
            root = uf[int(idx[0])]
            path = _reference_grid_bridge(free, v_arr, idx, [uf[int(i)] == root for i in idx])
            if path is None:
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
                    uf.add(cell_vertex)
                    report["grid_bridge_vertices"] += 1
                new_edges.append((min(prev, cell_vertex), max(prev, cell_vertex)))
                uf.merge(prev, cell_vertex)
                prev = cell_vertex
            report["grid_bridges"] += 1
            if len(verts) != len(v_arr):
                v_arr = np.asarray(verts, dtype=np.int64)
                comp = np.concatenate([comp, np.full(len(v_arr) - len(comp), -1)])
                region_of = np.concatenate([region_of, np.full(len(v_arr) - len(region_of), region)])
                idx = np.flatnonzero(region_of == region)
    all_edges = np.concatenate([e_arr, np.asarray(new_edges, dtype=np.int64).reshape(-1, 2)])
    return np.asarray(verts, dtype=np.int64).reshape(-1, 2), np.unique(all_edges, axis=0), report


def _reference_grid_bridge(free, v_arr, idx, in_group):
    h, w = free.shape
    target = {}
    parent = {}
    queue = deque()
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
                cur = (r, c)
                while cur is not None:
                    cells.append(cur)
                    cur = parent[cur]
                return cells[::-1], target[(nr, nc)]
            queue.append((nr, nc))
    return None


def _maps() -> list[tuple[str, OccupancyGrid]]:
    out = [
        (f"dungeon-{i}", OccupancyGrid.from_obstacles(m))
        for i, m in enumerate(generate_dungeons(10, seed=71)[0])
    ]
    out += [
        (f"indoor-{i}", OccupancyGrid.from_obstacles(m))
        for i, m in enumerate(generate_indoor_maps(14, seed=72)[0])
    ]
    for p in sorted((SHARED_DATA / "ros_maps").glob("*/*.yaml")) + sorted(
        (SHARED_DATA / "movingai").glob("*.map")
    ):
        out.append((p.stem, load_map(p)))
    return out


MAPS = _maps()


def _grid_bridge_length(v: np.ndarray, e: np.ndarray, n_before: int) -> float:
    touching = e[(e >= n_before).any(axis=1)]
    return float(np.hypot(*(v[touching[:, 0]] - v[touching[:, 1]]).T.astype(float)).sum())


def _one_component_per_region(v: np.ndarray, e: np.ndarray, labels: np.ndarray) -> bool:
    comp = component_ids(len(v), e)
    region = labels[v[:, 0], v[:, 1]]
    return len(set(zip(region.tolist(), comp.tolist(), strict=True))) == len(set(region.tolist()))


def _answers(grid: OccupancyGrid, v: np.ndarray, e: np.ndarray, queries) -> list[bool]:
    rm = Roadmap(grid, v, e, method="test")
    out = []
    for s, g in queries:
        try:
            rm.query(s, g)
            out.append(True)
        except NoPathError:
            out.append(False)
    return out


def _check_case(where: str, grid: OccupancyGrid, labels: np.ndarray, v, e, queries) -> tuple[float, float]:
    """Repair both ways; check the invariants and answers. Returns (new, reference) grid-bridge lengths."""
    free = grid.free
    vn, en, report = repair_roadmap(free, labels, v, e)
    vo, eo, _ = reference_repair(free, labels, v, e)
    assert np.array_equal(vn[: len(v)], v), where  # old vertices keep their indices
    assert _one_component_per_region(vn, en, labels), where
    assert _one_component_per_region(vo, eo, labels), where
    assert free[vn[:, 0], vn[:, 1]].all(), where
    added = np.array(sorted(set(map(tuple, en.tolist())) - set(map(tuple, e.tolist()))), dtype=np.int64)
    added = added.reshape(-1, 2)
    pts = vn[:, ::-1]
    assert not segments_collide(grid.occupied, pts[added[:, 0]], pts[added[:, 1]]).any(), where
    n_before = len(v) + report["seeded_regions"]
    bridge = added[(added >= n_before).any(axis=1)]
    steps = vn[bridge[:, 1]] - vn[bridge[:, 0]]
    assert (np.abs(steps).max(axis=1) == 1).all(), where  # grid-bridge edges are 8-neighbour steps
    diag = bridge[(np.abs(steps) == 1).all(axis=1)]
    a, b = vn[diag[:, 0]], vn[diag[:, 1]]
    assert (free[a[:, 0], b[:, 1]] & free[b[:, 0], a[:, 1]]).all(), where  # no corner cut
    assert _answers(grid, vn, en, queries) == _answers(grid, vo, eo, queries), where
    got, ref = _grid_bridge_length(vn, en, n_before), _grid_bridge_length(vo, eo, n_before)
    assert got <= 1.02 * ref + 1e-9, f"{where}: grid bridges {got:.1f} cells, reference {ref:.1f}"
    return got, ref


def test_repair_matches_the_reference_on_many_maps() -> None:
    rng = np.random.default_rng(73)
    new_total = ref_total = 0.0
    cases = 0
    for name, grid in MAPS:
        free = grid.free
        labels, _ = free_regions(free, connectivity=PATH_CONNECTIVITY)
        skeleton = zhang_suen(free)
        queries = sample_queries(free, 12, rng)
        drops = (0.0, 0.5, 0.9) if free.size <= 64 * 64 * 4 else (0.0, 0.7)
        for drop in drops:
            v = np.argwhere(skeleton)
            v = v[rng.random(len(v)) >= drop]
            e = knn_edges(v, grid.occupied, 6)
            got, ref = _check_case(f"{name} drop {drop}", grid, labels, v, e, queries)
            new_total += got
            ref_total += ref
            cases += 1
    assert cases >= 90
    assert new_total <= ref_total + 1e-9, (new_total, ref_total)


def test_repair_of_a_skelunet_roadmap_on_a_fine_map() -> None:
    """The case that was slow: the network skeletonizes at 0.125 m, so on a 0.05 m map its cells are
    dotted and the roadmap needs grid bridges; a 600 x 300 indoor map at 0.05 m, as navigation2's depot."""
    import cv2

    from companion.roadmap.build import build_roadmap
    from companion.skeleton import get_skeletonizer

    tiles = generate_indoor_maps(8, seed=81)[0]
    coarse = np.block([list(tiles[:4]), list(tiles[4:])])
    fine = cv2.resize(coarse, (640, 320), interpolation=cv2.INTER_NEAREST)[:300, :600]
    grid = OccupancyGrid.from_obstacles(fine, resolution_m=0.05)
    rm = build_roadmap(grid, get_skeletonizer("skelunet"), repair=False)
    labels, _ = free_regions(grid.free, connectivity=PATH_CONNECTIVITY)
    queries = sample_queries(grid.free, 20, np.random.default_rng(82))
    got, ref = _check_case("skelunet 600x300", grid, labels, rm.vertices_rc, rm.edges, queries)
    assert ref > 0  # the case has grid bridges


def test_speck_seeds_are_the_transform_s(monkeypatch) -> None:
    """The compiled seeds of small free regions (specks, thousands on a scanned map) are the cells the
    OpenCV transform of their boxes picks (the first most open in raster order): on noisy maps with
    specks inside walls and on the map's edge, and on tiny maps that are all free."""
    import companion.roadmap.repair as repair_module
    from companion.maps.regions import region_boxes

    rng = np.random.default_rng(74)
    maps = []
    for _ in range(60):
        h, w = (int(x) for x in rng.integers(1, 90, 2))
        occupied = rng.random((h, w)) < rng.uniform(0.5, 0.97)  # mostly walls, free specks of 1-20 cells
        maps.append(~occupied)
    maps += [np.ones((h, w), dtype=bool) for h, w in ((1, 1), (1, 7), (3, 3), (8, 8), (5, 12))]
    specks = 0
    for free in maps:
        labels, n = free_regions(free, connectivity=PATH_CONNECTIVITY)
        if n == 0:
            continue
        regions = np.arange(1, n + 1)
        boxes = region_boxes(labels, n)
        got = repair_module._most_open_cells(free, labels, regions, boxes)
        monkeypatch.setattr(repair_module, "_SPECK_BOX_CELLS", -1)  # every region through OpenCV
        want = repair_module._most_open_cells(free, labels, regions, boxes)
        monkeypatch.undo()
        assert np.array_equal(got, want)
        assert (labels[got[:, 0], got[:, 1]] == regions).all()
        grown = (np.minimum(boxes[1:, 1] + 1, free.shape[0]) - np.maximum(boxes[1:, 0] - 1, 0)) * (
            np.minimum(boxes[1:, 3] + 1, free.shape[1]) - np.maximum(boxes[1:, 2] - 1, 0)
        )
        specks += int((grown <= repair_module._SPECK_BOX_CELLS).sum())
    assert specks > 2000


def test_a_corner_bridge_joins_a_diagonal_step_beside_a_wall() -> None:
    """Two vertices diagonal to each other beside a wall's corner (the segment grazes it): one vertex in
    the free cell beside both, two edge steps, nothing else."""
    occupied = np.zeros((5, 5), dtype=np.uint8)
    occupied[1, 2] = 1  # the corner the step (1, 1) -> (2, 2) grazes
    grid = OccupancyGrid.from_obstacles(occupied)
    labels, _ = free_regions(grid.free, connectivity=PATH_CONNECTIVITY)
    v = np.array([[0, 0], [1, 1], [2, 2], [3, 3]])
    e = np.array([[0, 1], [2, 3]])
    assert segments_collide(grid.occupied, v[[1]][:, ::-1], v[[2]][:, ::-1]).all()
    vn, en, report = repair_roadmap(grid.free, labels, v, e)
    assert vn[4:].tolist() == [[2, 1]]  # the free cell beside both (the other one is the wall)
    assert sorted(map(tuple, en.tolist())) == [(0, 1), (1, 4), (2, 3), (2, 4)]
    assert report["grid_bridges"] == report["grid_bridge_vertices"] == 1


def test_corner_bridges_on_mazes_and_random_maps(monkeypatch) -> None:
    """On mazes with 1- and 2-wide corridors and random-obstacle maps (thousands of skeleton breaks at
    wall corners), the corner bridges join what the grid searches alone would, with as many bridges and
    the same length within 0.1 %, and keep every invariant."""
    import companion.roadmap.repair as repair_module

    def no_corners(free, vertex_at, cells, ids, vertex_label, names, parent, size, next_id):
        return np.zeros((0, 2), dtype=np.int64), np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64)

    rng = np.random.default_rng(75)
    grids = [
        generate_maze(64, 1, rng),
        generate_maze(96, 2, rng),
        (rng.random((64, 64)) < 0.3).astype(np.uint8),
    ]
    corners = 0
    for occupied in grids:
        grid = OccupancyGrid.from_obstacles(occupied)
        labels, _ = free_regions(grid.free, connectivity=PATH_CONNECTIVITY)
        v = np.argwhere(zhang_suen(grid.free))
        e = knn_edges(v, grid.occupied, 6)
        queries = sample_queries(grid.free, 12, rng)
        got, ref = _check_case("corners", grid, labels, v, e, queries)  # the invariants, the reference
        vn, en, report = repair_roadmap(grid.free, labels, v, e)
        with monkeypatch.context() as m:
            m.setattr(repair_module, "_corner_bridges", no_corners)
            vg, eg, report_grid = repair_roadmap(grid.free, labels, v, e)
        assert report["grid_bridges"] == report_grid["grid_bridges"]
        n_before = len(v) + report["seeded_regions"]
        with_corners, grid_only = _grid_bridge_length(vn, en, n_before), _grid_bridge_length(vg, eg, n_before)
        assert with_corners <= 1.001 * grid_only, (with_corners, grid_only)
        corners += report["grid_bridges"]
    assert corners > 300
