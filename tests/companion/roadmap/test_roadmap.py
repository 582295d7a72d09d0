import numpy as np
import pytest

from companion.errors import InputError, NoPathError
from companion.maps.dungeon import DungeonParams, generate_dungeons
from companion.maps.grid import OccupancyGrid
from companion.maps.regions import PATH_CONNECTIVITY, free_regions, sample_queries
from companion.roadmap.build import build_roadmap
from companion.roadmap.graph import Roadmap
from companion.skeleton import ZhangSuenSkeletonizer
from tests.companion.roadmap.supercover import walk_collides
from tests.shared_data import SHARED_DATA


class BrokenSkeleton:
    """A skeleton with holes punched in it, like a learned one that breaks."""

    name = "broken"

    def __init__(self, holes: int, seed: int) -> None:
        self.holes = holes
        self.rng = np.random.default_rng(seed)

    def skeletonize(self, free):
        sk = ZhangSuenSkeletonizer().skeletonize(free)
        cells = np.argwhere(sk)
        rr, cc = np.indices(sk.shape)
        for r, c in cells[self.rng.integers(0, len(cells), self.holes)]:
            sk[(rr - r) ** 2 + (cc - c) ** 2 <= 16] = False  # a gap wider than k = 6 neighbours can jump
        return sk


def _grids(n, seed, size=64):
    maps, _ = generate_dungeons(n, seed=seed, params=DungeonParams().scaled(size) if size != 64 else None)
    return [OccupancyGrid.from_obstacles(m) for m in maps]


def _assert_path_valid(grid, path_rc, start, goal):
    assert tuple(path_rc[0]) == start and tuple(path_rc[-1]) == goal
    assert grid.free[path_rc[:, 0].astype(int), path_rc[:, 1].astype(int)].all()
    for a, b in zip(path_rc[:-1], path_rc[1:], strict=True):
        assert not walk_collides(grid.occupied, (a[1], a[0]), (b[1], b[0]))


def test_every_edge_is_collision_free_and_vertices_are_skeleton_cells():
    for grid in _grids(6, seed=5):
        rm = build_roadmap(grid, ZhangSuenSkeletonizer(), repair=False)
        sk = np.argwhere(rm.skeleton)
        np.testing.assert_array_equal(rm.vertices_rc, sk)
        assert rm.edge_count > 0
        for i, j in rm.edges:
            (r0, c0), (r1, c1) = rm.vertices_rc[i], rm.vertices_rc[j]
            assert not walk_collides(grid.occupied, (c0, r0), (c1, r1))
        assert set(rm.timings_ms) == {"skeleton", "graph", "regions"}  # polygons: traced on first use only
        assert "obstacles" not in vars(rm)
        assert len(rm.obstacles) > 0 and rm.obstacles is rm.obstacles


def test_k_limits_degree():
    grid = _grids(1, seed=2)[0]
    rm = build_roadmap(grid, ZhangSuenSkeletonizer(), k=2, repair=False)
    rm6 = build_roadmap(grid, ZhangSuenSkeletonizer(), k=6, repair=False)
    assert rm.edge_count < rm6.edge_count
    assert rm6.edge_count <= 6 * rm6.vertex_count


def test_queries_valid_and_separate_regions_refused():
    rng = np.random.default_rng(0)
    checked_no_path = 0
    for grid in _grids(8, seed=9):
        rm = build_roadmap(grid, ZhangSuenSkeletonizer())
        labels, _ = free_regions(grid.free, connectivity=PATH_CONNECTIVITY)
        cells = np.argwhere(grid.free)
        for _ in range(15):
            s, g = (tuple(int(v) for v in cells[i]) for i in rng.integers(0, len(cells), 2))
            if labels[s] != labels[g]:
                with pytest.raises(NoPathError, match="different free regions"):
                    rm.query(s, g)
                checked_no_path += 1
                continue
            res = rm.query(s, g)
            _assert_path_valid(grid, res.path_rc, s, g)
            assert res.length_px >= np.hypot(s[0] - g[0], s[1] - g[1]) - 1e-9
    assert checked_no_path > 0


def test_repair_makes_every_same_region_query_succeed():
    rng = np.random.default_rng(1)
    broken_before = 0
    for i, grid in enumerate(_grids(10, seed=21)):
        sk = BrokenSkeleton(holes=5, seed=i)
        raw = build_roadmap(grid, sk, repair=False)
        comps = raw.component_labels()
        broken_before += len(np.unique(comps)) > raw.region_count
        sk = BrokenSkeleton(holes=5, seed=i)
        rm = build_roadmap(grid, sk, repair=True)
        # One component per free region after repair.
        comp = rm.component_labels()
        assert len(np.unique(comp)) == rm.region_count
        for s, g in sample_queries(grid.free, 20, rng):
            _assert_path_valid(grid, rm.query(s, g).path_rc, s, g)
        for a, b in rm.edges:
            (r0, c0), (r1, c1) = rm.vertices_rc[a], rm.vertices_rc[b]
            assert not walk_collides(grid.occupied, (c0, r0), (c1, r1))
    assert broken_before >= 5  # the damage was real


