"""The fragment join's search: cheapest paths through the model's probabilities between skeleton pieces.

One multi-source shortest-path search, compiled (numba, :mod:`companion.maps.cell_search`), from every
piece at once over a list of passable cells: each cell learns its nearest piece (its Voronoi cell in the
path metric), each pair of pieces whose fronts meet has a cheapest contact, and the contacts' minimum
spanning tree is the cheapest way to join the pieces within those cells (Mehlhorn 1988: a minimum
spanning tree of the contacts is one of the pieces' complete shortest-path graph). The pieces are not
lists of cells but a label image, read only next to the passable cells, so a piece of thousands of cells
costs nothing; a component of the passable cells next to fewer than two pieces is not searched at all. The
spanning tree (Kruskal, :func:`companion.maps.cell_search.spanning_forest`) and the traced paths come out
of the same compiled code, as arrays (:class:`Links`).

A cell costs ``1 - p + floor`` for its probability ``p`` (clipped to [0, 1]); a step between two cells
costs its length (1 or sqrt 2; corners may be cut) times the mean of their costs. On the join's searches
it takes a fifth of the time of scipy's Dijkstra on a graph built with numpy, which it replaced, and
returns the same links.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from companion.maps.cell_search import (
    DC,
    DR,
    components,
    contacts,
    dial,
    neighbours,
    row_of,
    spanning_forest,
    step_half,
    trace_links,
)
from companion.maps.gridpaths import first_per_key

__all__ = ["Links", "spanning_paths_labelled"]


@dataclass(frozen=True)
class Links:
    """Paths that join groups: path ``k`` is ``cells[offsets[k]:offsets[k + 1]]`` (int64 flat cells, from
    next to group ``group_a[k]`` to next to group ``group_b[k]``)."""

    cells: np.ndarray
    offsets: np.ndarray
    group_a: np.ndarray
    group_b: np.ndarray

    @property
    def count(self) -> int:
        return int(self.group_a.size)

    def paths(self) -> list[tuple[np.ndarray, int, int]]:
        """(path, group a, group b) per link."""
        o = self.offsets.tolist()
        return [
            (self.cells[o[k] : o[k + 1]], int(a), int(b))
            for k, (a, b) in enumerate(zip(self.group_a.tolist(), self.group_b.tolist(), strict=True))
        ]


_NO_LINKS = Links(np.zeros(0, np.int64), np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64))


def spanning_paths_labelled(
    shape: tuple[int, int],
    cells: np.ndarray,
    labels_flat: np.ndarray,
    group_of_label: np.ndarray,
    prob_flat: np.ndarray,
    floor: float,
) -> Links:
    """Cheapest 8-connected paths (corner cutting allowed) that join labelled groups of cells into trees.

    ``labels_flat`` int32 (h·w,) labels every cell of the grid, ``group_of_label`` int (L,) maps a label to
    its group (>= 0) or to -1 (not a group). ``cells`` int (N,) sorted unique flat indices: the passable
    cells a path may run through (none of them in a group). ``prob_flat`` float32 (h·w,): a cell costs
    ``1 - clip(p, 0, 1) + floor``, read for the passable cells and the group cells next to them.

    Returns one link per edge of the minimum spanning forest of the groups' cheapest contacts (ties to
    the smaller pair of groups), in the order of their pairs: the path's passable cells, from next to
    group a to next to group b. Groups that no path joins stay apart.
    """
    if not floor > 0.0:
        raise ValueError(f"floor must be > 0 (the cheapest step), got {floor}")
    h, w = shape
    cells = np.ascontiguousarray(cells, dtype=np.int64)
    n_g = int(group_of_label.max(initial=-1)) + 1
    if n_g < 2 or cells.size == 0:
        return _NO_LINKS
    ok, pred, c_a, c_b, c_ga, c_gb, c_cost = _voronoi_contacts(
        h,
        w,
        cells,
        np.ascontiguousarray(labels_flat, dtype=np.int32),
        np.ascontiguousarray(group_of_label, dtype=np.int64),
        np.ascontiguousarray(prob_flat, dtype=np.float32),
        float(floor),
    )
    if not ok:
        raise ValueError(f"floor {floor} is too small next to the costliest cell (1 + floor)")
    if c_cost.size == 0:
        return _NO_LINKS
    # Each pair's cheapest contact (the first among equals), then Kruskal over them by (cost, pair).
    lo, hi = np.minimum(c_ga, c_gb), np.maximum(c_ga, c_gb)
    first = first_per_key(lo * n_g + hi, c_cost)  # by pair
    by_cost = np.argsort(c_cost[first], kind="stable")  # the firsts are by pair: ties go to the smaller
    chosen = spanning_forest(lo[first], hi[first], by_cost, n_g)
    picked = first[chosen]
    path_cells, offsets = trace_links(pred, cells, c_a[picked], c_b[picked])
    return Links(path_cells, offsets, c_ga[picked], c_gb[picked])


@numba.njit(cache=True, nogil=True)
def _cost(p: float, floor: float) -> float:
    """A cell's cost for its probability."""
    return 1.0 - min(max(p, 0.0), 1.0) + floor


