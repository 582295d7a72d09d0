"""Roadmap repair, beyond the paper: a learned skeleton breaks, so join what it broke.

Wherever a free region holds more than one roadmap component, the components are joined: first by the
shortest collision-free straight bridges between their vertices (Kruskal over candidate pairs, each vertex
with its nearest others in its region, :func:`companion.roadmap.nearby.nearest_others`, taken from the
k-NN graph's own search where they all lie in the region; shortest first, a segment checked only while
its two sets are apart), then, for
components that no straight segment can join, by grid paths whose cells become vertices: first the
one-cell corner bridges (two vertices diagonal to each other whose segment grazes an occupied cell's
corner, joined through the free cell beside both, as a skeleton in a two-cell corridor or beside a speck
of noise needs them by the thousand), then the rest in Borůvka rounds: one multi-source shortest-path pass
(:func:`companion.maps.gridpaths.spanning_links`, 8-connected, no corner cutting) within a box around the
components but the largest gives each cell its nearest vertex, and every component takes its cheapest
contact with another's front; the box grows when a component finds none in it (or a round joins nothing).
A free region without any vertex gets one at its most open cell (the maximum of the distance transform).
Afterwards every free region holds exactly one component, so every query whose start and goal share a
free region has a path.
"""

from __future__ import annotations

import numba
import numpy as np

from companion.maps.arrays import unique_sorted
from companion.maps.cell_search import root, union_by_size
from companion.maps.gridpaths import spanning_links
from companion.maps.regions import region_boxes
from companion.roadmap.collision import doubled_segments_blocked, segment_tables
from companion.roadmap.components import component_ids
from companion.roadmap.nearby import nearest_others

__all__ = ["REPAIR_CANDIDATES", "repair_roadmap"]

REPAIR_CANDIDATES = 8  # candidate straight bridges: each vertex to this many nearest of its region
# Grid bridges are first searched within this many cells of the components to be joined (doubled while a
# component finds no other within it): a bridge is short next to the region it crosses.
_BRIDGE_RADIUS_PX = 32
_KRUSKAL_BATCH = 256  # straight-bridge candidates checked at a time (the sets still apart among them)
_SPECK_BOX_CELLS = 64  # a free region whose box grown by one cell holds at most this many is a speck


