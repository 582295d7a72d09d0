"""Joining a thresholded SkelUnet skeleton into one piece per free region (Zhang-Suen's topology).

:func:`join_fragments` drops speckle and links the remaining 8-connected pieces of each free region by a
minimum spanning tree of cheapest paths through the model's probabilities
(:func:`companion.maps.gridpaths.spanning_paths_cells`: one multi-source Dijkstra over the candidate
cells of all split regions at once, the cheapest contact between every two pieces whose fronts meet, their
minimum spanning tree). Its work is proportional to the map only through a few labelling and threshold
passes; the searches run on lists of candidate cells, never on arrays of the map's size.
"""

from __future__ import annotations

import numpy as np

from companion.maps.gridpaths import spanning_paths_cells

__all__ = ["join_fragments"]

_END_REACH_PX = 8  # the second pass also searches within this many cells (chessboard) of loose ends
# The later passes search within this many cells of the pieces still apart (doubled until joined).
_SEARCH_RADIUS_PX = 32
_DILATE_MAX_PX = 64  # up to this radius the search area hugs the pieces (a dilation), beyond: their boxes


def join_fragments(
    skeleton: np.ndarray,
    prob: np.ndarray,
    free: np.ndarray,
    *,
    min_fragment_px: int = 3,
    likely_prob: float = 0.05,
) -> np.ndarray:
    """Make the skeleton of every free region one piece, as Zhang-Suen's is, at the least added cost.

    ``skeleton`` bool (H, W) ⊂ ``free`` bool (H, W); ``prob`` float (H, W), the model's probabilities.
    In each free region (8-connected) with several 8-connected skeleton pieces, pieces of fewer than
    ``min_fragment_px`` cells are dropped (speckle; never a region's largest piece), and the rest are
    joined by a minimum spanning tree of cheapest 8-connected paths through free cells, a cell costing
    1 − prob (so the joins follow the model's own sub-threshold ridge). The search first runs only on
    cells with prob >= ``likely_prob`` (plus the skeleton), then also within 8 cells of the pieces' loose
    ends, and on a region's every cell only where both leave it in pieces. A free region without any
    skeleton cell gets its most probable cell (Zhang-Suen never deletes a region entirely). Maps whose
    regions each hold one piece (nearly all) cost two labelling passes.
    """
    import cv2

    skel = np.asarray(skeleton, dtype=bool).copy()
    free = np.asarray(free, dtype=bool)
    prob = np.asarray(prob)  # float32 from the network; converted per searched cell only
    h, w = free.shape
    n_r, r_lab = cv2.connectedComponents(free.view(np.uint8), connectivity=8)
    r_flat = r_lab.reshape(-1)
    s_flat = skel.reshape(-1)
    s_lab, comp_region, per_region, sizes = _pieces(skel, r_flat, n_r)
    empty = np.flatnonzero(per_region[1:] == 0) + 1
    if empty.size:
        from scipy import ndimage

        boxes = ndimage.find_objects(r_lab)
        for region in empty.tolist():
            box = boxes[region - 1]
            sub = np.where(r_lab[box] == region, prob[box], -1.0)
            r, c = np.unravel_index(int(np.argmax(sub)), sub.shape)  # the first maximum in raster order
            skel[box[0].start + r, box[1].start + c] = True
    if (per_region[1:] <= 1).all():
        return skel
    # Drop specks, but never a region's largest piece.
    largest = np.zeros(n_r, dtype=np.int64)
    order = np.argsort(sizes[1:], kind="stable") + 1
    largest[comp_region[order]] = order  # the last write per region is its largest piece
    multi = per_region[comp_region] > 1
    speck = (sizes < min_fragment_px) & multi
    speck[largest[comp_region[1:]]] = False
    speck[0] = False
    cells = np.flatnonzero(s_flat)
    s_flat[cells[speck[s_lab.reshape(-1)[cells]]]] = False
    keep = multi & ~speck
    keep[0] = False
    pieces = np.bincount(comp_region[keep], minlength=n_r)
    if pieces.max(initial=0) <= 1:
        return skel
    # Search first through the cells the model finds at all likely, where the joins nearly always run
    # (a fraction of the regions' cells), then also near the pieces' loose ends (a gap opens between two
    # ends), then whole regions: each pass only for the regions still in pieces, the last two only
    # within a box around each piece but a region's largest (grown until the region is joined).
    likely_mask = skel | (prob >= likely_prob)
    ends = _loose_ends(skel)
    prob_flat = prob.reshape(-1)
    free_flat = free.reshape(-1)
    passes = [("likely", 0), ("band", _SEARCH_RADIUS_PX)]  # (stage, search radius around minor pieces)
    passes += [("region", _SEARCH_RADIUS_PX << k) for k in range(max(h, w).bit_length() + 1)]
    for stage, radius in passes:
        split = pieces > 1
        whole = False
        if stage == "likely":
            domain = np.flatnonzero(likely_mask)
        else:
            around, whole = _around_minor_pieces(s_lab, comp_region, split, radius)
            if stage == "band":
                near = _near(ends[split[r_flat[ends]]], (h, w), _END_REACH_PX) | likely_mask
                domain = np.flatnonzero(near & around)
            else:
                domain = np.flatnonzero(around)
        domain = domain[split[r_flat[domain]] & free_flat[domain]]
        s_lab_flat = s_lab.reshape(-1)
        src = domain[s_flat[domain]]
        src = src[keep[s_lab_flat[src]]]
        cost = 1.0 - np.clip(prob_flat[domain].astype(np.float64), 0.0, 1.0) + 1e-3
        groups = s_lab_flat[src]
        paths = spanning_paths_cells((h, w), domain, src, groups, cell_cost=cost, corner_cutting=True)
        for path in paths:
            s_flat[path] = True
        if _links_join_all(paths, s_lab_flat, np.flatnonzero(keep & split[comp_region]), comp_region):
            break  # every split region is one piece now: no labelling pass needed to know it
        s_lab, comp_region, pieces, _ = _pieces(skel, r_flat, n_r)
        if pieces.max(initial=0) <= 1 or (stage == "region" and whole):
            break
        keep = pieces[comp_region] > 1
        keep[0] = False
    return skel


