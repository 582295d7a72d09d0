"""The fragment join's search: cheapest paths through the model's probabilities between skeleton pieces.

One multi-source shortest-path search, compiled by numba, from every piece at once over a list of
passable cells: each cell learns its nearest piece (its Voronoi cell in the path metric), each pair of
pieces whose fronts meet has a cheapest contact, and the contacts' minimum spanning tree is the cheapest
way to join the pieces within those cells (Mehlhorn 1988: a minimum spanning tree of the contacts is one
of the pieces' complete shortest-path graph). The pieces are not lists of cells but a label image, read
only next to the passable cells, so a piece of thousands of cells costs nothing.

A cell costs ``1 - p + floor`` for its probability ``p`` (clipped to [0, 1]); a step between two cells
costs its length (1 or sqrt 2; corners may be cut) times the mean of their costs. No step is cheaper
than ``floor``, so the search is Dial's bucket queue with buckets ``floor`` wide (exact distances, O(1)
per step), not a heap. On the join's searches it takes a quarter of the time of scipy's Dijkstra on a
graph built with numpy, which it replaced, and returns the same links.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from companion.maps.gridpaths import first_per_key, tree_pairs

__all__ = ["spanning_paths_labelled"]

_HALF_EDGE = 0.5
_HALF_CORNER = math.sqrt(2.0) * 0.5
# The 8-neighbourhood (row, col offsets); its first four entries are the forward half in raster order.
_DR = np.array([0, 1, 1, 1, -1, -1, -1, 0], dtype=np.int64)
_DC = np.array([1, -1, 0, 1, -1, 0, 1, -1], dtype=np.int64)


def spanning_paths_labelled(
    shape: tuple[int, int],
    cells: np.ndarray,
    labels_flat: np.ndarray,
    group_of_label: np.ndarray,
    prob_flat: np.ndarray,
    floor: float,
) -> list[tuple[np.ndarray, int, int]]:
    """Cheapest 8-connected paths (corner cutting allowed) that join labelled groups of cells into trees.

    ``labels_flat`` int32 (h·w,) labels every cell of the grid, ``group_of_label`` int (L,) maps a label to
    its group (>= 0) or to -1 (not a group). ``cells`` int (N,) sorted unique flat indices: the passable
    cells a path may run through (none of them in a group). ``prob_flat`` float32 (h·w,): a cell costs
    ``1 - clip(p, 0, 1) + floor``, read for the passable cells and the group cells next to them.

    Returns one (path, group a, group b) per edge of the minimum spanning forest of the groups' cheapest
    contacts: the path's passable cells, int64 flat, from next to group a to next to group b. Groups that
    no path joins stay apart.
    """
    if not floor > 0.0:
        raise ValueError(f"floor must be > 0 (the cheapest step), got {floor}")
    h, w = shape
    cells = np.ascontiguousarray(cells, dtype=np.int64)
    n_g = int(group_of_label.max(initial=-1)) + 1
    if n_g < 2 or cells.size == 0:
        return []
    pred, c_a, c_b, c_lo, c_hi, c_cost, c_grp_a = _voronoi_contacts(
        h,
        w,
        cells,
        np.ascontiguousarray(labels_flat, dtype=np.int32),
        np.ascontiguousarray(group_of_label, dtype=np.int64),
        np.ascontiguousarray(prob_flat, dtype=np.float32),
        float(floor),
    )
    if c_cost.size == 0:
        return []
    first = first_per_key(c_lo * n_g + c_hi, c_cost)
    chosen = tree_pairs(c_lo[first], c_hi[first], c_cost[first], n_g)
    links = []
    for k in first.tolist():
        pair = (int(c_lo[k]), int(c_hi[k]))
        if pair not in chosen:
            continue
        chosen.discard(pair)
        nodes = _back(pred, int(c_a[k]))[::-1] + _back(pred, int(c_b[k]))
        group_a = int(c_grp_a[k])
        group_b = pair[1] if group_a == pair[0] else pair[0]
        links.append((cells[np.asarray(nodes, dtype=np.int64)], group_a, group_b))
    return links


def _back(pred: np.ndarray, node: int) -> list[int]:
    """Nodes from ``node`` back to the first cell next to its group (``pred`` -1 there; ``node`` -1: none)."""
    out = []
    while node >= 0:
        out.append(node)
        node = int(pred[node])
    return out


@numba.njit(cache=True, nogil=True)
def _cost(p: float, floor: float) -> float:
    """A cell's cost for its probability."""
    return 1.0 - min(max(p, 0.0), 1.0) + floor


@numba.njit(cache=True, nogil=True)
def _neighbours(w, cells):  # type: ignore[no-untyped-def]
    """Node index int32 (N, 8) of each cell's 8 neighbours among ``cells`` (-1: not passable), in the
    order of ``_DR``/``_DC``, found in one raster-order sweep (a pointer into the next row; no grid-sized
    index, so the search afterwards touches only arrays the size of the cell list)."""
    n = cells.size
    nbr = np.full((n, 8), -1, dtype=np.int32)
    p = 0  # first cell at or after the current cell's south-west neighbour
    for i in range(n):
        f = cells[i]
        c = f % w
        if i + 1 < n and cells[i + 1] == f + 1 and c + 1 < w:  # east (k 0) / west (k 7)
            nbr[i, 0] = i + 1
            nbr[i + 1, 7] = i
        t = f + w - 1
        while p < n and cells[p] < t:
            p += 1
        for k, dc, back in ((1, -1, 6), (2, 0, 5), (3, 1, 4)):  # SW, S, SE and their opposites NE, N, NW
            if c + dc < 0 or c + dc >= w:
                continue
            q = p + dc + 1
            while q > p and (q >= n or cells[q] > f + w + dc):
                q -= 1
            if q < n and cells[q] == f + w + dc:
                nbr[i, k] = q
                nbr[q, back] = i
    return nbr