def repair_roadmap(
    free: np.ndarray,
    labels: np.ndarray,
    vertices_rc: np.ndarray,
    edges: np.ndarray,
    *,
    neighbours: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
    """Join the roadmap's components within each free region.

    Parameters
    ----------
    free : bool (H, W)
    labels : int (H, W)
        4-connected free-region labels, 0 = not free.
    vertices_rc : int (V, 2)
    edges : int (E, 2)
    neighbours : int (V, >= REPAIR_CANDIDATES), optional
        The vertices' ``nearest_others`` over the whole map, where the caller has them (the k-NN graph's
        search): a vertex whose nearest all lie in its region has them as its region's nearest, so only
        the others are searched again.

    Returns
    -------
    vertices_rc, edges, report
        The repaired graph (old vertices keep their indices) and counts of what was added.
    """
    occupied = ~free
    v_arr = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    e_arr = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    report = {"seeded_regions": 0, "straight_bridges": 0, "grid_bridges": 0, "grid_bridge_vertices": 0}
    n_regions = int(labels.max()) if labels.size else 0
    region_of = labels[v_arr[:, 0], v_arr[:, 1]]
    # Free regions with no vertex at all get one at their most open cell.
    present = np.zeros(n_regions + 1, dtype=bool)
    present[region_of] = True
    missing = np.flatnonzero(~present[1:]) + 1
    boxes = None  # the regions' bounding boxes, computed when needed
    if missing.size:
        boxes = region_boxes(labels, n_regions)
        best = _most_open_cells(free, labels, missing, boxes)
        v_arr = np.concatenate([v_arr, best])
        region_of = labels[v_arr[:, 0], v_arr[:, 1]]
        report["seeded_regions"] = int(missing.size)
    comp = component_ids(len(v_arr), e_arr)
    # Regions whose vertices span several components.
    pairs = unique_sorted(region_of.astype(np.int64) * (len(v_arr) + 1) + comp)
    regions, per_region = np.unique(pairs // (len(v_arr) + 1), return_counts=True)
    broken = regions[per_region > 1]
    if broken.size == 0:
        return v_arr, e_arr, report
    if boxes is None:
        boxes = region_boxes(labels, n_regions)
    vertex_label = comp.astype(np.int64)  # each vertex's component label (a grid-bridge vertex: its link's)
    new_edges: list[np.ndarray] = []  # straight bridges and grid-bridge steps (vertex id pairs)
    # The vertex id of each cell, -1 for none (int32 unless the map has 2**31 cells: ids stay below the
    # count of free cells; a 9-million-cell map's int64 table took 50 ms to fill).
    vertex_at = np.full(free.shape, -1, dtype=np.int32 if free.size < 2**31 else np.int64)
    vertex_at[v_arr[:, 0], v_arr[:, 1]] = np.arange(len(v_arr))
    added: list[np.ndarray] = []  # grid-bridge cells that became vertices, in id order
    n_vertices = len(v_arr)
    tables = None  # what the straight bridges' collision checks read (collision.segment_tables)
    by_region = np.argsort(region_of, kind="stable")
    first = np.searchsorted(region_of[by_region], broken)
    last = np.searchsorted(region_of[by_region], broken, side="right")
    rank = None  # each vertex's position among its region's vertices, for the map-wide neighbours
    if neighbours is not None:
        ordered = region_of[by_region]
        starts = np.maximum.accumulate(
            np.where(np.r_[True, ordered[1:] != ordered[:-1]], np.arange(ordered.size), 0)
        )
        rank = np.empty(len(v_arr), dtype=np.int64)
        rank[by_region] = np.arange(ordered.size) - starts
    for region, i0, i1 in zip(broken.tolist(), first.tolist(), last.tolist(), strict=True):
        idx = by_region[i0:i1]
        # Candidate straight bridges: each vertex to its nearest vertices of the region in other components,
        # shortest first; Kruskal over the components takes those whose segment is free: a union-find over
        # the region's component labels (``names``), a set's root the larger (ties: the smaller label).
        names = unique_sorted(comp[idx])
        parent, size = np.arange(names.size), np.ones(names.size, dtype=np.int64)
        group = _positions(names, comp[idx])  # each vertex's union-find element (its label's place)
        region_rc = v_arr[idx]
        nb = _region_neighbours(region_rc, idx, region_of, neighbours, rank)
        near, far, d2, in_order = _bridge_candidates(region_rc, nb, group)
        if not in_order:
            order = np.argsort(d2, kind="stable")
            near, far = near[order], far[order]
        if tables is None or tables[0].size == 0:  # the summed-area table: once, when it pays
            tables = segment_tables(occupied, near.size)
        merged = _kruskal_bridges(occupied, tables, region_rc, near, far, group, parent, size)
        new_edges.append(np.sort(np.stack([idx[near[merged]], idx[far[merged]]], axis=1), axis=1))
        report["straight_bridges"] += int(merged.sum())
        # What straight segments could not join: grid paths, in rounds of one multi-source pass over the
        # region each (every component's cheapest link to another, Borůvka's rounds; a later round also
        # starts from the cells of the earlier rounds' bridges).
        roots = _roots(parent, names, group)
        if np.all(roots == roots[0]):
            continue
        # Corner bridges: two vertices diagonal to each other whose segment grazes an occupied cell at
        # the corner (a skeleton in a corridor two cells wide, or beside a speck of noise, breaks there by
        # the thousand) are joined through the free cell beside both: the shortest grid bridge there is.
        corner_cells, corner_edges, corner_label = _corner_bridges(
            free, vertex_at, region_rc, idx, vertex_label, names, parent, size, n_vertices
        )
        if corner_cells.shape[0]:
            n_vertices += corner_cells.shape[0]
            vertex_label = np.concatenate([vertex_label, corner_label])
            added.append(corner_cells)
            new_edges.append(corner_edges)
            region_rc = np.concatenate([region_rc, corner_cells])
            group = np.concatenate([group, np.searchsorted(names, corner_label)])
            report["grid_bridges"] += corner_cells.shape[0]
            report["grid_bridge_vertices"] += corner_cells.shape[0]
            roots = _roots(parent, names, group)
            if np.all(roots == roots[0]):
                continue
        rs, r_stop, cs, c_stop = boxes[region].tolist()
        box = (slice(rs, r_stop), slice(cs, c_stop))
        in_region = labels[box] == region
        local = region_rc - (rs, cs)
        radius = _BRIDGE_RADIUS_PX
        while True:
            passable, whole = _bridge_domain(in_region, local, roots, radius)
            inside = passable[local[:, 0], local[:, 1]]
            before = unique_sorted(roots).size
            minor = unique_sorted(roots[inside]).size - 1  # the components that have to reach another
            cells, offsets = spanning_links(passable, local[inside], roots[inside], links="nearest")
            n_links = offsets.size - 1
            if n_links:
                rows, cols = cells // passable.shape[1] + rs, cells % passable.shape[1] + cs
                ids = vertex_at[rows, cols]
                # The ends are vertices; inner cells may be earlier bridges' cells, or this round's: a new
                # cell becomes a vertex where it first appears (ids in the links' order).
                fresh = np.flatnonzero(ids < 0)
                _, at = np.unique(rows[fresh] * free.shape[1] + cols[fresh], return_index=True)
                fresh = fresh[np.sort(at)]
                vertex_at[rows[fresh], cols[fresh]] = n_vertices + np.arange(fresh.size)
                n_vertices += fresh.size
                ids = vertex_at[rows, cols]
                link_of = np.repeat(np.arange(n_links), np.diff(offsets))
                end_a, end_b = vertex_label[ids[offsets[:-1]]], vertex_label[ids[offsets[1:] - 1]]
                _merge_pairs(parent, size, np.searchsorted(names, end_a), np.searchsorted(names, end_b))
                new_label = end_a[link_of[fresh]]  # a new vertex takes the label of its link's a end
                vertex_label = np.concatenate([vertex_label, new_label])
                added.append(np.stack([rows[fresh], cols[fresh]], axis=1))
                local = np.concatenate([local, np.stack([rows[fresh] - rs, cols[fresh] - cs], axis=1)])
                group = np.concatenate([group, np.searchsorted(names, new_label)])
                within = link_of[:-1] == link_of[1:]  # consecutive cells of one link
                new_edges.append(np.sort(np.stack([ids[:-1][within], ids[1:][within]], axis=1), axis=1))
                report["grid_bridges"] += n_links
                report["grid_bridge_vertices"] += int(fresh.size)
            roots = _roots(parent, names, group)
            after = unique_sorted(roots).size
            if after == 1 or (whole and after == before):
                break
            if n_links < minor or after == before:  # some found no other within reach: farther
                radius *= 2
    v_all = np.concatenate([v_arr, *added]) if added else v_arr
    return v_all, _with_edges(e_arr, np.concatenate(new_edges), len(v_all)), report


def _with_edges(edges: np.ndarray, more: np.ndarray, n_vertices: int) -> np.ndarray:
    """The distinct rows of ``edges`` and ``more`` (int (E, 2)), sorted by (first, second). Where
    ``edges`` is sorted and distinct already (the k-NN graph's), the few ``more`` are merged into it."""
    base = edges[:, 0] * n_vertices + edges[:, 1]
    key = unique_sorted(more[:, 0] * n_vertices + more[:, 1])
    if not (base[1:] > base[:-1]).all():
        key = unique_sorted(np.concatenate([base, key]))
        return np.stack([key // n_vertices, key % n_vertices], axis=1)
    at = np.searchsorted(base, key)
    fresh = base[np.minimum(at, base.size - 1)] != key if base.size else np.ones(key.size, dtype=bool)
    key, at = key[fresh], at[fresh]
    return _insert_rows(edges, at, np.stack([key // n_vertices, key % n_vertices], axis=1))


@numba.njit(cache=True, nogil=True)
def _insert_rows(rows, at, more):  # type: ignore[no-untyped-def]
    """``np.insert(rows, at, more, axis=0)`` for ``at`` ascending, in one pass."""
    out = np.empty((rows.shape[0] + more.shape[0], rows.shape[1]), dtype=rows.dtype)
    i = j = 0
    for o in range(out.shape[0]):
        if j < at.size and at[j] == i:
            for c in range(out.shape[1]):
                out[o, c] = more[j, c]
            j += 1
        else:
            for c in range(out.shape[1]):
                out[o, c] = rows[i, c]
            i += 1
    return out


def _region_neighbours(
    region_rc: np.ndarray,
    idx: np.ndarray,
    region_of: np.ndarray,
    neighbours: np.ndarray | None,
    rank: np.ndarray | None,
) -> np.ndarray:
    """Each of one region's vertices (ids ``idx``, ascending; cells ``region_rc``) with its
    ``REPAIR_CANDIDATES`` nearest others in the region, as positions in ``idx`` (nearest first, ties to the
    smaller id): from the map-wide ``neighbours`` (``rank``: each vertex's position in its region) where
    all of a vertex's lie in its region (the same list: the region's vertices are among the map's, and
    ids keep their order), else searched."""
    k = min(REPAIR_CANDIDATES, idx.size - 1)
    if (
        neighbours is None
        or rank is None
        or k < REPAIR_CANDIDATES
        or neighbours.shape[1] < k
        or idx[-1] >= len(neighbours)  # a vertex repair seeded (alone in its region: not here in practice)
    ):
        return nearest_others(region_rc, REPAIR_CANDIDATES)
    out, redo = _neighbours_within(neighbours, idx, k, region_of, rank)
    if redo.size:
        out[redo] = nearest_others(region_rc, k, which=redo)
    return out


@numba.njit(cache=True, nogil=True)
def _neighbours_within(neighbours, idx, k, region_of, rank):  # type: ignore[no-untyped-def]
    """(the first ``k`` of each of ``idx``'s ``neighbours`` as positions in their region (``rank``),
    int64 (N, k); the positions whose k do not all lie in their region, whose rows are left unset)."""
    n = idx.size
    out = np.empty((n, k), dtype=np.int64)
    redo = np.empty(n, dtype=np.int64)
    m = 0
    for p in range(n):
        region = region_of[idx[p]]
        for j in range(k):
            q = neighbours[idx[p], j]
            if region_of[q] != region:
                redo[m] = p
                m += 1
                break
            out[p, j] = rank[q]
    return out, redo[:m]


@numba.njit(cache=True, nogil=True)
def _bridge_candidates(rc, nb, group):  # type: ignore[no-untyped-def]
    """The candidate straight bridges of one region: each vertex (cells ``rc`` (N, 2)) to each of its
    nearest others ``nb`` (N, k) (positions) in another component (``group`` (N,): a union-find element
    per component), each pair once (where it first appears, vertex by vertex), shortest first (ties in
    that order). Returns (near, far) int64 positions, their squared lengths, and whether they are in that
    order (else the caller sorts them, stably, by squared length)."""
    n, k = nb.shape
    near = np.empty(n * k, dtype=np.int64)
    far = np.empty(n * k, dtype=np.int64)
    d2 = np.empty(n * k, dtype=np.int64)
    m = 0
    longest = 0
    for p in range(n):
        for j in range(k):
            q = nb[p, j]
            if group[q] == group[p]:
                continue
            if q < p:  # listed from q's side already if p is among q's nearest
                seen = False
                for t in range(k):
                    if nb[q, t] == p:
                        seen = True
                        break
                if seen:
                    continue
            dr, dc = rc[p, 0] - rc[q, 0], rc[p, 1] - rc[q, 1]
            near[m], far[m], d2[m] = p, q, dr * dr + dc * dc
            longest = max(longest, d2[m])
            m += 1
    # Stable order by squared length (the same order as by length): counting sort over a small range, else
    # left to the caller (numpy's sort: a compiled sort costs seconds of compilation).
    if longest > 4 * m + 1024:
        return near[:m], far[:m], d2[:m], False
    start = np.zeros(longest + 2, dtype=np.int64)
    for t in range(m):
        start[d2[t] + 1] += 1
    for v in range(longest + 1):
        start[v + 1] += start[v]
    order = np.empty(m, dtype=np.int64)
    for t in range(m):
        order[start[d2[t]]] = t
        start[d2[t]] += 1
    return near[order], far[order], d2[order], True


@numba.njit(cache=True, nogil=True)
def _kruskal_bridges(occupied, tables, rc, near, far, group, parent, size):  # type: ignore[no-untyped-def]
    """Kruskal over the candidates (near, far) in order: each joins its two sets (union-find ``parent``,
    ``size`` over ``group``'s elements, in place) when they are still apart and its segment touches no
    occupied cell (``tables``: ``collision.segment_tables``). The segments are checked a batch at a time,
    only those whose sets are apart when their batch comes. Returns bool: which joined."""
    merged = np.zeros(near.size, dtype=np.bool_)
    batch = np.empty(_KRUSKAL_BATCH, dtype=np.int64)
    a = np.empty((_KRUSKAL_BATCH, 2), dtype=np.int64)
    b = np.empty((_KRUSKAL_BATCH, 2), dtype=np.int64)
    for t0 in range(0, near.size, _KRUSKAL_BATCH):
        m = 0
        for t in range(t0, min(t0 + _KRUSKAL_BATCH, near.size)):
            p, q = near[t], far[t]
            if root(parent, group[p]) != root(parent, group[q]):
                batch[m] = t
                a[m, 0], a[m, 1], b[m, 0], b[m, 1] = 2 * rc[p, 1], 2 * rc[p, 0], 2 * rc[q, 1], 2 * rc[q, 0]
                m += 1
        blocked = doubled_segments_blocked(occupied, tables, a[:m], b[:m])
        for u in range(m):
            t = batch[u]
            if not blocked[u]:
                merged[t] = union_by_size(parent, size, group[near[t]], group[far[t]])
    return merged


@numba.njit(cache=True, nogil=True)
def _corner_bridges(free, vertex_at, cells, ids, vertex_label, names, parent, size, next_id):  # type: ignore[no-untyped-def]
    """The corner bridges of one region, in place on ``vertex_at`` and the union-find (``parent``,
    ``size`` over ``names``): for each vertex (``cells`` (N, 2), ids ``ids``) in order, each diagonal
    neighbour below it that is a vertex of another joined set, through the first free cell beside both
    (the one in the vertex's row, else in its column) that is no vertex yet. Returns (the new vertices'
    cells (M, 2), their edges (2M, 2) as (smaller id, larger), their labels (the first vertex's)); the new
    vertices take ids ``next_id``, ``next_id + 1``, ..."""
    h, w = free.shape
    n = cells.shape[0]
    new_cells = np.empty((n, 2), dtype=np.int64)
    new_edges = np.empty((2 * n, 2), dtype=np.int64)
    new_label = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        r, c = cells[i, 0], cells[i, 1]
        for dc in (-1, 1):
            rr, cc = r + 1, c + dc
            if rr >= h or cc < 0 or cc >= w:
                continue
            u = vertex_at[rr, cc]
            if u < 0:
                continue
            if free[r, cc] and vertex_at[r, cc] < 0:  # (then u lies in the region too)
                br, bc = r, cc
            elif free[rr, c] and vertex_at[rr, c] < 0:
                br, bc = rr, c
            else:
                continue
            label_u = vertex_label[u] if u < vertex_label.size else new_label[u - next_id]
            if not union_by_size(
                parent, size, np.searchsorted(names, vertex_label[ids[i]]), np.searchsorted(names, label_u)
            ):
                continue
            k = next_id + m
            vertex_at[br, bc] = k
            new_cells[m, 0], new_cells[m, 1] = br, bc
            new_label[m] = vertex_label[ids[i]]
            new_edges[2 * m, 0], new_edges[2 * m, 1] = min(ids[i], k), max(ids[i], k)
            new_edges[2 * m + 1, 0], new_edges[2 * m + 1, 1] = min(u, k), max(u, k)
            m += 1
    return new_cells[:m], new_edges[: 2 * m], new_label[:m]


@numba.njit(cache=True, nogil=True)
def _merge_pairs(parent, size, xa, xb):  # type: ignore[no-untyped-def]
    """Merge the sets of ``xa[k]`` and ``xb[k]`` in order (union by size, ties to the smaller root, as
    ``scipy.cluster.hierarchy.DisjointSet`` does), in place; bool (K,): which pairs joined two sets."""
    merged = np.zeros(xa.size, dtype=np.bool_)
    for k in range(xa.size):
        merged[k] = union_by_size(parent, size, xa[k], xb[k])
    return merged


@numba.njit(cache=True, nogil=True)
def _root_of_each(parent):  # type: ignore[no-untyped-def]
    out = np.empty(parent.size, dtype=np.int64)
    for i in range(parent.size):
        out[i] = root(parent, i)
    return out


def _positions(names: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """``np.searchsorted(names, labels)`` for ``labels`` all among ``names`` (sorted unique, >= 0), by a
    table (the labels are vertex ids: the table is no larger than the roadmap)."""
    table = np.empty(int(names[-1]) + 1, dtype=np.int64)
    table[names] = np.arange(names.size)
    return table[labels]


def _roots(parent: np.ndarray, names: np.ndarray, group: np.ndarray) -> np.ndarray:
    """The joined set (as a component label, its root's) of each of the union-find elements ``group``
    int (N,) (places in ``names``, the sorted unique component labels), int (N,)."""
    return names[_root_of_each(parent)][group]


def _bridge_domain(
    in_region: np.ndarray, local: np.ndarray, roots: np.ndarray, radius: int
) -> tuple[np.ndarray, bool]:
    """Where the grid bridges of one region are searched: the region's cells within ``radius`` (a box) of
    the vertices of every component but the largest, which the others only have to reach. Returns
    (passable bool like ``in_region``, whether that is the whole region)."""
    h, w = in_region.shape
    if radius >= max(h, w):
        return in_region, True
    groups, inverse, counts = np.unique(roots, return_inverse=True, return_counts=True)
    order = np.argsort(inverse, kind="stable")
    starts = np.searchsorted(inverse[order], np.arange(groups.size))
    r_lo = np.minimum.reduceat(local[order, 0], starts) - radius
    r_hi = np.maximum.reduceat(local[order, 0], starts) + radius + 1
    c_lo = np.minimum.reduceat(local[order, 1], starts) - radius
    c_hi = np.maximum.reduceat(local[order, 1], starts) + radius + 1  # boxes grown by radius
    mask = np.zeros_like(in_region)
    largest = int(np.argmax(counts))
    for g in range(groups.size):
        if g != largest:
            mask[max(r_lo[g], 0) : r_hi[g], max(c_lo[g], 0) : c_hi[g]] = True
    return in_region & mask, False


def _most_open_cells(
    free: np.ndarray, labels: np.ndarray, regions: np.ndarray, boxes: np.ndarray
) -> np.ndarray:
    """The cell of each region farthest from every non-free cell (Euclidean), the first in raster order
    among equals: int (len(regions), 2).

    Each region's distances come from its bounding box grown by one cell: walking from a region cell
    along its row or column stays in the region up to a non-free cell inside that box (or the map's
    edge, beyond which nothing lies), and that cell is at least as near as any non-free cell outside it.
    Specks (a grown box of at most ``_SPECK_BOX_CELLS`` cells, as a scanned map's noise leaves by the
    thousand) are measured in one compiled pass over their boxes, exactly (squared distances in
    integers); the others by OpenCV's exact transform of their box.
    """
    import cv2

    h, w = free.shape
    out = np.zeros((len(regions), 2), dtype=np.int64)
    grown = boxes[regions]
    rows = np.minimum(grown[:, 1] + 1, h) - np.maximum(grown[:, 0] - 1, 0)
    cols = np.minimum(grown[:, 3] + 1, w) - np.maximum(grown[:, 2] - 1, 0)
    speck = rows * cols <= _SPECK_BOX_CELLS
    if speck.any():
        out[speck] = _most_open_in_specks(np.ascontiguousarray(free), labels, regions[speck], boxes)
    for i in np.flatnonzero(~speck).tolist():
        region = int(regions[i])
        rows_start, rows_stop, cols_start, cols_stop = boxes[region].tolist()
        r0, c0 = max(rows_start - 1, 0), max(cols_start - 1, 0)
        box = (slice(r0, min(rows_stop + 1, h)), slice(c0, min(cols_stop + 1, w)))
        # OpenCV's exact (Felzenszwalb) transform, float32, the same values as on the whole map.
        dist = cv2.distanceTransform(
            np.ascontiguousarray(free[box]).view(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE
        )
        dist[labels[box] != region] = -1.0
        r, c = np.unravel_index(int(np.argmax(dist)), dist.shape)  # the first maximum in raster order
        out[i] = (r0 + r, c0 + c)
    return out


@numba.njit(cache=True, nogil=True)
def _most_open_in_specks(free, labels, regions, boxes):  # type: ignore[no-untyped-def]
    """:func:`_most_open_cells` for regions with small boxes: each region cell's squared distance to the
    nearest non-free cell of the grown box (none: farther than any), the first largest in raster order."""
    h, w = free.shape
    out = np.zeros((regions.size, 2), dtype=np.int64)
    far = np.iinfo(np.int64).max
    for i in range(regions.size):
        region = regions[i]
        r0, r1 = max(boxes[region, 0] - 1, 0), min(boxes[region, 1] + 1, h)
        c0, c1 = max(boxes[region, 2] - 1, 0), min(boxes[region, 3] + 1, w)
        best = -1
        for r in range(r0, r1):
            for c in range(c0, c1):
                if labels[r, c] != region:
                    continue
                d2 = far
                for rr in range(r0, r1):
                    for cc in range(c0, c1):
                        if not free[rr, cc]:
                            d2 = min(d2, (rr - r) * (rr - r) + (cc - c) * (cc - c))
                if d2 > best:
                    best = d2
                    out[i, 0], out[i, 1] = r, c
    return out
