"""The query join's nearest-vertex look-up on large roadmaps (companion.roadmap.nearby) against brute
force, and the join it serves: a query on a roadmap of more than a thousand vertices joins a nearest
visible vertex."""

from __future__ import annotations

import numpy as np
import pytest

from companion.maps.grid import OccupancyGrid
from companion.roadmap import graph as graph_module
from companion.roadmap.build import roadmap_from_vertices
from companion.roadmap.collision import segments_collide
from companion.roadmap.nearby import BUCKET_CELLS, VertexBuckets


@pytest.mark.parametrize("seed", range(4))
def test_nearest_is_brute_force_with_ties_to_the_smaller_index(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(400):
        n = int(rng.integers(1, 300))
        span = int(rng.integers(1, 12 * BUCKET_CELLS))
        v = rng.integers(0, span, (n, 2)) + rng.integers(-50, 50, 2)  # duplicates and ties included
        buckets = VertexBuckets(v)
        for _ in range(4):
            q = tuple(int(x) for x in v.min(axis=0) + rng.integers(-40, span + 40, 2))
            k = int(rng.integers(1, 30))
            d2 = ((v - np.array(q)) ** 2).sum(axis=1)
            want = np.lexsort((np.arange(n), d2))[:k]
            assert np.array_equal(buckets.nearest(q, k), want)
    # A vertex of the next ring exactly as far as the bucket edge is from the query, with the smaller
    # index: the search must not stop at the edge.
    v = np.array([[0, BUCKET_CELLS], [0, BUCKET_CELLS - 10], [40, 0]])
    assert VertexBuckets(v).nearest((0, BUCKET_CELLS - 5), 1).tolist() == [0]
    with pytest.raises(ValueError, match="no vertices"):
        VertexBuckets(np.zeros((0, 2), dtype=int))


def test_a_large_roadmap_joins_a_nearest_visible_vertex() -> None:
    rng = np.random.default_rng(5)
    h, w = 120, 160
    free = rng.random((h, w)) >= 0.05
    grid = OccupancyGrid(free=free)
    cells = np.argwhere(free)
    vertices = cells[rng.choice(len(cells), 1500, replace=False)]
    assert len(vertices) > graph_module._BRUTE_FORCE_MAX_VERTICES
    rm = roadmap_from_vertices(grid, vertices, method="test", repair=False)
    checked = 0
    for cell in map(tuple, cells[rng.choice(len(cells), 200, replace=False)].tolist()):
        region = int(rm._labels[cell])
        v, lead = rm._join(cell, region, "start")
        if len(lead) != 1:
            continue  # no vertex in sight: the grid-path fallback
        # Among the four nearest vertices (the first look), no visible one of the region is nearer.
        d2 = ((rm.vertices_rc - np.array(cell)) ** 2).sum(axis=1)
        order = np.lexsort((np.arange(len(d2)), d2))[:4]
        xy = np.repeat([[cell[1], cell[0]]], len(order), axis=0)
        visible = ~segments_collide(grid.occupied, xy, rm.vertices_rc[order][:, ::-1])
        ok = order[visible & (rm.vertex_region[order] == region)]
        if ok.size:
            assert v == ok[0]
            checked += 1
    assert checked > 150
