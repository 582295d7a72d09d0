"""Joining a thresholded SkelUnet skeleton into one piece per free region (Zhang-Suen's topology).

:func:`join_fragments` drops speckle and links the remaining 8-connected pieces of each free region by a
minimum spanning tree of cheapest paths through the model's probabilities
(:func:`companion.skeleton.join_search.spanning_paths_labelled`, compiled by numba: one multi-source
search from all pieces over the candidate cells between them, the cheapest contact between every two
pieces whose fronts meet, their minimum spanning tree). The candidate cells are few: first the
cells the model finds at all likely, then those near the loose ends where a gap opens towards a minor
piece, then around the minor pieces, the radius grown until their region is joined. The bookkeeping
between the searches (loose ends, the candidate cells, merging the pieces a link joins) is compiled too
(:mod:`companion.skeleton.join_cells`) and touches only the skeleton's cells and their neighbourhoods:
the work is proportional to the map only through one labelling pass (the free regions, OpenCV), one
threshold, and a scan of the skeleton's eight-cell words (its pieces are labelled from its cells, by a
union-find over them, numbered as OpenCV numbers them).
"""

from __future__ import annotations

import numpy as np

from companion.skeleton.join_cells import (
    add_links,
    cells_labelled,
    label_pieces,
    loose_ends,
    mask_cells,
    near_any,
    near_cells,
    near_passable,
    passable,
)
from companion.skeleton.join_search import spanning_paths_labelled

__all__ = ["join_fragments"]

_END_REACH_PX = 8  # the band pass searches within this many cells (chessboard) of loose ends
# The later passes search within this many cells of the pieces still apart (doubled until joined).
_SEARCH_RADIUS_PX = 32
_COST_FLOOR = 1e-3  # a cell costs 1 - prob + this (a sure cell still costs a little)
_DILATE_MAX_PX = 64  # up to this radius the search area hugs the pieces (a dilation), beyond: their boxes


