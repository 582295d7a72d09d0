"""Cheapest 8-connected grid paths: the planner's grid searches.

Repair's grid bridges, a query's grid lead-in to the roadmap and the grid A* baseline all ask the same
question: the cheapest 8-connected path through passable cells from a set of sources to a set of targets.

* a step to an edge neighbour costs 1, to a corner neighbour sqrt(2) (times the mean of the two cells'
  costs when cell costs are given);
* without ``corner_cutting`` (the default, the MovingAI rule) a diagonal step exists only where both
  orthogonal cells it passes between are passable, so the graph itself has no corner-cutting edge.

Functions:

* :func:`spanning_paths` (a mask): many source groups at once, compiled (numba,
  :mod:`companion.maps.cell_search`: Dial's bucket queue over the list of passable cells). One
  multi-source pass from all sources gives every cell its nearest group, each pair of groups whose
  fronts touch has a cheapest contact, and ``links`` picks among the contacts: their minimum spanning
  tree (the default) or each group's cheapest (a Borůvka round, what repair uses); the picked links are
  traced back through the predecessors.
* :func:`nearest_path`: from one cell to the nearest of a set of targets, the search bounded by a radius
  that grows until a target is reached (scipy's compiled Dijkstra, ``scipy.sparse.csgraph.dijkstra``,
  on :func:`grid_graph`, a graph of the passable cells of a bounding box built with numpy).
* :func:`shortest_path`: start to goal, exact (the grid A* baseline), also scipy's Dijkstra: the graph
  holds only the cells of the octile ellipse ``octile(s, x) + octile(x, t) <= L``, which contains every
  path of length <= L, and L grows until the goal is reached within it.

Cells are (row, col); lengths are in cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra, minimum_spanning_tree

from companion.maps.cell_search import contacts, dial, neighbours

__all__ = [
    "GridGraph",
    "grid_graph",
    "spanning_paths",
    "first_per_key",
    "tree_pairs",
    "nearest_path",
    "shortest_path",
    "SQRT2",
]

SQRT2 = math.sqrt(2.0)
# Forward half of the 8-neighbourhood in raster order (the graph is undirected): E, SW, S, SE.
_FORWARD = ((0, 1), (1, -1), (1, 0), (1, 1))
_GROWTH = 2.0  # bound growth per retry of nearest_path / shortest_path
_PY_KRUSKAL_MAX_PAIRS = 256  # up to this many candidate links, the spanning tree in plain Python


@dataclass(frozen=True)
class GridGraph:
    """Passable cells of an (h, w) grid as an undirected graph.

    ``csr`` float64 (N, N), each edge stored once (from the smaller node); ``cells`` int64 (N,) sorted flat
    index of node i in the grid; ``shape`` (h, w); ``src``, ``dst``, ``weight`` the edge list (E,).
    """

    csr: csr_matrix
    cells: np.ndarray
    shape: tuple[int, int]
    src: np.ndarray
    dst: np.ndarray
    weight: np.ndarray

    def nodes_of(self, flat: np.ndarray) -> np.ndarray:
        """Node of each flat cell index, -1 where the cell is not passable."""
        flat = np.asarray(flat, dtype=np.int64)
        if self.cells.size == 0:
            return np.full(flat.shape, -1, dtype=np.int64)
        pos = np.minimum(np.searchsorted(self.cells, flat), self.cells.size - 1)
        return np.where(self.cells[pos] == flat, pos, -1)


def grid_graph(
    passable: np.ndarray, *, cell_cost: np.ndarray | None = None, corner_cutting: bool = False
) -> GridGraph:
    """Graph of the 8-connected steps between passable cells (dense: O(h·w) array work).

    Parameters
    ----------
    passable : ndarray of bool, shape (h, w)
    cell_cost : ndarray of float, shape (h, w), optional
        Positive cost per cell; a step then costs its length times the mean of its two cells' costs.
    corner_cutting : bool
        Allow a diagonal step between two blocked orthogonal cells (False: the MovingAI rule).
    """
    ok_cells = np.asarray(passable, dtype=bool)
    h, w = ok_cells.shape
    cells = np.flatnonzero(ok_cells)
    node_of = np.full(h * w, -1, dtype=np.int64)
    node_of[cells] = np.arange(cells.size)
    pad = np.zeros((h + 2, w + 2), dtype=bool)
    pad[1:-1, 1:-1] = ok_cells

    def shifted(dr: int, dc: int) -> np.ndarray:
        return pad[1 + dr : h + 1 + dr, 1 + dc : w + 1 + dc]

    valid = []
    for dr, dc in _FORWARD:
        ok = shifted(dr, dc) & ok_cells
        if dr and dc and not corner_cutting:
            ok &= shifted(dr, 0) & shifted(0, dc)
        valid.append(ok.reshape(-1)[cells])
    v = np.stack(valid, axis=1)  # (N, 4): which forward steps exist
    step = np.array([dr * w + dc for dr, dc in _FORWARD], dtype=np.int64)
    dst = np.where(v, node_of[np.minimum(cells[:, None] + step[None, :], h * w - 1)], -1)
    cost = None if cell_cost is None else np.asarray(cell_cost, dtype=np.float64).reshape(-1)[cells]
    return _assemble(cells, (h, w), dst, cost)


def _assemble(
    cells: np.ndarray, shape: tuple[int, int], dst: np.ndarray, cost: np.ndarray | None
) -> GridGraph:
    """GridGraph from the forward neighbour nodes ``dst`` int (N, 4) (-1: no step), in raster order."""
    v = dst >= 0
    length = np.array([SQRT2 if dr and dc else 1.0 for dr, dc in _FORWARD])
    src = np.broadcast_to(np.arange(cells.size)[:, None], v.shape)[v]
    to = dst[v]
    weight = np.broadcast_to(length[None, :], v.shape)[v].copy()
    if cost is not None:
        weight *= 0.5 * (cost[src] + cost[to])
    indptr = np.zeros(cells.size + 1, dtype=np.int64)
    np.cumsum(v.sum(axis=1), out=indptr[1:])
    csr = _csr(weight, to, indptr, cells.size)
    return GridGraph(csr, cells, shape, src, to, weight)


def _csr(weight: np.ndarray, indices: np.ndarray, indptr: np.ndarray, n: int) -> csr_matrix:
    """An (n, n) CSR matrix in the dtypes scipy's csgraph uses (float64, int32), so it copies nothing."""
    index = np.int32 if n < 2**31 - 1 and len(indices) < 2**31 - 1 else np.int64
    return csr_matrix(
        (
            weight.astype(np.float64, copy=False),
            indices.astype(index, copy=False),
            indptr.astype(index, copy=False),
        ),
        shape=(n, n),
    )