def test_repair_seeds_regions_without_vertices_and_bridges_around_corners():
    # An L-shaped corridor whose skeleton is reduced to its two far ends: no straight bridge exists.
    occ = np.ones((20, 20), dtype=bool)
    occ[2:5, 2:18] = False
    occ[2:18, 15:18] = False
    occ[10:12, 5:8] = False  # a second region without any skeleton cell

    class Ends:
        name = "ends"

        def skeletonize(self, free):
            sk = np.zeros_like(free)
            sk[3, 3] = sk[16, 16] = True
            return sk

    grid = OccupancyGrid(free=~occ)
    rm = build_roadmap(grid, Ends())
    assert rm.repair_report["seeded_regions"] == 1
    assert rm.repair_report["grid_bridges"] >= 1
    res = rm.query((3, 2), (17, 16))
    _assert_path_valid(grid, res.path_rc, (3, 2), (17, 16))
    res = rm.query((10, 5), (11, 7))
    _assert_path_valid(grid, res.path_rc, (10, 5), (11, 7))


def test_query_errors():
    grid = _grids(1, seed=4)[0]
    rm = build_roadmap(grid, ZhangSuenSkeletonizer())
    occ = tuple(int(v) for v in np.argwhere(~grid.free)[0])
    free = tuple(int(v) for v in np.argwhere(grid.free)[0])
    with pytest.raises(NoPathError, match="obstacle"):
        rm.query(occ, free)
    with pytest.raises(InputError, match="outside"):
        rm.query((64, 0), free)
    same = rm.query(free, free)
    assert same.length_px == 0 and len(same.path_rc) == 1


def test_save_load_round_trip(tmp_path):
    grid = _grids(1, seed=8)[0]
    rm = build_roadmap(grid, ZhangSuenSkeletonizer())
    rm.save(tmp_path / "rm.npz")
    back = Roadmap.load(tmp_path / "rm.npz")
    np.testing.assert_array_equal(back.vertices_rc, rm.vertices_rc)
    np.testing.assert_array_equal(back.edges, rm.edges)
    cells = np.argwhere(grid.free)
    s, g = tuple(cells[0]), tuple(cells[-1])
    try:
        a = rm.query(s, g)
    except NoPathError:
        with pytest.raises(NoPathError):
            back.query(s, g)
    else:
        np.testing.assert_array_equal(back.query(s, g).path_rc, a.path_rc)
    (tmp_path / "bad.npz").write_bytes(b"not a roadmap")
    with pytest.raises(InputError, match="cannot read roadmap"):
        Roadmap.load(tmp_path / "bad.npz")


def test_large_map_builds_and_queries():
    grid = _grids(1, seed=3, size=256)[0]
    rm = build_roadmap(grid, ZhangSuenSkeletonizer())
    for s, g in sample_queries(grid.free, 30, np.random.default_rng(2)):
        _assert_path_valid(grid, rm.query(s, g).path_rc, s, g)


def test_skeletonizer_with_its_own_scale_sees_a_resampled_map():
    from companion.maps.io import load_map

    class CoarseZhangSuen(ZhangSuenSkeletonizer):
        resolution_m = 0.125  # like the model: works at 8 cells per metre

    seen = []

    class Spy(CoarseZhangSuen):
        def skeletonize(self, free):
            seen.append(free.shape)
            return super().skeletonize(free)

    grid = load_map(SHARED_DATA / "ros_maps" / "turtlebot3_world" / "turtlebot3_world.yaml")
    assert grid.resolution_m == pytest.approx(0.05)
    rm = build_roadmap(grid, Spy())
    assert seen == [(154, 154)]  # 384 cells × 0.05 m = 19.2 m → ceil(19.2 / 0.125)
    assert grid.free[rm.vertices_rc[:, 0], rm.vertices_rc[:, 1]].all()
    labels, _ = free_regions(grid.free, connectivity=PATH_CONNECTIVITY)
    cells = np.argwhere(labels == np.argmax(np.bincount(labels.ravel())[1:]) + 1)
    rng = np.random.default_rng(0)
    for _ in range(10):
        s, g = (tuple(int(v) for v in cells[j]) for j in rng.integers(0, len(cells), 2))
        _assert_path_valid(grid, rm.query(s, g).path_rc, s, g)