@numba.njit(cache=True, nogil=True)
def _voronoi_contacts(h, w, cells, labels_flat, group_of_label, prob_flat, floor):  # type: ignore[no-untyped-def]
    """The multi-source search and the contacts between the groups' fronts.

    Returns whether the search ran (the costs' range fits :func:`dial`'s buckets), ``pred`` int64 (N,)
    (the previous passable node on the cheapest path from the cell's group, -1 where the path enters from
    the group) and the contacts: the node on the side of group a, the node on the side of group b (-1
    where b's own cell is touched), groups a and b, cost."""
    n = cells.size
    nbr = neighbours(w, cells, True)
    cost = np.empty(n, dtype=np.float64)
    for i in range(n):
        cost[i] = _cost(np.float64(prob_flat[cells[i]]), floor)
    dist = np.full(n, np.inf)
    pred = np.full(n, -1, dtype=np.int64)
    origin = np.full(n, -1, dtype=np.int64)
    # Seeds: every passable cell next to a group, at the cost of its cheapest step out of one (only the
    # neighbours that are not passable cells can be a group's). Every such step is kept: after the search,
    # a step into a group other than the cell's own is a contact.
    step_node = np.empty(8 * n, dtype=np.int64)
    step_group = np.empty(8 * n, dtype=np.int64)
    step_cost = np.empty(8 * n, dtype=np.float64)
    n_steps = 0
    by_group = np.zeros(n, dtype=np.bool_)
    r = row_start = 0
    for i in range(n):
        r, row_start = row_of(cells[i], w, r, row_start)
        c = cells[i] - row_start
        for k in range(8):
            rr, cc = r + DR[k], c + DC[k]
            if nbr[i, k] >= 0 or rr < 0 or rr >= h or cc < 0 or cc >= w:
                continue
            nb = rr * w + cc
            g = group_of_label[labels_flat[nb]]
            if g < 0:
                continue
            by_group[i] = True
            d = step_half(k) * (cost[i] + _cost(np.float64(prob_flat[nb]), floor))
            step_node[n_steps], step_group[n_steps], step_cost[n_steps] = i, g, d
            n_steps += 1
            if d < dist[i]:
                dist[i] = d
                origin[i] = g
    # Only components of the passable cells next to two groups or more can join any: the others are not
    # searched (their seeds' fronts would meet no other group's).
    comp = components(nbr)
    first_group = np.full(n, -1, dtype=np.int64)
    joins = np.zeros(n, dtype=np.bool_)
    for t in range(n_steps):
        c, g = comp[step_node[t]], step_group[t]
        if first_group[c] < 0:
            first_group[c] = g
        elif first_group[c] != g:
            joins[c] = True
    seeds = np.flatnonzero(by_group)
    seeds = seeds[joins[comp[seeds]]]
    if not dial(nbr, cost, dist, pred, origin, seeds):
        return False, pred, pred[:0], pred[:0], pred[:0], pred[:0], cost[:0]
    # Contacts: a forward step between cells reached from different groups, or a step from a reached cell
    # into a group other than its own.
    cross_a, cross_b, cross_cost = contacts(nbr, cost, dist, origin)
    into = np.flatnonzero(step_group[:n_steps] != origin[step_node[:n_steps]])
    out_a = np.concatenate((cross_a, step_node[into]))
    out_b = np.concatenate((cross_b, np.full(into.size, -1, dtype=np.int64)))
    out_cost = np.concatenate((cross_cost, dist[step_node[into]] + step_cost[into]))
    out_gb = np.concatenate((origin[cross_b], step_group[into]))
    return True, pred, out_a, out_b, origin[out_a], out_gb, out_cost