def tree_pairs(lo: np.ndarray, hi: np.ndarray, cost: np.ndarray, n: int) -> set[tuple[int, int]]:
    """The (lo, hi) pairs of a minimum spanning forest of the distinct pairs' graph on n nodes: Kruskal in
    plain Python for the few pairs of a fragment join (scipy's call costs ~0.25 ms, a tenth of a small
    join), scipy's ``minimum_spanning_tree`` for many. Ties go to the smaller pair."""
    if lo.size > _PY_KRUSKAL_MAX_PAIRS:
        tree = minimum_spanning_tree(_csr_from_edges(lo, hi, cost, n))
        rows = np.repeat(np.arange(n), np.diff(tree.indptr))
        return set(zip(rows.tolist(), tree.indices.tolist(), strict=True))
    parent = list(range(n))

    def root(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    chosen = set()
    for k in np.lexsort((hi, lo, cost)).tolist():
        a, b = root(int(lo[k])), root(int(hi[k]))
        if a != b:
            parent[a] = b
            chosen.add((int(lo[k]), int(hi[k])))
    return chosen


def _csr_from_edges(rows: np.ndarray, cols: np.ndarray, weight: np.ndarray, n: int) -> csr_matrix:
    """An (n, n) CSR matrix of the (row, col) entries, built by one stable sort of the rows (no COO
    matrix: its checks cost more than the sort on the small graphs of a fragment join, and it would sum
    repeated entries, which stay here as parallel edges)."""
    order = np.argsort(rows, kind="stable")
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    return _csr(weight[order], cols[order], indptr, n)


def _trace(pred: np.ndarray, node: int) -> list[int]:
    """Nodes from ``node`` back to its search's source (inclusive), following the predecessors."""
    out = [node]
    while True:
        q = int(pred[out[-1]])
        if q < 0:
            return out
        out.append(q)


def spanning_paths(
    passable: np.ndarray,
    sources_rc: np.ndarray,
    groups: np.ndarray,
    *,
    corner_cutting: bool = False,
    links: Literal["tree", "nearest"] = "tree",
) -> list[np.ndarray]:
    """Cheapest paths that join the source groups into one tree (a minimum spanning tree of cheapest links).

    Parameters
    ----------
    passable : ndarray of bool, shape (H, W)
        Cells a path may use (typically one free region); every source must be passable.
    sources_rc : ndarray of int, shape (K, 2)
        Source cells (row, col), distinct.
    groups : ndarray of int, shape (K,)
        Group id of each source; sources of one group count as already joined.
    corner_cutting
        As for :func:`grid_graph`.
    links : "tree" or "nearest"
        The minimum spanning tree of the contacts, or each group's cheapest contact (one Borůvka round:
        a subset of that tree, which may leave groups apart for a next round).

    Returns
    -------
    list of ndarray of int64, shape (M, 2)
        One path per link, (row, col) from a source of one group to a source of another, both inclusive,
        consecutive cells 8-neighbours (without corner cutting unless allowed). Groups that no path can
        join stay apart (a forest).

    The search is compiled (:mod:`companion.maps.cell_search`): one multi-source pass over the passable
    cells from all sources at once (a step costs its length) gives every cell its nearest group, and each
    pair of groups whose fronts touch has a cheapest contact, which ``links`` picks among.
    """
    src_rc = np.asarray(sources_rc, dtype=np.int64).reshape(-1, 2)
    gid, grp = np.unique(np.asarray(groups).reshape(-1), return_inverse=True)
    if len(grp) != len(src_rc):
        raise ValueError(f"sources ({len(src_rc)}) and groups ({len(grp)}) differ in length")
    n_g = gid.size
    if n_g < 2:
        return []
    ok = np.asarray(passable, dtype=bool)
    h, w = ok.shape
    cells = np.flatnonzero(ok)
    flat = src_rc[:, 0] * w + src_rc[:, 1]
    nodes = np.minimum(np.searchsorted(cells, flat), max(cells.size - 1, 0))
    if cells.size == 0 or (cells[nodes] != flat).any():
        raise ValueError("every source must be a passable cell")
    n = cells.size
    nbr = neighbours(w, cells, corner_cutting)
    cost = np.ones(n)
    dist = np.full(n, np.inf)
    dist[nodes] = 0.0
    pred = np.full(n, -1, dtype=np.int64)
    origin = np.full(n, -1, dtype=np.int64)
    origin[nodes] = grp
    dial(nbr, cost, dist, pred, origin, nodes)
    a, b, c_cost = contacts(nbr, cost, dist, origin)
    if a.size == 0:
        return []
    lo, hi = np.minimum(origin[a], origin[b]), np.maximum(origin[a], origin[b])
    # The cheapest contact of every pair of groups (first after sorting by pair, then cost).
    best = first_per_key(lo * n_g + hi, c_cost)
    if links == "nearest":
        # Borůvka's round: each group's cheapest contact (all of them belong to the MST), ties by pair.
        by_cost = best[np.lexsort((hi[best], lo[best], c_cost[best]))]
        seen: set[int] = set()
        chosen = set()
        for k in by_cost.tolist():
            a_g, b_g = int(lo[k]), int(hi[k])
            if a_g not in seen or b_g not in seen:
                chosen.add((a_g, b_g))
            seen.update((a_g, b_g))
    else:
        chosen = tree_pairs(lo[best], hi[best], c_cost[best], n_g)
    paths = []
    for k in best.tolist():
        if (int(lo[k]), int(hi[k])) in chosen:
            node_path = _trace(pred, int(a[k]))[::-1] + _trace(pred, int(b[k]))
            f = cells[np.asarray(node_path, dtype=np.int64)]
            paths.append(np.stack([f // w, f % w], axis=1))
    return paths


def first_per_key(key: np.ndarray, value: np.ndarray) -> np.ndarray:
    """Indices of the smallest ``value`` of each distinct ``key`` (the first among equals), by key."""
    if key.size == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.argsort(value, kind="stable")
    order = order[np.argsort(key[order], kind="stable")]
    k = key[order]
    return order[np.r_[True, k[1:] != k[:-1]]]


def nearest_path(
    passable: np.ndarray, source_rc: tuple[int, int], targets_rc: np.ndarray
) -> tuple[np.ndarray, int] | None:
    """Shortest 8-connected path, no corner cutting, from one cell to the nearest of ``targets_rc``.

    Parameters
    ----------
    passable : ndarray of bool, shape (H, W)
    source_rc : (int, int)
    targets_rc : ndarray of int, shape (T, 2)

    Returns
    -------
    (path_rc int64 (M, 2) from the source to the target inclusive, index of the target in targets_rc),
    or None when no target is reachable.
    """
    ok = np.asarray(passable, dtype=bool)
    tgt = np.asarray(targets_rc, dtype=np.int64).reshape(-1, 2)
    s = np.array(source_rc, dtype=np.int64)
    if tgt.size == 0 or not ok[s[0], s[1]]:
        return None
    h, w = ok.shape
    radius = float(np.min(np.max(np.abs(tgt - s), axis=1))) * 1.5 + 2.0  # chessboard bound on the nearest
    while True:
        rad = int(math.ceil(radius))
        box = (
            slice(max(s[0] - rad, 0), min(s[0] + rad + 1, h)),
            slice(max(s[1] - rad, 0), min(s[1] + rad + 1, w)),
        )
        whole = box[0].stop - box[0].start == h and box[1].stop - box[1].start == w
        r0, c0 = box[0].start, box[1].start
        g = grid_graph(ok[box])
        bw = g.shape[1]
        start = int(g.nodes_of(np.array((s[0] - r0) * bw + (s[1] - c0))))
        dist, pred = dijkstra(
            g.csr, directed=False, indices=start, limit=np.inf if whole else radius, return_predecessors=True
        )
        inside = (tgt[:, 0] >= box[0].start) & (tgt[:, 0] < box[0].stop)
        inside &= (tgt[:, 1] >= box[1].start) & (tgt[:, 1] < box[1].stop)
        cand = np.flatnonzero(inside)
        t_nodes = g.nodes_of((tgt[cand, 0] - r0) * bw + (tgt[cand, 1] - c0))
        d = np.where(t_nodes >= 0, dist[np.maximum(t_nodes, 0)], np.inf)
        if d.size and np.isfinite(d.min()):
            # Every path of length <= radius stays within the box, so the reached minimum is the nearest.
            best = int(np.argmin(d))
            flat = g.cells[np.asarray(_trace(pred, int(t_nodes[best]))[::-1], dtype=np.int64)]
            return np.stack([flat // bw + r0, flat % bw + c0], axis=1), int(cand[best])
        if whole:
            return None
        radius *= _GROWTH


def _octile(dr: np.ndarray, dc: np.ndarray) -> np.ndarray:
    a, b = np.abs(dr), np.abs(dc)
    return np.maximum(a, b) + (SQRT2 - 1.0) * np.minimum(a, b)


def shortest_path(
    passable: np.ndarray, start_rc: tuple[int, int], goal_rc: tuple[int, int]
) -> np.ndarray | None:
    """Optimal 8-connected path without corner cutting (octile costs), or None when none exists.

    Parameters
    ----------
    passable : ndarray of bool, shape (H, W)
    start_rc, goal_rc : (int, int)
        Passable cells (checked by the caller).

    Returns
    -------
    ndarray of int64, shape (N, 2), or None
        (row, col) from start to goal inclusive.
    """
    ok = np.asarray(passable, dtype=bool)
    h, w = ok.shape
    (sr, sc), (tr, tc) = (int(v) for v in start_rc), (int(v) for v in goal_rc)
    if (sr, sc) == (tr, tc):
        return np.array([[sr, sc]], dtype=np.int64)
    lower = float(_octile(np.array(tr - sr), np.array(tc - sc)))
    bound = lower * 1.2 + 4.0
    while True:
        # Cells x with octile(s, x) + octile(x, t) <= bound: |x_r - s_r| + |x_r - t_r| <= bound, so the rows
        # (and columns) lie within (bound - span) / 2 of the start-goal box.
        mr = int(math.ceil((bound - abs(tr - sr)) / 2.0))
        mc = int(math.ceil((bound - abs(tc - sc)) / 2.0))
        box = (
            slice(max(min(sr, tr) - mr, 0), min(max(sr, tr) + mr + 1, h)),
            slice(max(min(sc, tc) - mc, 0), min(max(sc, tc) + mc + 1, w)),
        )
        r0, c0 = box[0].start, box[1].start
        rr = np.arange(box[0].start, box[0].stop)[:, None]
        cc = np.arange(box[1].start, box[1].stop)[None, :]
        ellipse = _octile(rr - sr, cc - sc) + _octile(rr - tr, cc - tc) <= bound + 1e-9
        whole = bool(ellipse.all()) and box[0].stop - box[0].start == h and box[1].stop - box[1].start == w
        g = grid_graph(ok[box] & ellipse)
        bw = g.shape[1]
        s_node, t_node = (
            int(v) for v in g.nodes_of(np.array([(sr - r0) * bw + sc - c0, (tr - r0) * bw + tc - c0]))
        )
        dist, pred = dijkstra(
            g.csr,
            directed=False,
            indices=s_node,
            limit=np.inf if whole else bound + 1e-9,
            return_predecessors=True,
        )
        if np.isfinite(dist[t_node]):
            flat = g.cells[np.asarray(_trace(pred, t_node)[::-1], dtype=np.int64)]
            return np.stack([flat // bw + r0, flat % bw + c0], axis=1)
        if whole:
            return None
        bound *= _GROWTH  # no path within the bound: once the ellipse holds the whole grid, no limit
