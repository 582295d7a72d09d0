"""Graph search kernels of a roadmap query: compiled A*, and the clearance-weighted search.

:class:`RoadmapSearch` holds a roadmap's graph once as CSR arrays (built lazily by
:class:`~companion.roadmap.graph.Roadmap`) and answers vertex-to-vertex queries with a compiled A* (numba,
:func:`_astar`; the Euclidean heuristic is admissible and consistent because every edge weighs its
Euclidean length), which stops when the goal is closed. The answer is the same shortest path as the
pure-Python A* it is tested against (:func:`astar_lists`; the same length, the same vertex sequence
unless two paths tie).

The roadmap's vertices all have degree ≥ k (every vertex is joined to its k nearest neighbours where the
segment is free), so a skeleton roadmap has no chains of degree-2 vertices to contract into a junction graph;
the compiled kernel is what makes the query fast.

:meth:`RoadmapSearch.path` with a clearance weight W > 0 minimises J_W(P) = L(P)·(1 + W·f(μ(P)))
(:mod:`companion.roadmap.costs`) exactly, by searching the subgraphs of edges with clearance ≥ t for the
few levels t that matter:

1. P₀ = the shortest path (all edges); keep the best J so far.
2. Given Pᵢ, the next level tᵢ₊₁ is the smallest edge clearance > μ(Pᵢ); Pᵢ₊₁ = the shortest path on the
   edges with clearance ≥ tᵢ₊₁. Stop when there is none (the bottleneck cannot widen) or when
   L(Pᵢ)·(1 + W·f(c_max)) ≥ J_best (no path through wider edges can be shorter than Pᵢ, nor cheaper).

Every path Q is matched by some Pᵢ with L(Pᵢ) ≤ L(Q) and μ(Pᵢ) ≥ μ(Q) (take the last level tᵢ ≤ μ(Q)),
so the best Pᵢ minimises J_W. Each subgraph search weighs edges by their length, so the Euclidean distance
stays an admissible heuristic for any A* over it.
"""

from __future__ import annotations

import heapq
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from companion.errors import NoPathError
from companion.maps.arrays import unique_sorted
from companion.maps.cell_search import heap_pop, heap_push, trace
from companion.roadmap.costs import check_clearance_weight, path_cost

__all__ = [
    "RoadmapSearch",
    "SearchResult",
    "NO_PATH_REASON",
    "astar_lists",
]

NO_PATH_REASON = "the roadmap does not join start and goal (its components are not repaired)"
_LEVEL_CACHE = 16  # clearance levels whose subgraphs are kept


def astar_lists(
    indptr: list[int], nbr: list[int], wt: list[float], xy: np.ndarray, s: int, g: int
) -> tuple[list[int], float] | None:
    """Pure-Python A* from vertex ``s`` to ``g`` over CSR lists (arc targets ``nbr``, weights ``wt``, inf:
    no arc) with the Euclidean heuristic on ``xy`` (V, 2), admissible and consistent when every arc weighs
    at least its Euclidean length. Returns (vertex chain, cost), None when ``g`` is unreached. The
    reference the compiled search (:func:`_astar`) is tested against, and the benchmark's "before" row."""
    if s == g:
        return [s], 0.0
    # The heuristic for every vertex at once: one vectorized call beats a hypot per push.
    h = np.hypot(xy[:, 0] - xy[g, 0], xy[:, 1] - xy[g, 1]).tolist()
    n = len(indptr) - 1
    cost = [math.inf] * n
    parent = [-1] * n
    closed = bytearray(n)
    cost[s] = 0.0
    heap = [(h[s], s)]
    pop, push = heapq.heappop, heapq.heappush
    while heap:
        _, v = pop(heap)
        if closed[v]:
            continue
        if v == g:
            chain = [v]
            while chain[-1] != s:
                chain.append(parent[chain[-1]])
            return chain[::-1], cost[g]
        closed[v] = 1
        cv = cost[v]
        for e in range(indptr[v], indptr[v + 1]):
            u = nbr[e]
            nc = cv + wt[e]
            if nc < cost[u]:
                cost[u] = nc
                parent[u] = v
                push(heap, (nc + h[u], u))
    return None


