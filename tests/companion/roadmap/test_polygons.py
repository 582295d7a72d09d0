import numpy as np
import shapely
from shapely.geometry import Point

from companion.maps.dungeon import generate_dungeons
from companion.roadmap.polygons import boundary_rings, obstacle_polygons


def _rasterize(polys, shape):
    union = shapely.union_all(polys)
    h, w = shape
    return np.array([[union.contains(Point(c, r)) for c in range(w)] for r in range(h)])


def test_ring_with_hole_is_one_polygon_with_one_hole():
    occ = np.zeros((7, 7), dtype=bool)
    occ[1:6, 1:6] = True
    occ[3, 3] = False
    polys = obstacle_polygons(occ)
    assert len(polys) == 1
    assert len(polys[0].interiors) == 1
    assert polys[0].area == 24
    assert sorted(map(tuple, np.asarray(polys[0].exterior.coords)[:-1].tolist())) == sorted(
        [(0.5, 0.5), (5.5, 0.5), (5.5, 5.5), (0.5, 5.5)]
    )


def test_corners_only_and_diagonal_touch_splits():
    occ = np.array([[1, 0], [0, 1]], dtype=bool)  # two cells touching at a corner
    rings = boundary_rings(occ)
    assert len(rings) == 2 and all(len(r) == 4 for r in rings)
    polys = obstacle_polygons(occ)
    assert len(polys) == 2 and all(p.is_valid and p.area == 1 for p in polys)


def test_random_grids_polygons_are_exactly_the_occupied_cells():
    rng = np.random.default_rng(3)
    for _ in range(60):
        occ = rng.random((14, 17)) < rng.uniform(0.2, 0.7)
        polys = obstacle_polygons(occ)
        assert all(p.is_valid for p in polys)
        assert abs(sum(p.area for p in polys) - occ.sum()) < 1e-9  # disjoint, exact cover
        np.testing.assert_array_equal(_rasterize(polys, occ.shape), occ)


def test_dungeon_holes_are_kept():
    maps, _ = generate_dungeons(20, seed=11)
    for m in maps:
        occ = m.astype(bool)
        polys = obstacle_polygons(occ)
        assert abs(shapely.union_all(polys).area - occ.sum()) < 1e-9
    assert obstacle_polygons(np.zeros((5, 5), bool)) == []
    full = obstacle_polygons(np.ones((4, 3), bool))
    assert len(full) == 1 and full[0].area == 12
