"""The fragment join against the implementation it replaced (kept below as the reference): on fresh dungeons,
indoor maps and maps tiled from dungeons, with the network's own probabilities and with its skeleton broken
at random, the join leaves one 8-connected piece per free region, drops the same specks, keeps the rest
of the prediction, and adds no more cost (1 - prob) than the reference; its searches stay a small part of
the map."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import companion.skeleton.join as join_module
from companion.maps.dungeon import generate_dungeons
from companion.maps.indoor import generate_indoor_maps
from companion.skeleton import get_skeletonizer
from companion.skeleton.join import join_fragments


def reference_join(
    skeleton: np.ndarray,
    prob: np.ndarray,
    free: np.ndarray,
    *,
    min_fragment_px: int = 3,
    likely_prob: float = 0.05,
) -> np.ndarray:
    """The join this project shipped before (companion/skeleton/join.py at 56a84c5).

    ``skeleton`` bool (H, W) ⊂ ``free`` bool (H, W); ``prob`` float (H, W), the model's probabilities.
    In each free region with several 8-connected skeleton pieces, pieces of fewer than
    ``min_fragment_px`` cells are dropped (speckle), and the rest are joined by a minimum spanning tree
    of cheapest 8-connected paths through free cells, a cell costing 1 − prob (so the joins follow the
    model's own sub-threshold ridge): one multi-source Dijkstra (scipy) finds, for every pair of pieces
    whose fronts meet, their cheapest link. The search first runs only on cells with prob >=
    ``likely_prob`` (plus the skeleton), then also within 8 cells of the pieces' loose ends, and on a
    region's every cell only where both leave it in pieces. A free region without any
    skeleton cell gets its most probable cell (Zhang-Suen never deletes a region entirely). Maps whose
    regions each hold one piece (nearly all) cost two labelling passes.
    """
    import cv2

    skel = np.asarray(skeleton, dtype=bool).copy()
    free = np.asarray(free, dtype=bool)
    prob = np.asarray(prob, dtype=np.float64)
    n_r, r_lab = cv2.connectedComponents(free.view(np.uint8), connectivity=8)
    s_lab, comp_region, per_region = _ref_pieces(skel, r_lab, n_r)
    for region in np.flatnonzero(per_region[1:] == 0) + 1:
        cell = np.unravel_index(int(np.argmax(np.where(r_lab == region, prob, -1.0))), prob.shape)
        skel[cell] = True
    if (per_region[1:] <= 1).all():
        return skel
    sizes = np.bincount(s_lab.ravel(), minlength=len(comp_region))
    # Drop specks, but never a region's largest piece.
    largest = np.zeros(n_r, dtype=np.int64)
    order = np.argsort(sizes[1:], kind="stable") + 1
    largest[comp_region[order]] = order  # the last write per region is its largest piece
    multi = per_region[comp_region] > 1
    speck = (sizes < min_fragment_px) & multi
    speck[largest[comp_region[1:]]] = False
    speck[0] = False
    skel[speck[s_lab]] = False
    keep = multi & ~speck
    keep[0] = False
    pieces = np.bincount(comp_region[keep], minlength=n_r)
    if pieces.max(initial=0) > 1:
        # Search first through the cells the model finds at all likely, where the joins nearly always run
        # (a graph a fraction of the regions' size), then also near the pieces' loose ends (a gap opens
        # between two ends), then whole regions: each pass only for the regions still in pieces.
        likely = skel | (prob >= likely_prob)
        neighbours = cv2.filter2D(skel.view(np.uint8), cv2.CV_8U, np.ones((3, 3), np.float32), borderType=0)
        ends = skel & (neighbours <= 2)  # a piece's loose ends (itself + at most one neighbour)
        band = likely | cv2.dilate(ends.view(np.uint8), np.ones((17, 17), np.uint8)).view(bool)
        for allowed in (likely, band, None):
            split = pieces[r_lab] > 1
            _ref_join_within(skel, s_lab, keep, prob, split if allowed is None else split & allowed)
            s_lab, comp_region, pieces = _ref_pieces(skel, r_lab, n_r)
            if pieces.max(initial=0) <= 1:
                break
            keep = pieces[comp_region] > 1
            keep[0] = False
    return skel


def _ref_pieces(skel: np.ndarray, r_lab: np.ndarray, n_r: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The skeleton's 8-connected pieces: (labels (H, W), free region of each label, pieces per region)."""
    import cv2

    n_s, s_lab = cv2.connectedComponents(skel.view(np.uint8), connectivity=8)
    comp_region = np.zeros(n_s, dtype=np.int64)
    comp_region[s_lab.ravel()] = r_lab.ravel()
    return s_lab, comp_region, np.bincount(comp_region[1:], minlength=n_r)


def _ref_join_within(
    skel: np.ndarray, labels: np.ndarray, keep: np.ndarray, prob: np.ndarray, mask: np.ndarray
) -> None:
    """:func:`_join_mst` on the bounding box of ``mask`` (paths stay inside ``mask``), in place."""
    rows, cols = np.nonzero(mask)
    box = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
    sub = np.ascontiguousarray(skel[box])
    _ref_join_mst(sub, labels[box], keep, prob[box], mask[box])
    skel[box] = sub


def _ref_join_mst(
    skel: np.ndarray, labels: np.ndarray, keep: np.ndarray, prob: np.ndarray, free: np.ndarray
) -> None:
    """Add the cheapest-path minimum spanning forest joining the pieces flagged in ``keep``.

    One multi-source Dijkstra over the 8-connected free cells (scipy) gives each cell its nearest piece;
    every grid edge between cells of different pieces is a candidate link (cost: both distances plus the
    edge); Kruskal on the candidates picks the links, traced back through the predecessors.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    h, w = free.shape
    cells = np.flatnonzero(free)  # graph node i is flat cell cells[i]: the graph has only mask cells
    node_of = np.full(h * w, -1, dtype=np.int64)
    node_of[cells] = np.arange(len(cells))
    node_cost = 1.0 - np.clip(prob.ravel()[cells], 0.0, 1.0) + 1e-3
    idx = node_of.reshape(h, w)
    src, dst, wgt = [], [], []
    for dr, dc, step in ((0, 1, 1.0), (1, 0, 1.0), (1, 1, np.sqrt(2.0)), (1, -1, np.sqrt(2.0))):
        r0, r1 = slice(0, h - dr), slice(dr, h)
        c0, c1 = (slice(0, w - dc), slice(dc, w)) if dc >= 0 else (slice(-dc, w), slice(0, w + dc))
        ok = free[r0, c0] & free[r1, c1]
        a, b = idx[r0, c0][ok], idx[r1, c1][ok]
        src.append(a)
        dst.append(b)
        wgt.append(step * 0.5 * (node_cost[a] + node_cost[b]))
    a, b, wt = np.concatenate(src), np.concatenate(dst), np.concatenate(wgt)
    graph = csr_matrix((wt, (a, b)), shape=(len(cells), len(cells)))
    comp = labels.ravel()[cells]
    starts = np.flatnonzero(keep[comp])
    dist, pred, origin = dijkstra(
        graph, directed=False, indices=starts, min_only=True, return_predecessors=True
    )
    origin = np.where(origin >= 0, origin, starts[0])  # unreached cells (-9999) are masked below
    reach = np.isfinite(dist[a]) & np.isfinite(dist[b])
    ca, cb = comp[origin[a]], comp[origin[b]]
    cand = reach & (ca != cb)
    ea, eb = a[cand], b[cand]
    cost = dist[ea] + dist[eb] + wt[cand]
    pa, pb = np.minimum(ca[cand], cb[cand]), np.maximum(ca[cand], cb[cand])
    order = np.argsort(cost, kind="stable")
    parent: dict[int, int] = {}

    def find(c: int) -> int:
        parent.setdefault(c, c)
        while parent[c] != c:
            parent[c] = parent[parent[c]]
            c = parent[c]
        return c

    flat = skel.reshape(-1)
    assert np.shares_memory(flat, skel), "skel must be C-contiguous"
    for k in order:
        ra, rb = find(int(pa[k])), find(int(pb[k]))
        if ra == rb:
            continue
        parent[ra] = rb
        for node in (int(ea[k]), int(eb[k])):
            while node >= 0 and not flat[cells[node]]:
                flat[cells[node]] = True
                node = int(pred[node])


def _tiled(n: int, seed: int) -> np.ndarray:
    t = generate_dungeons(n * n, seed=seed)[0]
    return np.block([[t[r * n + c] for c in range(n)] for r in range(n)])


def _cases():
    maps = list(generate_dungeons(50, seed=91)[0]) + list(generate_indoor_maps(50, seed=92)[0])
    maps += [_tiled(4, 93), _tiled(4, 94), _tiled(8, 95)]
    return maps


def _added_cost(out: np.ndarray, skel: np.ndarray, prob: np.ndarray) -> float:
    return float((1.0 - np.clip(prob, 0.0, 1.0) + 1e-3)[out & ~skel].sum())


def _pieces_per_region(out: np.ndarray, free: np.ndarray) -> np.ndarray:
    n_r, r_lab = cv2.connectedComponents(free.view(np.uint8), connectivity=8)
    _, s_lab = cv2.connectedComponents(out.view(np.uint8), connectivity=8)
    pairs = np.unique(np.stack([r_lab[out], s_lab[out]], axis=1), axis=0)
    return np.bincount(pairs[:, 0], minlength=n_r)[1:]


def test_join_matches_the_reference_on_many_maps() -> None:
    sk = get_skeletonizer("skelunet")
    rng = np.random.default_rng(96)
    same = total = 0
    for m in _cases():
        free = m == 0
        prob = sk.probability(free)
        for broken in (0.0, 0.15, 0.35):
            skel = (prob >= 0.5) & free & (rng.random(free.shape) >= broken)
            out = join_fragments(skel, prob, free)
            ref = reference_join(skel, prob, free)
            assert not (out & ~free).any()
            assert (_pieces_per_region(out, free) == 1).all()  # one piece in every free region
            assert np.array_equal(skel & ~out, skel & ~ref)  # the same specks dropped
            assert _added_cost(out, skel, prob) <= _added_cost(ref, skel, prob) + 1e-9
            same += int(np.array_equal(out, ref))
            total += 1
    assert total == 309
    assert same >= 0.95 * total, f"{same} of {total} identical"


def test_join_searches_a_small_part_of_a_large_map(monkeypatch: pytest.MonkeyPatch) -> None:
    """On a 512² map tiled from 64 dungeons (with many split regions), no pass searches more than a tenth
    of the map: the searches run on candidate cells, not on the map."""
    sizes = []
    kernel = join_module.spanning_paths_labelled

    def recording(shape, cells, *args, **kwargs):
        sizes.append(len(cells))
        return kernel(shape, cells, *args, **kwargs)

    monkeypatch.setattr(join_module, "spanning_paths_labelled", recording)
    free = _tiled(8, 97) == 0
    prob = get_skeletonizer("skelunet").probability(free)
    skel = (prob >= 0.5) & free & (np.random.default_rng(98).random(free.shape) >= 0.2)
    out = join_module.join_fragments(skel, prob, free)
    assert (_pieces_per_region(out, free) == 1).all()
    assert sizes and max(sizes) <= 0.1 * free.size, sizes