def join_fragments(
    skeleton: np.ndarray,
    prob: np.ndarray,
    free: np.ndarray,
    *,
    min_fragment_px: int = 3,
    likely_prob: float = 0.05,
    regions: tuple[np.ndarray, int] | None = None,
) -> np.ndarray:
    """Make the skeleton of every free region one piece, as Zhang-Suen's is, at the least added cost.

    ``skeleton`` bool (H, W) ⊂ ``free`` bool (H, W); ``prob`` float (H, W), the model's probabilities.
    In each free region (8-connected) with several 8-connected skeleton pieces, pieces of fewer than
    ``min_fragment_px`` cells are dropped (speckle; never a region's largest piece), and the rest are
    joined by a minimum spanning tree of cheapest 8-connected paths through free cells, a cell costing
    1 − prob (so the joins follow the model's own sub-threshold ridge). The search first runs only on
    cells with prob >= ``likely_prob``, then also within 8 cells of the loose ends near a minor piece
    (any but its region's largest), then on the cells within a growing radius of the minor pieces, up to
    the whole region, only where the earlier passes leave it in pieces. A free region without any
    skeleton cell gets its most probable cell (Zhang-Suen never deletes a region entirely). Maps whose
    regions each hold one piece (nearly all) cost a labelling pass and the skeleton's cells.
    ``regions``: the free regions' 8-connected labels int32 (H, W) (any numbering, 0 = not free) and
    their count, where the caller has them (the SkelUnet skeletonizer's validity check labels them with
    OpenCV), else labelled here.
    """
    import cv2

    skel = np.asarray(skeleton, dtype=bool).copy()
    free = np.asarray(free, dtype=bool)
    prob = np.asarray(prob)  # float32 from the network; converted per searched cell only
    h, w = free.shape
    if regions is None:
        n_r, r_lab = cv2.connectedComponents(free.view(np.uint8), connectivity=8)
    else:
        r_lab, n_r = regions[0], regions[1] + 1  # n_r counts label 0 too, as OpenCV's count does
    r_flat = r_lab.reshape(-1)
    s_flat = skel.reshape(-1)
    s_lab, comp_region, per_region, sizes, cells = _pieces(skel, r_flat, n_r)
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
    dropped = speck[s_lab.reshape(-1)[cells]]
    s_flat[cells[dropped]] = False
    alive = multi & ~speck  # the labels of the pieces still to join (a joined set keeps one label)
    alive[0] = False
    pieces = np.bincount(comp_region[alive], minlength=n_r)
    if pieces.max(initial=0) <= 1:
        return skel
    # Search first through the cells the model finds at all likely, where the joins nearly always run
    # (a fraction of the regions' cells), then also near the loose ends within reach of a minor piece (a
    # gap opens between two ends), then around the minor pieces, the radius doubled until the region is
    # joined: each pass only for the regions still in pieces.
    prob_flat = prob.reshape(-1)
    free_flat = free.reshape(-1)
    likely = prob_flat >= likely_prob
    np.logical_and(likely, free_flat, out=likely)
    np.greater(likely, s_flat, out=likely)  # and not skeleton: the skeleton only grows, passable ones only
    likely = _cells_of(likely)
    s_lab_flat = s_lab.reshape(-1)
    s_lab_flat[cells[dropped]] = 0  # dropped specks are passable cells now
    cells = cells[~dropped]  # the skeleton's cells, kept up to date (no labelling pass after the first)

    # (stage, search radius): the likely cells, around loose ends, then around minor pieces
    passes = [("likely", 0), ("band", _END_REACH_PX)]
    passes += [("region", _SEARCH_RADIUS_PX << k) for k in range(max(h, w).bit_length() + 1)]
    for stage, radius in passes:
        split = pieces > 1
        active = np.flatnonzero(alive & split[comp_region])  # the labels of the pieces to join
        if stage == "likely":
            domain = passable(likely, free_flat, s_flat, r_flat, split)
        elif stage == "band":
            domain = _band((h, w), s_flat, cells, s_lab_flat, comp_region, active, likely, radius)
            domain = passable(domain, free_flat, s_flat, r_flat, split)
        elif radius <= _DILATE_MAX_PX:  # the cells within radius of the minor pieces themselves
            minor = _minor_cells(s_lab_flat, cells, comp_region, active)
            domain = near_passable(np.sort(minor), h, w, radius, free_flat, s_flat, r_flat, split)
        else:  # wider: the minor pieces' boxes grown by the radius
            minor = _minor_cells(s_lab_flat, cells, comp_region, active)
            domain = np.flatnonzero(_around((h, w), minor, s_lab_flat, radius))
            domain = passable(domain, free_flat, s_flat, r_flat, split)
        group_of_label = np.full(len(comp_region), -1, dtype=np.int64)
        group_of_label[active] = np.arange(active.size)
        links = spanning_paths_labelled((h, w), domain, s_lab_flat, group_of_label, prob_flat, _COST_FLOOR)
        if links.count:
            paths = (links.cells, links.offsets, links.group_a, links.group_b)
            cells = add_links(*paths, active, s_flat, s_lab_flat, cells, alive, h, w)
            pieces = np.bincount(comp_region[alive], minlength=n_r)
        if pieces.max(initial=0) <= 1 or (stage == "region" and radius >= max(h, w)):  # the whole grid
            break
    return skel


def _around(
    shape: tuple[int, int], minor_cells: np.ndarray, s_lab_flat: np.ndarray, radius: int
) -> np.ndarray:
    """Mask bool (H, W) of the minor pieces' bounding boxes grown by ``radius`` (the whole grid once the
    radius spans it); ``minor_cells``: their flat cells."""
    h, w = shape
    if radius >= max(h, w):
        return np.ones(shape, dtype=bool)
    mask = np.zeros(shape, dtype=bool)
    if minor_cells.size == 0:
        return mask
    piece = s_lab_flat[minor_cells]
    order = np.argsort(piece, kind="stable")
    piece, rows, cols = piece[order], minor_cells[order] // w, minor_cells[order] % w
    starts = np.flatnonzero(np.r_[True, piece[1:] != piece[:-1]])
    r_lo, r_hi = np.minimum.reduceat(rows, starts), np.maximum.reduceat(rows, starts)
    c_lo, c_hi = np.minimum.reduceat(cols, starts), np.maximum.reduceat(cols, starts)
    for r0, r1, c0, c1 in zip(r_lo.tolist(), r_hi.tolist(), c_lo.tolist(), c_hi.tolist(), strict=True):
        mask[max(r0 - radius, 0) : r1 + radius + 1, max(c0 - radius, 0) : c1 + radius + 1] = True
    return mask