@dataclass(frozen=True)
class SearchResult:
    """A searched chain: vertex ids, its length and least edge clearance (cells), the searches it took."""

    chain: list[int]
    length_px: float
    min_clearance_px: float
    searches: int


class RoadmapSearch:
    """A roadmap's graph ready to search.

    Parameters
    ----------
    vertex_count : int
    edges : int (E, 2) vertex indices
    lengths_px : float (E,) edge lengths, cells (> 0)
    edge_clearance : callable returning float (E,), optional
        The clearance of every edge (:func:`companion.roadmap.costs.edge_clearance_px`), called on the first
        query with a clearance weight > 0 (a distance transform of the map: not needed otherwise).
    vertices_xy : float (V, 2), optional
        Vertex coordinates (cells), for the A* heuristic (admissible: every edge weighs at least its
        Euclidean length); without them the search is Dijkstra's.
    """

    def __init__(
        self,
        vertex_count: int,
        edges: np.ndarray,
        lengths_px: np.ndarray,
        *,
        edge_clearance: Callable[[], np.ndarray] | None = None,
        vertices_xy: np.ndarray | None = None,
    ) -> None:
        n = int(vertex_count)
        edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        lengths = np.asarray(lengths_px, dtype=np.float64).reshape(-1)
        if lengths.shape[0] != edges.shape[0]:
            raise ValueError(f"{edges.shape[0]} edges but {lengths.shape[0]} lengths")
        self.vertex_count = n
        src = np.concatenate([edges[:, 0], edges[:, 1]])
        dst = np.concatenate([edges[:, 1], edges[:, 0]])
        order = np.argsort(src, kind="stable")
        self._arc_edge = np.concatenate([np.arange(len(edges)), np.arange(len(edges))])[order]
        self._dst = dst[order]
        self._arc_len = lengths[self._arc_edge]
        self._indptr = np.searchsorted(src[order], np.arange(n + 1))
        keys = src[order] * n + self._dst
        self._arc_keys_order = np.argsort(keys, kind="stable")
        self._arc_keys_sorted = keys[self._arc_keys_order]
        self._edge_clearance = edge_clearance
        # No coordinates: a zero heuristic (the search is Dijkstra's).
        xy = np.zeros((n, 2)) if vertices_xy is None else np.asarray(vertices_xy, dtype=np.float64)
        self._xy = np.ascontiguousarray(xy.reshape(n, 2))
        self._cache_lock = threading.Lock()
        self._level_cache: dict[float | None, np.ndarray] = {}
        self._arc_clear: np.ndarray | None = None
        self._levels: np.ndarray | None = None

    # ----------------------------------------------------------------------------------------------
    def _clearances(self) -> tuple[np.ndarray, np.ndarray]:
        if self._arc_clear is None:
            if self._edge_clearance is None:
                raise ValueError("this search was built without edge clearances")
            clear = np.asarray(self._edge_clearance(), dtype=np.float64).reshape(-1)
            self._levels = unique_sorted(clear)  # set first: another thread tests _arc_clear
            self._arc_clear = clear[self._arc_edge]
        assert self._levels is not None
        return self._arc_clear, self._levels

    def edge_clearances(self) -> np.ndarray:
        """The clearance of every arc, float (2E,) cells, in CSR order; computed on the first call."""
        return self._clearances()[0]

    def _level(self, t: float | None) -> np.ndarray:
        """The arc weights without the arcs of clearance < ``t`` (inf; None: all arcs). Cached per level
        (the same few levels recur from query to query)."""
        hit = self._level_cache.get(t)
        if hit is not None:
            return hit
        if t is None:
            hit = self._arc_len
        else:
            arc_clear, _ = self._clearances()
            hit = np.where(arc_clear >= t, self._arc_len, np.inf)
        with self._cache_lock:  # queries may come from several threads (the daemon's replans)
            if len(self._level_cache) >= _LEVEL_CACHE:
                self._level_cache.pop(next(k for k in self._level_cache if k is not None))
            self._level_cache[t] = hit
        return hit

    def _search(self, s: int, g: int, t: float | None) -> tuple[list[int], float] | None:
        """The shortest chain on the arcs of clearance ≥ ``t`` (None: all); None when g is unreached."""
        length, chain = _astar(self._indptr, self._dst, self._level(t), self._xy, s, g)
        if not math.isfinite(length):
            return None
        return chain.tolist(), length

    def _chain_clearance(self, chain: list[int]) -> float:
        """μ of a vertex chain: the least clearance of its edges (inf for a single vertex)."""
        arc_clear, _ = self._clearances()
        if len(chain) < 2:
            return math.inf
        c = np.asarray(chain, dtype=np.int64)
        pos = np.searchsorted(self._arc_keys_sorted, c[:-1] * self.vertex_count + c[1:])
        return float(arc_clear[self._arc_keys_order[pos]].min())

    # ----------------------------------------------------------------------------------------------
    def shortest(self, s: int, g: int, *, min_clearance_px: float | None = None) -> tuple[list[int], float]:
        """The shortest vertex chain from s to g (on the edges with clearance ≥ ``min_clearance_px`` when
        given) and its length in cells; NoPathError when they are not joined."""
        if s == g:
            return [s], 0.0
        t = None if min_clearance_px is None else float(min_clearance_px)
        found = self._search(s, g, t)
        if found is None:
            raise NoPathError(NO_PATH_REASON)
        return found

    def path(self, s: int, g: int, *, clearance_weight: float = 0.0) -> SearchResult:
        """The chain minimising J_W (module docstring) from vertex s to vertex g; NoPathError when none.

        With W = 0 the shortest chain, whose clearance is not computed (NaN in the result)."""
        w = check_clearance_weight(clearance_weight)
        chain, length = self.shortest(s, g)
        if w == 0.0 or s == g:
            return SearchResult(chain, length, math.nan if s != g else math.inf, 1)
        _, levels = self._clearances()
        mu = self._chain_clearance(chain)
        best = SearchResult(chain, length, mu, 1)
        best_j = path_cost(length, mu, w)
        floor = 1.0 + w / float(levels[-1]) if levels.size and levels[-1] > 0 else 1.0
        searches = 1
        while True:
            i = int(np.searchsorted(levels, mu, side="right"))
            if i >= levels.size or length * floor >= best_j:
                break
            t = float(levels[i])
            found = self._search(s, g, t)
            searches += 1
            if found is None:
                break
            chain, length = found
            mu = self._chain_clearance(chain)
            j = path_cost(length, mu, w)
            if j <= best_j:  # a tie goes to the wider path
                best, best_j = SearchResult(chain, length, mu, searches), j
        return SearchResult(best.chain, best.length_px, best.min_clearance_px, searches)


