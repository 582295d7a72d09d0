"""Cheapest 8-connected grid paths: the planner's grid searches.

Repair's grid bridges, a query's grid lead-in to the roadmap and the grid A* baseline all ask the same
question: the cheapest 8-connected path through passable cells from a set of sources to a set of targets.

* a step to an edge neighbour costs 1, to a corner neighbour sqrt(2);
* without ``corner_cutting`` (the default, the MovingAI rule) a diagonal step exists only where both
  orthogonal cells it passes between are passable, so the graph itself has no corner-cutting edge.

Functions:

* :func:`spanning_paths` (a mask): many source groups at once, compiled (numba,
  :mod:`companion.maps.cell_search`: Dial's bucket queue over the list of passable cells). One
  multi-source pass from all sources gives every cell its nearest group, each pair of groups whose
  fronts touch has a cheapest contact, and ``links`` picks among the contacts: their minimum spanning
  tree (the default) or each group's cheapest (a Borůvka round, what repair uses); the picked links are
  traced back through the predecessors.
* :func:`nearest_path`: from one cell to the nearest (by path) of a set of targets: a compiled Dijkstra
  (numba, :func:`_grid_search`) that stops when it closes the first target.
* :func:`shortest_path`: start to goal, exact (the grid A* baseline): the same compiled search as an A*
  with the octile heuristic (consistent on this grid, so the length is optimal), on the heap of
  :mod:`companion.maps.cell_search` (ties to the deeper entry).

Both touch only the cells they reach (their arrays are the grid's size, but a page is only written when
the search gets there).

Cells are (row, col); lengths are in cells.
"""

from __future__ import annotations

import math
from typing import Literal

import numba
import numpy as np

from companion.maps.cell_search import (
    DC,
    DR,
    contacts,
    dial,
    heap_pop,
    heap_push,
    neighbours,
    spanning_forest,
    trace,
    trace_links,
)

__all__ = [
    "spanning_paths",
    "spanning_links",
    "first_per_key",
    "nearest_path",
    "shortest_path",
    "SQRT2",
]

SQRT2 = math.sqrt(2.0)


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
    corner_cutting : bool
        Allow a diagonal step between two blocked orthogonal cells (False: the MovingAI rule).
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
    :func:`spanning_links` gives the same paths as flat arrays.
    """
    cells, offsets = spanning_links(passable, sources_rc, groups, corner_cutting=corner_cutting, links=links)
    w = np.asarray(passable).shape[1]
    rc = np.stack([cells // w, cells % w], axis=1)
    return [rc[a:b] for a, b in zip(offsets[:-1].tolist(), offsets[1:].tolist(), strict=True)]


def spanning_links(
    passable: np.ndarray,
    sources_rc: np.ndarray,
    groups: np.ndarray,
    *,
    corner_cutting: bool = False,
    links: Literal["tree", "nearest"] = "tree",
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`spanning_paths` as arrays: (cells int64, the paths' flat cells ``row * W + col`` one after
    another; offsets int64 (M + 1,), path ``k`` is ``cells[offsets[k]:offsets[k + 1]]``), in the same
    order (by pair of groups)."""
    none = (np.zeros(0, dtype=np.int64), np.zeros(1, dtype=np.int64))
    src_rc = np.asarray(sources_rc, dtype=np.int64).reshape(-1, 2)
    gid, grp = np.unique(np.asarray(groups).reshape(-1), return_inverse=True)
    if len(grp) != len(src_rc):
        raise ValueError(f"sources ({len(src_rc)}) and groups ({len(grp)}) differ in length")
    n_g = gid.size
    if n_g < 2:
        return none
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
        return none
    lo, hi = np.minimum(origin[a], origin[b]), np.maximum(origin[a], origin[b])
    # The cheapest contact of every pair of groups (first after sorting by pair, then cost).
    best = first_per_key(lo * n_g + hi, c_cost)
    lo_b, hi_b = lo[best], hi[best]
    by_cost = np.lexsort((hi_b, lo_b, c_cost[best]))
    if links == "nearest":
        chosen = _cheapest_per_group(lo_b, hi_b, by_cost, n_g)  # Borůvka's round: all in the tree
    else:
        chosen = spanning_forest(lo_b, hi_b, by_cost, n_g)
    picked = best[chosen]
    return trace_links(pred, cells, a[picked], b[picked])


