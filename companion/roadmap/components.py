"""Connected components of a roadmap graph: the one component-id function for the package.

:func:`component_ids` labels components with numpy: every round hooks the larger of two different root
labels met along an edge onto the smaller one, then pointer jumping points every vertex at its root
(labels only shrink, so no cycles form; a roadmap needs about three rounds at any map size). It beats a
Python union-find and, on small graphs, scipy's ``connected_components``, whose input validation costs more
than a 64² roadmap's whole labelling; a graph still unsettled after ``_MAX_ROUNDS`` goes to scipy. Where a set
must grow edge by edge (Kruskal) in Python, the union-find is scipy's
:class:`scipy.cluster.hierarchy.DisjointSet`; compiled code (the grid searches' trees, the SkelUnet join)
uses :func:`companion.maps.cell_search.root`.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = ["component_ids"]

_MAX_ROUNDS = 16


def component_ids(n: int, edges: np.ndarray) -> np.ndarray:
    """A component id per vertex, int64 (n,): equal ids = connected (each id is a vertex of its component).

    ``edges`` int (E, 2) of vertex ids in 0..n-1."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    a, b = e[:, 0], e[:, 1]
    parent = np.arange(n, dtype=np.int64)
    for _ in range(_MAX_ROUNDS):
        pa, pb = parent[a], parent[b]
        differ = pa != pb
        if not differ.any():
            return parent
        np.minimum.at(parent, np.maximum(pa[differ], pb[differ]), np.minimum(pa[differ], pb[differ]))
        while True:
            jumped = parent[parent]
            if np.array_equal(jumped, parent):
                break
            parent = jumped
    adjacency = coo_matrix((np.ones(len(e), dtype=np.int8), (a, b)), shape=(n, n))
    return connected_components(adjacency, directed=False)[1].astype(np.int64, copy=False)
