"""Connected components of a roadmap graph: the one component-id function for the package.

Component labels come from scipy's ``connected_components`` on a CSR adjacency (faster than a Python
union-find even on a 64² map's few hundred edges). Where a set must grow edge by edge (Kruskal), the one
union-find is scipy's :class:`scipy.cluster.hierarchy.DisjointSet`.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

__all__ = ["UnionFind", "component_ids"]


def component_ids(n: int, edges: np.ndarray) -> np.ndarray:
    """A component id per vertex, int (n,): equal ids = connected. ``edges`` int (E, 2) of vertex ids."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    adjacency = csr_matrix((np.ones(len(e), dtype=np.int8), (e[:, 0], e[:, 1])), shape=(n, n))
    return connected_components(adjacency, directed=False)[1].astype(np.int64, copy=False)


class UnionFind:
    """Disjoint sets over ids 0..n-1 with path halving; ``parent`` grows as ids are added.

    Kept only for ``companion.roadmap.repair``, which sets and extends ``parent`` directly; its owner
    moves it to :class:`scipy.cluster.hierarchy.DisjointSet`, and this class goes then.
    """

    def __init__(self, n: int) -> None:
        self.parent = list(range(n))

    def find(self, a: int) -> int:
        parent = self.parent
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    def union(self, a: int, b: int) -> bool:
        ra, rb = self.find(a), self.find(b)
        if ra == rb:
            return False
        self.parent[rb] = ra
        return True
