"""Cheapest 8-connected grid paths, one compiled kernel for the planner's grid searches.

Repair's grid bridges, a query's grid lead-in to the roadmap, the grid A* baseline and the SkelUnet fragment
join all ask the same question: the cheapest 8-connected path through passable cells from a set of sources
to a set of targets. Here it is answered by scipy's compiled Dijkstra (``scipy.sparse.csgraph.dijkstra``)
on a graph of the passable cells of a bounding box, built with numpy in O(cells):

* a step to an edge neighbour costs 1, to a corner neighbour sqrt(2) (times the mean of the two cells'
  costs when cell costs are given);
* without ``corner_cutting`` (the default, the MovingAI rule) a diagonal step exists only where both
  orthogonal cells it passes between are passable, so the graph itself has no corner-cutting edge.

Functions:

* :func:`spanning_paths`: many source groups at once: one multi-source pass gives every cell its nearest
  source; each pair of groups whose fronts touch has a cheapest contact; a minimum spanning tree
  (``scipy.sparse.csgraph.minimum_spanning_tree``) over the contacts picks the links, traced back through
  the predecessors. One pass per call, however many groups.
* :func:`nearest_path`: from one cell to the nearest of a set of targets, the search bounded by a radius
  that grows until a target is reached.
* :func:`shortest_path`: start to goal, exact (the grid A* baseline): the graph holds only the cells of the
  octile ellipse ``octile(s, x) + octile(x, t) <= L``, which contains every path of length <= L, and L
  grows until the goal is reached within it.

Cells are (row, col); lengths are in cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra, minimum_spanning_tree

__all__ = ["GridGraph", "grid_graph", "spanning_paths", "nearest_path", "shortest_path", "SQRT2"]

SQRT2 = math.sqrt(2.0)
# Forward half of the 8-neighbourhood in raster order (the graph is undirected): E, SW, S, SE.
_FORWARD = ((0, 1), (1, -1), (1, 0), (1, 1))
_GROWTH = 2.0  # bound growth per retry of nearest_path / shortest_path


@dataclass(frozen=True)
class GridGraph:
    """The passable cells of a box as an undirected graph.

    ``csr`` float64 (N, N), each edge stored once (from the smaller node); ``cells`` int64 (N,) flat
    index in the box of node i; ``node_of`` int64 (h*w,) node of each flat cell, -1 where not passable;
    ``shape`` (h, w) of the box; ``src``, ``dst``, ``weight`` the edge list (E,).
    """

    csr: csr_matrix
    cells: np.ndarray
    node_of: np.ndarray
    shape: tuple[int, int]
    src: np.ndarray
    dst: np.ndarray
    weight: np.ndarray


def grid_graph(
    passable: np.ndarray, *, cell_cost: np.ndarray | None = None, corner_cutting: bool = False
) -> GridGraph:
    """Graph of the 8-connected steps between passable cells.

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
    v = np.stack(valid, axis=1)  # (N, 4): which forward steps exist, node-major = sorted columns per row
    step = np.array([dr * w + dc for dr, dc in _FORWARD], dtype=np.int64)
    length = np.array([SQRT2 if dr and dc else 1.0 for dr, dc in _FORWARD])
    rows_of = np.broadcast_to(np.arange(cells.size)[:, None], v.shape)[v]
    dst = node_of[(cells[:, None] + step[None, :])[v]]
    weight = np.broadcast_to(length[None, :], v.shape)[v].copy()
    if cell_cost is not None:
        c = np.asarray(cell_cost, dtype=np.float64).reshape(-1)[cells]
        weight *= 0.5 * (c[rows_of] + c[dst])
    indptr = np.zeros(cells.size + 1, dtype=np.int64)
    np.cumsum(v.sum(axis=1), out=indptr[1:])
    csr = csr_matrix((weight, dst, indptr), shape=(cells.size, cells.size))
    return GridGraph(csr, cells, node_of, (h, w), rows_of, dst, weight)