@numba.njit(cache=True, nogil=True)
def _voronoi_contacts(h, w, cells, labels_flat, group_of_label, prob_flat, floor):  # type: ignore[no-untyped-def]
    """The multi-source search and the contacts between the groups' fronts.

    Returns ``pred`` int64 (N,) (the previous passable node on the cheapest path from the cell's group,
    -1 where the path enters from the group) and the contacts: node on the side of group a, node on the
    side of group b (-1 where b's cell itself is touched), (lo, hi) groups, cost, group a."""
    n = cells.size
    nbr = _neighbours(w, cells)
    cost = np.empty(n, dtype=np.float64)
    for i in range(n):
        cost[i] = _cost(np.float64(prob_flat[cells[i]]), floor)
    dist = np.full(n, np.inf)
    pred = np.full(n, -1, dtype=np.int64)
    origin = np.full(n, -1, dtype=np.int64)
    # Dial's bucket queue: buckets of width ``floor``, the cheapest step, so no cell can lower another of
    # its own bucket and the buckets may be emptied in any order (the distances stay exact); a ring of
    # buckets spans the costliest step.
    width = floor
    n_buckets = int(_HALF_CORNER * 2.0 * (1.0 + floor) / width) + 2
    head = np.full(n_buckets, -1, dtype=np.int64)
    cap = 9 * n + 16
    nxt = np.empty(cap, dtype=np.int64)
    node = np.empty(cap, dtype=np.int64)
    used = 0
    # Sources: every passable cell next to a group, at the cost of its cheapest step out of one (only
    # the neighbours that are not passable cells can be a group's).
    by_group = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        r, c = cells[i] // w, cells[i] % w
        for k in range(8):
            if nbr[i, k] >= 0:
                continue
            rr, cc = r + _DR[k], c + _DC[k]
            if rr < 0 or rr >= h or cc < 0 or cc >= w:
                continue
            nb = rr * w + cc
            g = group_of_label[labels_flat[nb]]
            if g < 0:
                continue
            by_group[i] = True
            half = _HALF_CORNER if _DR[k] != 0 and _DC[k] != 0 else _HALF_EDGE
            d = half * (cost[i] + _cost(np.float64(prob_flat[nb]), floor))
            if d < dist[i]:
                dist[i] = d
                origin[i] = g
        if origin[i] >= 0:
            b = int(dist[i] / width) % n_buckets
            node[used], nxt[used] = i, head[b]
            head[b] = used
            used += 1
    done = np.zeros(n, dtype=np.bool_)
    live = used
    current = 0
    while live > 0:
        b = current % n_buckets
        while head[b] >= 0:
            e = head[b]
            head[b] = nxt[e]
            live -= 1
            i = node[e]
            if done[i]:
                continue
            done[i] = True
            d = dist[i]
            for k in range(8):
                j = nbr[i, k]
                if j < 0 or done[j]:
                    continue
                half = _HALF_CORNER if _DR[k] != 0 and _DC[k] != 0 else _HALF_EDGE
                nd = d + half * (cost[i] + cost[j])
                if nd < dist[j]:
                    dist[j] = nd
                    pred[j] = i
                    origin[j] = origin[i]
                    bj = int(nd / width) % n_buckets
                    node[used], nxt[used] = j, head[bj]
                    head[bj] = used
                    used += 1
                    live += 1
        current += 1
    # Contacts: a forward step between cells reached from different groups, or a step from a reached cell
    # into a group other than its own.
    m = 0
    out_a = np.empty(8 * n, dtype=np.int64)
    out_b = np.empty(8 * n, dtype=np.int64)
    out_lo = np.empty(8 * n, dtype=np.int64)
    out_hi = np.empty(8 * n, dtype=np.int64)
    out_cost = np.empty(8 * n, dtype=np.float64)
    out_ga = np.empty(8 * n, dtype=np.int64)
    for i in range(n):
        o = origin[i]
        if o < 0:
            continue
        for k in range(4):
            j = nbr[i, k]
            if j < 0 or origin[j] < 0 or origin[j] == o:
                continue
            half = _HALF_CORNER if _DR[k] != 0 and _DC[k] != 0 else _HALF_EDGE
            out_a[m], out_b[m] = i, j
            out_lo[m], out_hi[m] = min(o, origin[j]), max(o, origin[j])
            out_cost[m] = dist[i] + dist[j] + half * (cost[i] + cost[j])
            out_ga[m] = o
            m += 1
        if not by_group[i]:
            continue
        r, c = cells[i] // w, cells[i] % w
        for k in range(8):
            rr, cc = r + _DR[k], c + _DC[k]
            if nbr[i, k] >= 0 or rr < 0 or rr >= h or cc < 0 or cc >= w:
                continue
            nb = rr * w + cc
            g = group_of_label[labels_flat[nb]]
            if g < 0 or g == o:
                continue
            half = _HALF_CORNER if _DR[k] != 0 and _DC[k] != 0 else _HALF_EDGE
            out_a[m], out_b[m] = i, -1
            out_lo[m], out_hi[m] = min(o, g), max(o, g)
            out_cost[m] = dist[i] + half * (cost[i] + _cost(np.float64(prob_flat[nb]), floor))
            out_ga[m] = o
            m += 1
    return pred, out_a[:m], out_b[:m], out_lo[:m], out_hi[:m], out_cost[:m], out_ga[:m]
