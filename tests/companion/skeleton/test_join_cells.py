"""The fragment join's compiled bookkeeping (companion.skeleton.join_cells) against plain numpy / scipy
references on random grids: link merging (against the scipy DisjointSet version it replaced), loose ends,
chessboard neighbourhoods, passable cells."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.cluster.hierarchy import DisjointSet

from companion.maps.cell_search import components, neighbours
from companion.skeleton.join import _pieces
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

_OFFSETS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def _reference_add_links(links, active, s_flat, s_lab_flat, cells, alive, shape):
    """The join's link merging before it was compiled (companion/skeleton/join.py at 91f12cc)."""
    h, w = shape
    joined = DisjointSet(active.tolist())
    added = []
    for path, a, b in links:
        s_flat[path] = True
        s_lab_flat[path] = active[a]
        joined.merge(int(active[a]), int(active[b]))
        added.append(path)
    new = np.concatenate(added)
    rows, cols = new // w, new % w
    own = s_lab_flat[new]
    for dr, dc in _OFFSETS:
        ok = np.flatnonzero((rows + dr >= 0) & (rows + dr < h) & (cols + dc >= 0) & (cols + dc < w))
        nb = s_lab_flat[new[ok] + (dr * w + dc)]
        touch = (nb != own[ok]) & alive[nb]
        for x, y in zip(own[ok][touch].tolist(), nb[touch].tolist(), strict=True):
            joined.merge(x, y)
    root_of = np.arange(len(alive), dtype=s_lab_flat.dtype)
    root_of[active] = [joined[int(x)] for x in active.tolist()]
    cells = np.concatenate([cells, new])
    s_lab_flat[cells] = root_of[s_lab_flat[cells]]
    alive[active] = root_of[active] == active
    return cells


@pytest.mark.parametrize("seed", range(20))
def test_add_links_merges_as_the_disjoint_set_version(seed: int) -> None:
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(5, 30)), int(rng.integers(5, 30))
    n_labels = int(rng.integers(2, 12))
    s_lab = np.where(rng.random(h * w) < 0.3, rng.integers(1, n_labels + 1, h * w), 0).astype(np.int32)
    s_lab[:2] = [1, 2]  # at least two pieces
    s_flat = s_lab > 0
    cells = np.flatnonzero(s_flat)
    present = np.unique(s_lab[cells])
    active = np.sort(rng.choice(present, size=int(rng.integers(2, present.size + 1)), replace=False))
    s_lab[cells[~np.isin(s_lab[cells], active)]] = 0  # only active pieces: a link touches no other
    s_flat = s_lab > 0
    cells = np.flatnonzero(s_flat)
    alive = np.zeros(n_labels + 1, dtype=bool)
    alive[active] = True
    empty = np.flatnonzero(~s_flat)
    links = []
    for _ in range(int(rng.integers(1, 5))):
        path = rng.choice(empty, size=int(rng.integers(1, 6)), replace=False)
        a, b = rng.choice(active.size, size=2, replace=False)
        links.append((path, int(a), int(b)))
    want = (s_flat.copy(), s_lab.copy(), alive.copy())
    want_cells = _reference_add_links(links, active, want[0], want[1], cells, want[2], (h, w))
    offsets = np.cumsum([0] + [len(p) for p, _, _ in links])
    got_cells = add_links(
        np.concatenate([p for p, _, _ in links]).astype(np.int64),
        offsets.astype(np.int64),
        np.array([a for _, a, _ in links], dtype=np.int64),
        np.array([b for _, _, b in links], dtype=np.int64),
        active.astype(np.int64),
        s_flat,
        s_lab,
        cells,
        alive,
        h,
        w,
    )
    assert np.array_equal(got_cells, want_cells)
    assert np.array_equal(s_flat, want[0])
    assert np.array_equal(s_lab, want[1])  # the same surviving labels
    assert np.array_equal(alive, want[2])


