"""Repair's compiled straight-bridge step and edge merge against the plain numpy they replaced: every
vertex's candidates in another component, all of them checked for collisions, then Kruskal shortest
first; and the sorted, distinct union of the edges."""

from __future__ import annotations

import numpy as np
import pytest

from companion.maps.arrays import unique_sorted
from companion.maps.maze import generate_maze
from companion.maps.regions import PATH_CONNECTIVITY, free_regions
from companion.roadmap.collision import segment_tables, segments_collide
from companion.roadmap.components import component_ids
from companion.roadmap.graph import knn_edges
from companion.roadmap.nearby import nearest_others
from companion.roadmap.repair import (
    REPAIR_CANDIDATES,
    _bridge_candidates,
    _kruskal_bridges,
    _merge_pairs,
    _with_edges,
    repair_roadmap,
)
from companion.skeleton.classic import zhang_suen


def _reference_bridges(occupied, rc, nb, group, n_groups):
    """The bridges (sorted position pairs) the numpy code chose: every cross candidate, collisions of all."""
    src = np.repeat(np.arange(len(rc)), nb.shape[1])
    dst = nb.reshape(-1)
    cross = group[src] != group[dst]
    src, dst = src[cross], dst[cross]
    step = rc[src] - rc[dst]
    order = np.argsort(np.sqrt((step * step).sum(axis=1).astype(np.float64)), kind="stable")
    src, dst = src[order], dst[order]
    xy = rc[:, ::-1].astype(np.float64)
    ok = ~segments_collide(occupied, xy[src], xy[dst])
    parent, size = np.arange(n_groups), np.ones(n_groups, dtype=np.int64)
    merged = _merge_pairs(parent, size, group[src[ok]], group[dst[ok]])
    pairs = np.sort(np.stack([src[ok][merged], dst[ok][merged]], axis=1), axis=1)
    return pairs, parent


def _cases():
    rng = np.random.default_rng(11)
    for corridor in (1, 2, 3):
        free = generate_maze(96, corridor, rng) == 0
        yield f"maze {corridor}", free, np.argwhere(zhang_suen(free)), 0.3, 6
    for fraction in (0.1, 0.25):
        free = rng.random((80, 90)) >= fraction
        yield f"random {fraction}", free, np.argwhere(free), 0.6, 6
    free = np.ones((40, 40), dtype=bool)
    yield "open, duplicate cells", free, rng.integers(0, 40, (300, 2)), 0.5, 1
    yield "sparse, far apart", np.ones((400, 400), dtype=bool), rng.integers(0, 400, (120, 2)), 0.0, 1


@pytest.mark.parametrize(
    "name, free, cells, drop, k", list(_cases()), ids=lambda x: x if isinstance(x, str) else ""
)
def test_straight_bridges_are_the_numpy_ones(name, free, cells, drop, k) -> None:
    rng = np.random.default_rng(5)
    occupied = ~free
    rc = cells[rng.random(len(cells)) >= drop].astype(np.int64)
    comp = component_ids(len(rc), knn_edges(rc, occupied, k))
    names = unique_sorted(comp)
    group = np.searchsorted(names, comp)
    assert names.size > 3, name  # the case has components to join
    nb = nearest_others(rc, 8)
    want, want_parent = _reference_bridges(occupied, rc, nb, group, names.size)
    assert len(want) > 0, name
    near, far, d2, in_order = _bridge_candidates(rc, nb, group)
    assert in_order == (not name.startswith("sparse")), name  # counting-sorted unless lengths spread far
    if not in_order:
        order = np.argsort(d2, kind="stable")
        near, far = near[order], far[order]
    step = rc[near] - rc[far]
    np.testing.assert_array_equal(np.diff((step * step).sum(axis=1)) >= 0, True, err_msg=name)
    pair_keys = np.minimum(near, far) * len(rc) + np.maximum(near, far)
    assert unique_sorted(pair_keys).size == pair_keys.size, f"{name}: a candidate twice"
    for with_table in (False, True):
        parent, size = np.arange(names.size), np.ones(names.size, dtype=np.int64)
        tables = segment_tables(occupied, 10**9 if with_table else 0)
        merged = _kruskal_bridges(occupied, tables, rc, near, far, group, parent, size)
        got = np.sort(np.stack([near[merged], far[merged]], axis=1), axis=1)
        np.testing.assert_array_equal(got, want, err_msg=name)
        np.testing.assert_array_equal(
            [_root(parent, i) for i in range(names.size)], [_root(want_parent, i) for i in range(names.size)]
        )


