"""The nearest-vertex look-ups of companion.roadmap.nearby against brute force: the query join's on large
roadmaps, and the join it serves (a query on a roadmap of more than a thousand vertices joins a nearest
visible vertex); every vertex's nearest others and the k-NN graph's pairs, on both of its paths (the
index image, the buckets)."""

from __future__ import annotations

import numpy as np
import pytest

from companion.maps.grid import OccupancyGrid
from companion.roadmap import graph as graph_module
from companion.roadmap import nearby
from companion.roadmap.build import roadmap_from_vertices
from companion.roadmap.collision import segments_collide
from companion.roadmap.nearby import BUCKET_CELLS, VertexBuckets, knn_pairs, nearest_others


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
    with pytest.raises(ValueError, match="side_cells"):
        VertexBuckets(v, 0)


def _brute_others(v: np.ndarray, k: int) -> np.ndarray:
    n = len(v)
    d2 = ((v[:, None, :] - v[None, :, :]) ** 2).sum(axis=2)
    np.fill_diagonal(d2, np.iinfo(np.int64).max)  # never a vertex itself
    index = np.broadcast_to(np.arange(n), d2.shape)
    return np.lexsort((index, d2), axis=1)[:, : min(k, n - 1)]


def _vertex_sets(rng: np.random.Generator):  # type: ignore[no-untyped-def]
    """Random vertex sets: dense and sparse boxes, duplicates and ties, cells along a few lines."""
    for _ in range(150):
        n = int(rng.integers(1, 300))
        span = int(rng.integers(1, 400))
        yield rng.integers(0, span, (n, 2)) + rng.integers(-50, 50, 2)
    for _ in range(20):  # a few long lines in a large box: few buckets hold any vertex
        t = rng.integers(0, 2000, int(rng.integers(10, 300)))
        a, b = rng.integers(-3, 4, 2), rng.integers(0, 500, 2)
        yield np.stack([t * a[0] + b[0], t * a[1] + b[1]], axis=1)


@pytest.mark.parametrize(
    "path",
    [
        "auto",
        "image",
        "a wide disc",
        "buckets",
        "a disc of radius 1, then rings for the far ones",
        "a disc of radius 1, then buckets for the far ones",
    ],
)
def test_nearest_others_is_brute_force_with_ties_to_the_smaller_index(
    path: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    if path != "auto" and path != "buckets":  # in the image, whatever the probe settles
        monkeypatch.setattr(nearby, "_IMAGE_MAX_CELLS_PER_VERTEX", 10**9)
        monkeypatch.setattr(nearby, "_IMAGE_MIN_SETTLED", 0.0)
    if path == "a wide disc":  # nearly every vertex settled in the disc
        monkeypatch.setattr(nearby, "_IMAGE_MAX_RING", 60)
    elif path == "buckets":  # no image at all
        monkeypatch.setattr(nearby, "_IMAGE_MAX_CELLS_PER_VERTEX", 0)
    elif path.startswith("a disc of radius 1"):  # many go on to the rings or the buckets
        monkeypatch.setattr(nearby, "_IMAGE_MAX_RING", 1)
        monkeypatch.setattr(nearby, "_RINGS_MAX_VERTICES", 10**9 if "rings" in path else 0)
    rng = np.random.default_rng(11)
    for v in _vertex_sets(rng):
        k = int(rng.integers(1, 12))
        want = _brute_others(v, k)
        got = nearest_others(v, k)
        assert got.dtype == np.int64 and got.shape == want.shape
        assert np.array_equal(got, want)
    assert nearest_others(np.array([[3, 4]]), 6).shape == (1, 0)


def test_bucket_sides_do_not_change_the_nearest_others() -> None:
    rng = np.random.default_rng(12)
    for v in _vertex_sets(rng):
        if len(v) < 2:
            continue
        k = int(rng.integers(1, 12))
        got = VertexBuckets(v, int(rng.integers(1, 64))).nearest_others(k)
        assert np.array_equal(got, _brute_others(v, k))


def test_knn_pairs_join_two_vertices_when_either_lists_the_other() -> None:
    rng = np.random.default_rng(13)
    for v in _vertex_sets(rng):
        n, k = len(v), int(rng.integers(1, 12))
        lo, hi = knn_pairs(v, k)
        nbr = _brute_others(v, k)
        want = {(min(i, int(j)), max(i, int(j))) for i in range(n) for j in nbr[i]}
        assert list(zip(lo.tolist(), hi.tolist(), strict=True)) == sorted(want)  # sorted, each pair once
        assert (lo < hi).all()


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