@numba.njit(cache=True, nogil=True)
def _cheapest_per_group(lo, hi, order, n):  # type: ignore[no-untyped-def]
    """Bool (M,): the pairs ``(lo[k], hi[k])`` (groups < ``n``) that are some group's cheapest, taking
    them in ``order`` (by cost, ties by pair): a pair is kept while one of its groups has none yet."""
    seen = np.zeros(n, dtype=np.bool_)
    chosen = np.zeros(lo.size, dtype=np.bool_)
    for k in order:
        if not seen[lo[k]] or not seen[hi[k]]:
            chosen[k] = True
        seen[lo[k]] = True
        seen[hi[k]] = True
    return chosen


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
    ok = np.ascontiguousarray(passable, dtype=bool)
    tgt = np.asarray(targets_rc, dtype=np.int64).reshape(-1, 2)
    s = np.array(source_rc, dtype=np.int64)
    if tgt.size == 0 or not ok[s[0], s[1]]:
        return None
    h, w = ok.shape
    inside = (tgt[:, 0] >= 0) & (tgt[:, 0] < h) & (tgt[:, 1] >= 0) & (tgt[:, 1] < w)
    flat = tgt[:, 0] * w + tgt[:, 1]
    targets = np.zeros(h * w, dtype=bool)
    targets[flat[inside]] = True
    reached, _, path = _grid_search(ok, int(s[0] * w + s[1]), -1, targets)
    if reached < 0:
        return None
    return np.stack([path // w, path % w], axis=1), int(np.flatnonzero(inside & (flat == reached))[0])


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
    ok = np.ascontiguousarray(passable, dtype=bool)
    h, w = ok.shape
    (sr, sc), (tr, tc) = (int(v) for v in start_rc), (int(v) for v in goal_rc)
    reached, _, path = _grid_search(ok, sr * w + sc, tr * w + tc, np.zeros(0, dtype=bool))
    if reached < 0:
        return None
    return np.stack([path // w, path % w], axis=1)


@numba.njit(cache=True, nogil=True)
def _grid_search(ok, s, goal, targets):  # type: ignore[no-untyped-def]
    """8-connected search over ``ok`` bool (H, W) without corner cutting (steps 1 and sqrt 2) from flat
    cell ``s``: A* with the octile heuristic to flat cell ``goal`` (``targets`` unused), or, with
    ``goal`` < 0, Dijkstra until the first cell of ``targets`` bool (H·W,) is closed. Returns (reached flat
    cell or -1, its cost, path int64 of flat cells from s). Arrays of the grid's size are allocated but
    only the cells reached are written (their pages only are touched)."""
    h, w = ok.shape
    n = h * w
    seen = np.zeros(n, dtype=np.uint8)  # 1: queued, 2: closed
    cost = np.empty(n, dtype=np.float64)
    pred = np.empty(n, dtype=np.int64)
    gr, gc = (goal // w, goal % w) if goal >= 0 else (0, 0)
    cap = 1024
    keys = np.empty(cap, dtype=np.float64)
    deep = np.empty(cap, dtype=np.float64)
    vals = np.empty(cap, dtype=np.int64)
    cost[s], pred[s], seen[s] = 0.0, -1, 1
    keys[0], deep[0], vals[0] = 0.0, 0.0, s
    size = 1
    reached = -1
    while size > 0:
        v, gv = vals[0], deep[0]
        size = heap_pop(keys, deep, vals, size)
        if seen[v] == 2 or gv > cost[v]:
            continue
        seen[v] = 2
        if (goal >= 0 and v == goal) or (goal < 0 and targets[v]):
            reached = v
            break
        r, c = v // w, v % w
        for k in range(8):
            rr, cc = r + DR[k], c + DC[k]
            if rr < 0 or rr >= h or cc < 0 or cc >= w or not ok[rr, cc]:
                continue
            diagonal = DR[k] != 0 and DC[k] != 0
            if diagonal and not (ok[r, cc] and ok[rr, c]):  # no corner cutting
                continue
            u = rr * w + cc
            if seen[u] == 2:
                continue
            nc = cost[v] + (SQRT2 if diagonal else 1.0)
            if seen[u] == 1 and nc >= cost[u]:
                continue
            cost[u], pred[u], seen[u] = nc, v, 1
            f = nc
            if goal >= 0:
                a, b = abs(rr - gr), abs(cc - gc)
                f += max(a, b) + (SQRT2 - 1.0) * min(a, b)
            if size == cap:  # grow the heap
                cap *= 2
                keys = np.concatenate((keys, np.empty(cap - size)))
                deep = np.concatenate((deep, np.empty(cap - size)))
                vals = np.concatenate((vals, np.empty(cap - size, dtype=np.int64)))
            size = heap_push(keys, deep, vals, size, f, nc, u)
    if reached < 0:
        return -1, np.inf, np.zeros(0, dtype=np.int64)
    return reached, cost[reached], trace(pred, reached)[::-1]