def _root(parent, i):
    while parent[i] != i:
        i = parent[i]
    return i


def test_with_edges_is_the_sorted_distinct_union() -> None:
    rng = np.random.default_rng(3)
    n = 500
    for base_sorted in (True, False):
        keys = unique_sorted(rng.integers(0, n * n, 2000))
        edges = np.stack([keys // n, keys % n], axis=1)
        if not base_sorted:
            edges = edges[rng.permutation(len(edges))]
        more = np.concatenate([edges[rng.integers(0, len(edges), 50)], rng.integers(0, n, (80, 2))])
        more = np.concatenate([more, more[:10], [[0, 0], [n - 1, n - 1]]])
        got = _with_edges(edges, more, n)
        want = np.unique(np.concatenate([edges, more]), axis=0)
        np.testing.assert_array_equal(got, want)
    empty = np.zeros((0, 2), dtype=np.int64)
    np.testing.assert_array_equal(_with_edges(empty, np.array([[2, 3], [1, 4], [2, 3]]), 5), [[1, 4], [2, 3]])


def test_map_wide_neighbours_give_the_same_repair() -> None:
    """Repair handed the k-NN graph's neighbour lists (as the build does) joins as it does alone: on
    mazes, random grids with free pockets (vertices whose nearest lie across a wall in another region),
    sparse vertices, free regions without a vertex (seeded), lists wider than repair's."""
    rng = np.random.default_rng(8)
    cases = seeded = across = 0
    for name, free, cells, drop, _ in _cases():
        labels, _ = free_regions(free, connectivity=PATH_CONNECTIVITY)
        for keep in (1.0 - drop, 0.15):
            rc = cells[rng.random(len(cells)) < keep].astype(np.int64)
            rc = rc[free[rc[:, 0], rc[:, 1]]]
            for width in (REPAIR_CANDIDATES, REPAIR_CANDIDATES + 3):
                nb = nearest_others(rc, width)
                e = knn_edges(rc, ~free, 6, nb)
                np.testing.assert_array_equal(e, knn_edges(rc, ~free, 6), err_msg=name)
                alone = repair_roadmap(free, labels, rc, e)
                shared = repair_roadmap(free, labels, rc, e, neighbours=nb)
                for a, b in zip(alone, shared, strict=True):
                    if isinstance(a, dict):
                        assert a == b, name
                    else:
                        np.testing.assert_array_equal(a, b, err_msg=name)
                cases += alone[2]["straight_bridges"] > 0
                seeded += alone[2]["seeded_regions"] > 0
                region = labels[rc[:, 0], rc[:, 1]]
                across += bool((region[nb[:, :REPAIR_CANDIDATES]] != region[:, None]).any())
    assert cases >= 10 and seeded >= 2 and across >= 4, (cases, seeded, across)


def test_nearest_others_of_some_vertices_are_their_rows() -> None:
    rng = np.random.default_rng(9)
    for n, spread in ((2000, 60), (500, 3000), (40, 5)):
        v = rng.integers(0, spread, (n, 2))
        which = np.sort(rng.choice(n, n // 7, replace=False))
        for k in (1, 8):
            np.testing.assert_array_equal(nearest_others(v, k, which=which), nearest_others(v, k)[which])