@pytest.mark.parametrize("seed", range(10))
def test_neighbourhoods_and_filters_against_numpy(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    h, w = int(rng.integers(3, 60)), int(rng.integers(3, 60))
    skel = rng.random((h, w)) < 0.25
    s_flat = skel.reshape(-1)
    cells = np.flatnonzero(s_flat)
    # Loose ends: at most one 8-neighbour in the skeleton.
    pad = np.pad(skel, 1).astype(int)
    count = sum(np.roll(np.roll(pad, dr, 0), dc, 1) for dr, dc in _OFFSETS)[1:-1, 1:-1].reshape(-1)
    assert np.array_equal(loose_ends(s_flat, cells, h, w), cells[count[cells] <= 1])

    reach = int(rng.integers(0, 6))
    side = 2 * reach + 1
    targets = cells[rng.random(cells.size) < 0.2]
    mask = np.zeros(h * w, dtype=np.uint8)
    mask[targets] = 1
    dilated = cv2.dilate(mask.reshape(h, w), np.ones((side, side), np.uint8), borderValue=0).reshape(-1) > 0
    points = rng.choice(h * w, size=min(40, h * w), replace=False).astype(np.int64)
    assert np.array_equal(near_any(points, targets, h, w, reach), dilated[points])

    marked = rng.random(h * w) < 0.1
    before = marked.copy()
    new = near_cells(targets, marked, h, w, reach)
    assert np.array_equal(marked, before | dilated)
    assert np.array_equal(np.sort(new), np.flatnonzero(dilated & ~before))

    free = (rng.random(h * w) < 0.8) | s_flat
    regions = rng.integers(0, 4, h * w)
    split = rng.random(4) < 0.6
    want = free & ~s_flat & split[regions]
    assert np.array_equal(passable(np.arange(h * w), free, s_flat, regions, split), np.flatnonzero(want))
    got = near_passable(targets, h, w, reach, free, s_flat, regions, split)
    assert np.array_equal(got, np.flatnonzero(want & dilated))

    flag = rng.random(5) < 0.5
    labels = rng.integers(0, 5, h * w)
    assert np.array_equal(cells_labelled(cells, labels, flag), cells[flag[labels[cells]]])


@pytest.mark.parametrize("seed", range(6))
def test_components_are_the_8_connected_components(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    h, w = int(rng.integers(2, 50)), int(rng.integers(2, 50))
    mask = rng.random((h, w)) < 0.45
    cells = np.flatnonzero(mask.reshape(-1))
    comp = components(neighbours(w, cells, True))
    n, lab = cv2.connectedComponents(mask.view(np.uint8), connectivity=8)
    want = lab.reshape(-1)[cells]
    # The same partition, numbered in the order of each component's first cell.
    assert comp.max(initial=-1) + 1 == n - 1
    _, first = np.unique(comp, return_index=True)
    assert np.array_equal(first, np.sort(first))
    pairs = np.unique(np.stack([comp, want], axis=1), axis=0)
    assert len(pairs) == n - 1


@pytest.mark.parametrize("seed", range(8))
def test_mask_cells_is_flatnonzero(seed: int) -> None:
    rng = np.random.default_rng(300 + seed)
    for size in (0, 1, 7, 8, 9, 63, int(rng.integers(100, 5000))):
        for density in (0.0, 0.02, 0.5, 1.0):
            flat = rng.random(size) < density
            words = flat[: size // 8 * 8].view(np.uint64)
            assert np.array_equal(mask_cells(flat, words), np.flatnonzero(flat))


@pytest.mark.parametrize("seed", range(8))
def test_pieces_are_numbered_as_opencv_labels_them(seed: int) -> None:
    """The join's skeleton pieces: OpenCV's 8-connected labels exactly (the join's ties depend on the
    numbering), on random masks of odd and even sides, sparse like a skeleton and dense."""
    rng = np.random.default_rng(400 + seed)
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)  # OpenCV's parallel labelling may number its stripes otherwise
    try:
        _check_pieces(rng)
    finally:
        cv2.setNumThreads(threads)


def _check_pieces(rng: np.random.Generator) -> None:
    for density in (0.03, 0.2, 0.45, 0.7):
        h, w = int(rng.integers(1, 90)), int(rng.integers(1, 90))
        mask = rng.random((h, w)) < density
        n_r, regions = cv2.connectedComponents(np.ones((h, w), np.uint8), connectivity=8)
        s_lab, comp_region, per_region, sizes, cells = _pieces(mask, regions.reshape(-1), n_r)
        n, want = cv2.connectedComponents(mask.view(np.uint8), connectivity=8)
        assert np.array_equal(s_lab, want)
        assert np.array_equal(cells, np.flatnonzero(mask))
        assert np.array_equal(sizes, np.bincount(want.reshape(-1), minlength=n) * (np.arange(n) > 0))
        assert per_region[1] == n - 1
        labels = np.zeros(h * w, dtype=np.int32)
        piece, count = label_pieces(cells, w, labels)
        assert count == n - 1
        assert np.array_equal(piece, want.reshape(-1)[cells])
        assert np.array_equal(labels, want.reshape(-1))