def _pieces(
    skel: np.ndarray, r_flat: np.ndarray, n_r: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The skeleton's 8-connected pieces: (labels (H, W), free region of each label, pieces per region,
    cells per label, the skeleton's flat cells). Labels 1, 2, ... as OpenCV numbers them
    (:func:`label_pieces`), so the ties below (the largest piece, the cheapest links) go as they always
    have."""
    cells = _cells_of(skel.reshape(-1))
    s_lab = np.zeros(skel.shape, dtype=np.int32)
    piece, n_pieces = label_pieces(cells, skel.shape[1], s_lab.reshape(-1))
    n_s = n_pieces + 1
    comp_region = np.zeros(n_s, dtype=np.int64)
    comp_region[piece] = r_flat[cells]
    sizes = np.bincount(piece, minlength=n_s)
    return s_lab, comp_region, np.bincount(comp_region[1:], minlength=n_r), sizes, cells


def _cells_of(mask_flat: np.ndarray) -> np.ndarray:
    """``np.flatnonzero`` of a sparse bool mask (contiguous, 1-D), compiled (:func:`mask_cells`)."""
    return mask_cells(mask_flat, mask_flat[: mask_flat.size // 8 * 8].view(np.uint64))


def _band(
    shape: tuple[int, int],
    s_flat: np.ndarray,
    cells: np.ndarray,
    s_lab_flat: np.ndarray,
    comp_region: np.ndarray,
    active: np.ndarray,
    likely: np.ndarray,
    reach: int,
) -> np.ndarray:
    """Flat cells (sorted, unique) within ``reach`` (chessboard) of the loose ends where a gap may open
    towards a minor piece (a split region's pieces but its largest): the ends of the active pieces
    within 2 × reach + 1 of a minor piece, plus the ``likely`` cells (sorted)."""
    h, w = shape
    is_active = np.zeros(len(comp_region), dtype=bool)
    is_active[active] = True
    ends = loose_ends(s_flat, cells_labelled(cells, s_lab_flat, is_active), h, w)
    ends = ends[near_any(ends, _minor_cells(s_lab_flat, cells, comp_region, active), h, w, 2 * reach + 1)]
    marked = np.zeros(h * w, dtype=bool)
    marked[likely] = True
    extra = near_cells(ends, marked, h, w, reach)  # the band's cells that are not likely ones
    return np.sort(np.concatenate((likely, extra)))


def _minor_cells(
    s_lab_flat: np.ndarray, cells: np.ndarray, comp_region: np.ndarray, active: np.ndarray
) -> np.ndarray:
    """The cells (flat) of the ``active`` pieces that are not their region's largest (ties: the higher
    label); ``cells``: the skeleton's."""
    is_minor = np.zeros(len(comp_region), dtype=bool)
    is_minor[_minor_labels(s_lab_flat, cells, comp_region, active)] = True
    return cells_labelled(cells, s_lab_flat, is_minor)


def _minor_labels(
    s_lab_flat: np.ndarray, cells: np.ndarray, comp_region: np.ndarray, active: np.ndarray
) -> np.ndarray:
    """The labels among ``active`` that are not their region's largest piece (ties: the higher label);
    ``cells``: the skeleton's."""
    sizes = np.bincount(s_lab_flat[cells], minlength=len(comp_region))
    region = comp_region[active]
    biggest = np.zeros(int(comp_region.max(initial=0)) + 1, dtype=np.int64)
    by_size = active[np.argsort(sizes[active], kind="stable")]
    biggest[comp_region[by_size]] = by_size  # the last write per region is its largest piece
    return active[biggest[region] != active]