@numba.njit(cache=True, nogil=True)
def _astar(indptr, nbr, wt, xy, s, g):  # type: ignore[no-untyped-def]
    """Compiled A* from ``s`` to ``g`` over CSR arcs (targets ``nbr``, weights ``wt``, inf: no arc) with
    the Euclidean heuristic on ``xy`` (V, 2); stops when ``g`` is closed. The heap of
    :mod:`companion.maps.cell_search` with lazy deletion: a vertex enters once per arc that lowers it (the
    heuristic is consistent, so a closed vertex is never lowered again). Returns (cost, chain int64 from
    s to g); cost inf and an empty chain when ``g`` is unreached."""
    n = indptr.size - 1
    cost = np.full(n, np.inf)
    pred = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    gx, gy = xy[g, 0], xy[g, 1]
    keys = np.empty(nbr.size + 1, dtype=np.float64)
    ties = np.empty(nbr.size + 1, dtype=np.float64)
    vals = np.empty(nbr.size + 1, dtype=np.int64)
    cost[s] = 0.0
    size = heap_push(keys, ties, vals, 0, math.hypot(xy[s, 0] - gx, xy[s, 1] - gy), 0.0, s)
    while size > 0:
        v = vals[0]
        size = heap_pop(keys, ties, vals, size)
        if closed[v]:
            continue
        if v == g:
            break
        closed[v] = True
        cv = cost[v]
        for e in range(indptr[v], indptr[v + 1]):
            u = nbr[e]
            nc = cv + wt[e]
            if nc < cost[u] and not closed[u]:
                cost[u] = nc
                pred[u] = v
                size = heap_push(keys, ties, vals, size, nc + math.hypot(xy[u, 0] - gx, xy[u, 1] - gy), nc, u)
    if cost[g] == np.inf:
        return np.inf, np.zeros(0, dtype=np.int64)
    return cost[g], trace(pred, g)[::-1]
