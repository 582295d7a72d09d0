"""Compiled shortest-path searches over a list of grid cells (numba): the kernels of the grid bridges of
repair (:func:`companion.maps.gridpaths.spanning_paths`) and of the SkelUnet fragment join
(:mod:`companion.skeleton.join_search`).

* :func:`row_of`: a cell's row, dividing only where the row changes (loops over cells in order);
* :func:`neighbours`: each cell's 8 neighbours among the cells, found in one raster-order sweep (no array
  of the grid's size, so a search touches only arrays the size of the cell list);
* :func:`components`: the connected components of the cells (by their neighbour table);
* :func:`dial`: a multi-source search from seeded cells. A step between 8-neighbours costs its length
  (1 or sqrt 2) times the mean of its two cells' costs. No step costs less than the cheapest cell, so the
  queue is Dial's: buckets that wide, emptied in any order, never a cell lowering another of its own
  bucket, so the distances are exact at O(1) per step, without a heap;
* :func:`contacts`: the forward steps between cells reached from different seeds' groups;
* :func:`trace`: a search's path back from a node, from its predecessors; :func:`trace_links`: the paths
  of many links through two contacting fronts, concatenated;
* :func:`root`: a union-find's root (path halving); :func:`union_by_size`: its merge (scipy's rules);
  :func:`spanning_forest`: Kruskal over a list of pairs
  in the order the caller sorted them by cost (the links of the join and of ``gridpaths.spanning_paths``);
* :func:`heap_push`, :func:`heap_pop`: the binary heap of the A* searches (grid and roadmap), ordered by
  key, ties to the larger tie value (an A*'s deeper entry, so equal-f ties in open space are not all
  expanded).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "DR",
    "DC",
    "row_of",
    "neighbours",
    "components",
    "dial",
    "contacts",
    "step_half",
    "trace",
    "trace_links",
    "root",
    "union_by_size",
    "spanning_forest",
    "heap_push",
    "heap_pop",
]

# The 8-neighbourhood (row, col offsets): E, SW, S, SE (the forward half in raster order), then their
# opposites NE, N, NW, W in reverse, so direction k's opposite is 7 - k.
DR = np.array([0, 1, 1, 1, -1, -1, -1, 0], dtype=np.int64)
DC = np.array([1, -1, 0, 1, -1, 0, 1, -1], dtype=np.int64)
_HALF_EDGE = 0.5
_HALF_CORNER = math.sqrt(2.0) * 0.5
_MAX_BUCKETS = 1 << 22  # the ring of buckets spans the costliest step: cell costs at most ~3 million apart


@numba.njit(cache=True, nogil=True)
def step_half(k: int) -> float:
    """Half the length of a step in direction ``k`` (a step costs this times the sum of its cells' costs)."""
    return _HALF_CORNER if DR[k] != 0 and DC[k] != 0 else _HALF_EDGE


@numba.njit(cache=True, nogil=True)
def row_of(f, w, row, row_start):  # type: ignore[no-untyped-def]
    """(row, first flat cell of that row) of flat cell ``f`` in a grid ``w`` wide, given the cell before's
    (``row``, ``row_start``; start from 0, 0): a division only where the row changes, so a loop over
    cells in order divides once per row, not once per cell."""
    if row_start <= f < row_start + w:
        return row, row_start
    row = f // w
    return row, row * w


@numba.njit(cache=True, nogil=True)
def neighbours(w, cells, corner_cutting):  # type: ignore[no-untyped-def]
    """Node index int32 (N, 8) of each cell's neighbours among ``cells`` (int64 (N,), sorted unique flat
    indices of a grid ``w`` wide), -1 where there is none, in the order of ``DR``/``DC``. Without
    ``corner_cutting`` a diagonal neighbour counts only where both orthogonal cells between are cells."""
    n = cells.size
    nbr = np.full((n, 8), -1, dtype=np.int32)
    p = 0  # first cell at or after the current cell's south-west neighbour
    r = row_start = 0
    for i in range(n):
        f = cells[i]
        r, row_start = row_of(f, w, r, row_start)
        c = f - row_start
        if i + 1 < n and cells[i + 1] == f + 1 and c + 1 < w:  # east (0) and, seen from there, west (7)
            nbr[i, 0] = i + 1
            nbr[i + 1, 7] = i
        below = f + w
        while p < n and cells[p] < below - 1:
            p += 1
        q = p  # SW (1), S (2), SE (3) are consecutive cells if present; seen from there NE, N, NW
        if q < n and cells[q] == below - 1:
            if c > 0:
                nbr[i, 1] = q
                nbr[q, 6] = i
            q += 1
        if q < n and cells[q] == below:
            nbr[i, 2] = q
            nbr[q, 5] = i
            q += 1
        if q < n and cells[q] == below + 1 and c + 1 < w:
            nbr[i, 3] = q
            nbr[q, 4] = i
    if not corner_cutting:
        for i in range(n):  # a diagonal needs both orthogonal cells it passes between
            east, west, south, north = nbr[i, 0], nbr[i, 7], nbr[i, 2], nbr[i, 5]
            if west < 0 or south < 0:
                nbr[i, 1] = -1
            if east < 0 or south < 0:
                nbr[i, 3] = -1
            if west < 0 or north < 0:
                nbr[i, 4] = -1
            if east < 0 or north < 0:
                nbr[i, 6] = -1
    return nbr


@numba.njit(cache=True, nogil=True)
def components(nbr):  # type: ignore[no-untyped-def]
    """Component int64 (N,) of each node of the neighbour table ``nbr`` (int32 (N, 8), -1: none),
    numbered 0, 1, ... in the order of their first node (a depth-first sweep; a union-find over the
    forward steps measured slower)."""
    n = nbr.shape[0]
    comp = np.full(n, -1, dtype=np.int64)
    stack = np.empty(n, dtype=np.int64)
    n_comp = 0
    for start in range(n):
        if comp[start] >= 0:
            continue
        comp[start] = n_comp
        stack[0] = start
        top = 1
        while top > 0:
            top -= 1
            i = stack[top]
            for k in range(8):
                j = nbr[i, k]
                if j >= 0 and comp[j] < 0:
                    comp[j] = n_comp
                    stack[top] = j
                    top += 1
        n_comp += 1
    return comp


@numba.njit(cache=True, nogil=True)
def dial(nbr, cost, dist, pred, origin, seeds):  # type: ignore[no-untyped-def]
    """Grow the search from the ``seeds`` (nodes whose ``dist``, ``origin`` are set; ``pred`` -1) in place:
    every node reached gets its distance, its predecessor on a cheapest path and the origin of its seed.
    ``cost`` float64 (N,) > 0 per node. Returns False (and searches nothing) when the costs span too wide a
    range for the ring of buckets."""
    n = nbr.shape[0]
    if n == 0 or seeds.size == 0:
        return True
    width = cost.min()
    lowest, highest = np.inf, -np.inf
    for s in seeds:
        lowest, highest = min(lowest, dist[s]), max(highest, dist[s])
    # The live entries lie within the costliest step of the bucket being emptied, or within the seeds'
    # spread at the start.
    spread = max(2.0 * _HALF_CORNER * cost.max(), highest - lowest)
    if not width > 0.0 or spread / width > _MAX_BUCKETS:
        return False
    n_buckets = 1  # a power of two (a bucket's slot is a mask, not a division) spanning the live entries
    while n_buckets < int(spread / width) + 2:
        n_buckets <<= 1
    ring = n_buckets - 1
    head = np.full(n_buckets, -1, dtype=np.int64)
    cap = 9 * n + seeds.size + 16  # a node enters once as a seed and once per neighbour that lowers it
    nxt = np.empty(cap, dtype=np.int64)
    node = np.empty(cap, dtype=np.int64)
    used = 0
    base = int(lowest / width)
    for s in seeds:
        b = (int(dist[s] / width) - base) & ring
        node[used], nxt[used] = s, head[b]
        head[b] = used
        used += 1
    done = np.zeros(n, dtype=np.bool_)
    live = used
    current = 0
    while live > 0:
        b = current & ring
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
                nd = d + step_half(k) * (cost[i] + cost[j])
                if nd < dist[j]:
                    dist[j] = nd
                    pred[j] = i
                    origin[j] = origin[i]
                    bj = (int(nd / width) - base) & ring
                    node[used], nxt[used] = j, head[bj]
                    head[bj] = used
                    used += 1
                    live += 1
        current += 1
    return True


@numba.njit(cache=True, nogil=True)
def contacts(nbr, cost, dist, origin):  # type: ignore[no-untyped-def]
    """The forward steps (a, b) between nodes reached from different origins, with the cost of the path
    through them: (a, b, cost) int64, int64, float64 (M,)."""
    n = nbr.shape[0]
    out_a = np.empty(4 * n, dtype=np.int64)
    out_b = np.empty(4 * n, dtype=np.int64)
    out_cost = np.empty(4 * n, dtype=np.float64)
    m = 0
    for i in range(n):
        o = origin[i]
        if o < 0:
            continue
        for k in range(4):
            j = nbr[i, k]
            if j < 0 or origin[j] < 0 or origin[j] == o:
                continue
            out_a[m], out_b[m] = i, j
            out_cost[m] = dist[i] + dist[j] + step_half(k) * (cost[i] + cost[j])
            m += 1
    return out_a[:m], out_b[:m], out_cost[:m]


@numba.njit(cache=True, nogil=True)
def trace(pred, node):  # type: ignore[no-untyped-def]
    """The nodes int64 from ``node`` back to its search's root (inclusive; the root's ``pred`` is -1)."""
    steps = 1
    v = node
    while pred[v] >= 0:
        v = pred[v]
        steps += 1
    out = np.empty(steps, dtype=np.int64)
    v = node
    for i in range(steps):
        out[i] = v
        v = pred[v]
    return out


@numba.njit(cache=True, nogil=True)
def trace_links(pred, cells, c_a, c_b):  # type: ignore[no-untyped-def]
    """The links' paths traced back through ``pred``, concatenated: (``cells`` of their nodes, offsets),
    int64; link ``t`` runs from the root of its a side to contact ``c_a[t]``, then from ``c_b[t]`` (if
    any, -1: none) back to the root of its b side."""
    offsets = np.zeros(c_a.size + 1, dtype=np.int64)
    for t in range(c_a.size):
        steps = 0
        for v in (c_a[t], c_b[t]):
            while v >= 0:
                steps += 1
                v = pred[v]
        offsets[t + 1] = offsets[t] + steps
    out = np.empty(offsets[-1], dtype=np.int64)
    for t in range(c_a.size):
        side_a = trace(pred, c_a[t])
        at = offsets[t]
        for i in range(side_a.size):  # from the root of a's side to the contact
            out[at + i] = cells[side_a[side_a.size - 1 - i]]
        at += side_a.size
        v = c_b[t]
        while v >= 0:  # then back from the contact to b's side's root
            out[at] = cells[v]
            at += 1
            v = pred[v]
    return out, offsets


@numba.njit(cache=True, nogil=True)
def root(parent, x):  # type: ignore[no-untyped-def]
    """The root of ``x`` in the union-find forest ``parent`` (int (N,)), halving the path on the way."""
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@numba.njit(cache=True, nogil=True)
def union_by_size(parent, size, x, y):  # type: ignore[no-untyped-def]
    """Merge the sets of ``x`` and ``y`` in the union-find ``parent`` with set sizes ``size`` (both int (N,),
    in place): the larger set's root stays the root, between equal sizes the smaller root (the rules of
    ``scipy.cluster.hierarchy.DisjointSet``). Returns whether they were apart."""
    a, b = root(parent, x), root(parent, y)
    if a == b:
        return False
    if size[a] < size[b] or (size[a] == size[b] and b < a):
        a, b = b, a
    parent[b] = a
    size[a] += size[b]
    return True


@numba.njit(cache=True, nogil=True)
def spanning_forest(lo, hi, order, n):  # type: ignore[no-untyped-def]
    """Bool (M,): the pairs ``(lo[k], hi[k])`` (nodes < ``n``) that Kruskal keeps, taking them in ``order``
    (the pairs' indices by cost; ``np.lexsort((hi, lo, cost))`` breaks ties by pair). The caller sorts:
    numba's sorts take seconds to compile."""
    parent = np.arange(n)
    chosen = np.zeros(lo.size, dtype=np.bool_)
    for k in order:
        a, b = root(parent, lo[k]), root(parent, hi[k])
        if a != b:
            parent[a] = b
            chosen[k] = True
    return chosen


@numba.njit(cache=True, nogil=True)
def _before(k1: float, t1: float, k2: float, t2: float) -> bool:
    return k1 < k2 or (k1 == k2 and t1 > t2)


@numba.njit(cache=True, nogil=True)
def heap_push(keys, ties, vals, size, key, tie, val):  # type: ignore[no-untyped-def]
    """Add (key, tie, val) to the heap of ``size`` entries held in ``keys``, ``ties``, ``vals`` (room for
    one more); returns the new size."""
    i = size
    while i > 0:
        parent = (i - 1) >> 1
        if not _before(key, tie, keys[parent], ties[parent]):
            break
        keys[i], ties[i], vals[i] = keys[parent], ties[parent], vals[parent]
        i = parent
    keys[i], ties[i], vals[i] = key, tie, val
    return size + 1


@numba.njit(cache=True, nogil=True)
def heap_pop(keys, ties, vals, size):  # type: ignore[no-untyped-def]
    """Remove the root (read ``keys[0]``, ``ties[0]``, ``vals[0]`` first); returns the new size."""
    size -= 1
    key, tie, val = keys[size], ties[size], vals[size]
    i = 0
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and _before(keys[child + 1], ties[child + 1], keys[child], ties[child]):
            child += 1
        if not _before(keys[child], ties[child], key, tie):
            break
        keys[i], ties[i], vals[i] = keys[child], ties[child], vals[child]
        i = child
    if size > 0:
        keys[i], ties[i], vals[i] = key, tie, val
    return size
