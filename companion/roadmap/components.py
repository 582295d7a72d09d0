"""Connected components of a roadmap graph: the one component-id function for the package.

:func:`component_ids` runs a compiled union-find (numba, :func:`companion.maps.cell_search.root`) whose
root is always the smallest vertex of its set, so each component's id is its smallest vertex: one pass
over the edges, one over the vertices (0.8 ms for a 1024² Zhang-Suen roadmap's 89,000 edges, where the
numpy hooking rounds it replaced took 3.4 ms, same run). Where a set must grow edge by edge (Kruskal) in
Python, the union-find is scipy's :class:`scipy.cluster.hierarchy.DisjointSet`.
"""

from __future__ import annotations

import numba
import numpy as np

from companion.maps.cell_search import root

__all__ = ["component_ids"]


def component_ids(n: int, edges: np.ndarray) -> np.ndarray:
    """A component id per vertex, int64 (n,): equal ids = connected; each id is the smallest vertex of its
    component.

    ``edges`` int (E, 2) of vertex ids in 0..n-1."""
    e = np.ascontiguousarray(edges, dtype=np.int64).reshape(-1, 2)
    if e.size and (e.min() < 0 or e.max() >= n):
        raise ValueError(f"edge endpoints must lie in 0..{n - 1}")
    return _smallest_roots(int(n), np.ascontiguousarray(e[:, 0]), np.ascontiguousarray(e[:, 1]))


@numba.njit(cache=True, nogil=True)
def _smallest_roots(n, a, b):  # type: ignore[no-untyped-def]
    parent = np.arange(n)
    for k in range(a.size):
        ra, rb = root(parent, a[k]), root(parent, b[k])
        if ra < rb:
            parent[rb] = ra
        elif rb < ra:
            parent[ra] = rb
    # A parent is never larger than its child (links and path halving only point lower), so in increasing
    # order every vertex's parent already holds its root.
    for i in range(n):
        parent[i] = parent[parent[i]]
    return parent