def _links_join_all(
    paths: list[np.ndarray], s_lab_flat: np.ndarray, pieces: np.ndarray, comp_region: np.ndarray
) -> bool:
    """Whether the links (flat paths from one piece's cell to another's) leave every region of ``pieces``
    (labels) in one piece. False may also mean joined by touching, which only a labelling pass sees."""
    from scipy.cluster.hierarchy import DisjointSet

    joined = DisjointSet(pieces.tolist())
    for path in paths:
        joined.merge(int(s_lab_flat[path[0]]), int(s_lab_flat[path[-1]]))
    roots = np.array([joined[int(p)] for p in pieces.tolist()], dtype=np.int64)
    region = comp_region[pieces]
    return len(set(zip(region.tolist(), roots.tolist(), strict=True))) == len(set(region.tolist()))


def _around_minor_pieces(
    s_lab: np.ndarray, comp_region: np.ndarray, split: np.ndarray, radius: int
) -> tuple[np.ndarray, bool]:
    """Mask bool (H, W) of the cells within ``radius`` (chessboard; beyond ``_DILATE_MAX_PX`` the pieces'
    bounding boxes grown by it) of every piece of a split region but the region's largest (the others
    only have to reach it), and whether it is the whole grid."""
    h, w = s_lab.shape
    if radius >= max(h, w):
        return np.ones((h, w), dtype=bool), True
    flat = s_lab.reshape(-1)
    cells = np.flatnonzero(flat)
    piece = flat[cells]
    cells, piece = cells[split[comp_region[piece]]], piece[split[comp_region[piece]]]
    mask = np.zeros((h, w), dtype=bool)
    if cells.size == 0:
        return mask, False
    order = np.argsort(piece, kind="stable")
    cells, piece = cells[order], piece[order]
    starts = np.flatnonzero(np.r_[True, piece[1:] != piece[:-1]])
    rows, cols = cells // w, cells % w
    r_lo, r_hi = np.minimum.reduceat(rows, starts), np.maximum.reduceat(rows, starts)
    c_lo, c_hi = np.minimum.reduceat(cols, starts), np.maximum.reduceat(cols, starts)
    label = piece[starts]
    size = np.diff(np.r_[starts, piece.size])
    region = comp_region[label]
    biggest = np.zeros(int(comp_region.max()) + 1, dtype=np.int64)
    by_size = np.argsort(size, kind="stable")
    biggest[region[by_size]] = label[by_size]  # the last write per region is its largest piece
    minor = np.flatnonzero(biggest[region] != label)
    if radius <= _DILATE_MAX_PX:  # the cells within radius of the minor pieces themselves
        import cv2

        is_minor = np.zeros(int(piece.max()) + 1, dtype=bool)
        is_minor[label[minor]] = True
        mask.reshape(-1)[cells[is_minor[piece]]] = True
        side = 2 * radius + 1
        return cv2.dilate(mask.view(np.uint8), np.ones((side, side), np.uint8)).view(bool), False
    for i in minor.tolist():  # wider: their bounding boxes grown by radius
        mask[
            max(int(r_lo[i]) - radius, 0) : int(r_hi[i]) + radius + 1,
            max(int(c_lo[i]) - radius, 0) : int(c_hi[i]) + radius + 1,
        ] = True
    return mask, False


def _pieces(
    skel: np.ndarray, r_flat: np.ndarray, n_r: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The skeleton's 8-connected pieces: (labels (H, W), free region of each label, pieces per region,
    cells per label)."""
    import cv2

    n_s, s_lab = cv2.connectedComponents(skel.view(np.uint8), connectivity=8)
    cells = np.flatnonzero(skel.reshape(-1))
    piece = s_lab.reshape(-1)[cells]
    comp_region = np.zeros(n_s, dtype=np.int64)
    comp_region[piece] = r_flat[cells]
    sizes = np.bincount(piece, minlength=n_s)
    return s_lab, comp_region, np.bincount(comp_region[1:], minlength=n_r), sizes


def _loose_ends(skel: np.ndarray) -> np.ndarray:
    """Flat indices of the skeleton cells with at most one 8-neighbour in the skeleton."""
    import cv2

    neighbours = cv2.filter2D(skel.view(np.uint8), cv2.CV_8U, np.ones((3, 3), np.float32), borderType=0)
    return np.flatnonzero(skel.reshape(-1) & (neighbours.reshape(-1) <= 2))


def _near(cells: np.ndarray, shape: tuple[int, int], reach: int) -> np.ndarray:
    """Mask bool (H, W) of the cells within ``reach`` (chessboard) of the flat cells ``cells``."""
    import cv2

    mask = np.zeros(shape, dtype=np.uint8)
    mask.reshape(-1)[cells] = 1
    side = 2 * reach + 1
    return cv2.dilate(mask, np.ones((side, side), np.uint8)).view(bool)