def _box(mask: np.ndarray, margin: int = 1) -> tuple[slice, slice]:
    """Bounding box of the True cells of ``mask``, grown by ``margin`` and clipped to it."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    h, w = mask.shape
    return (
        slice(max(int(rows[0]) - margin, 0), min(int(rows[-1]) + margin + 1, h)),
        slice(max(int(cols[0]) - margin, 0), min(int(cols[-1]) + margin + 1, w)),
    )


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
    cell_cost: np.ndarray | None = None,
    corner_cutting: bool = False,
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
    cell_cost, corner_cutting
        As for :func:`grid_graph`.

    Returns
    -------
    list of ndarray of int64, shape (M, 2)
        One path per link, (row, col) from a source of one group to a source of another, both inclusive,
        consecutive cells 8-neighbours (without corner cutting unless allowed). Groups that no path can
        join stay apart (a forest).
    """
    src_rc = np.asarray(sources_rc, dtype=np.int64).reshape(-1, 2)
    grp = np.asarray(groups).reshape(-1)
    if len(grp) != len(src_rc):
        raise ValueError(f"sources ({len(src_rc)}) and groups ({len(grp)}) differ in length")
    gid, grp = np.unique(grp, return_inverse=True)
    if gid.size < 2:
        return []
    ok = np.asarray(passable, dtype=bool)
    box = _box(ok)
    r0, c0 = box[0].start, box[1].start
    g = grid_graph(
        ok[box], cell_cost=None if cell_cost is None else cell_cost[box], corner_cutting=corner_cutting
    )
    bw = g.shape[1]
    nodes = g.node_of[(src_rc[:, 0] - r0) * bw + (src_rc[:, 1] - c0)]
    if (nodes < 0).any():
        raise ValueError("every source must be a passable cell")
    dist, pred, origin = dijkstra(
        g.csr, directed=False, indices=nodes, min_only=True, return_predecessors=True
    )
    group_of_node = np.full(len(g.cells), -1, dtype=np.int64)
    group_of_node[nodes] = grp
    a, b = g.src, g.dst
    reach = origin[a] >= 0
    reach &= origin[b] >= 0
    ga = np.where(reach, group_of_node[np.where(reach, origin[a], 0)], -1)
    gb = np.where(reach, group_of_node[np.where(reach, origin[b], 0)], -1)
    cand = reach & (ga != gb)
    if not cand.any():
        return []
    ea, eb = a[cand], b[cand]
    cost = dist[ea] + dist[eb] + g.weight[cand]
    lo, hi = np.minimum(ga[cand], gb[cand]), np.maximum(ga[cand], gb[cand])
    # The cheapest contact of every pair of groups (first after sorting by cost, then by pair).
    order = np.lexsort((cost, hi, lo))
    key = lo[order] * gid.size + hi[order]
    first = order[np.r_[True, key[1:] != key[:-1]]]
    n_g = gid.size
    pair_graph = coo_matrix((cost[first], (lo[first], hi[first])), shape=(n_g, n_g)).tocsr()
    tree = minimum_spanning_tree(pair_graph).tocoo()
    chosen = {(int(i), int(j)) for i, j in zip(tree.row, tree.col, strict=True)}
    paths = []
    for k in first.tolist():
        if (int(lo[k]), int(hi[k])) not in chosen:
            continue
        chosen.discard((int(lo[k]), int(hi[k])))  # a pair's first (cheapest) contact only
        node_path = _trace(pred, int(ea[k]))[::-1] + _trace(pred, int(eb[k]))
        flat = g.cells[np.asarray(node_path, dtype=np.int64)]
        paths.append(np.stack([flat // bw + r0, flat % bw + c0], axis=1))
    return paths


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
        start = int(g.node_of[(s[0] - r0) * bw + (s[1] - c0)])
        dist, pred = dijkstra(
            g.csr, directed=False, indices=start, limit=np.inf if whole else radius, return_predecessors=True
        )
        inside = (tgt[:, 0] >= box[0].start) & (tgt[:, 0] < box[0].stop)
        inside &= (tgt[:, 1] >= box[1].start) & (tgt[:, 1] < box[1].stop)
        cand = np.flatnonzero(inside)
        t_nodes = g.node_of[(tgt[cand, 0] - r0) * bw + (tgt[cand, 1] - c0)]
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
        s_node = int(g.node_of[(sr - r0) * bw + (sc - c0)])
        t_node = int(g.node_of[(tr - r0) * bw + (tc - c0)])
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
