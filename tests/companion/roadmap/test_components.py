"""component_ids: hand-built graphs, and the same partition as scipy's connected_components on random ones."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from companion.roadmap.components import component_ids


def _same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    pairs = np.unique(np.stack([a, b], axis=1), axis=0)
    return len(pairs) == len(np.unique(a)) == len(np.unique(b))


def test_hand_built_graphs() -> None:
    # 0-1-2 chain, 3 alone, 4-5, and a star whose centre (9) has the largest id.
    edges = np.array([[1, 2], [0, 1], [4, 5], [9, 6], [9, 7], [9, 8]])
    ids = component_ids(10, edges)
    assert ids.dtype == np.int64
    assert ids.tolist() == [0, 0, 0, 3, 4, 4, 6, 6, 6, 6]  # each id is the smallest vertex of its component
    assert component_ids(3, np.zeros((0, 2), dtype=np.int64)).tolist() == [0, 1, 2]


def test_same_partition_as_scipy_and_the_smallest_vertex_as_id() -> None:
    rng = np.random.default_rng(3)
    for n, m in ((1, 0), (50, 20), (300, 280), (2000, 1900), (5000, 12000)):
        edges = rng.integers(0, n, size=(m, 2))
        ref = connected_components(
            coo_matrix((np.ones(m), (edges[:, 0], edges[:, 1])), shape=(n, n)), directed=False
        )[1]
        ids = component_ids(n, edges)
        assert _same_partition(ids, ref)
        smallest = np.full(ref.max() + 1, n)
        np.minimum.at(smallest, ref, np.arange(n))
        assert np.array_equal(ids, smallest[ref])
    with pytest.raises(ValueError, match="edge endpoints"):
        component_ids(3, np.array([[0, 3]]))
