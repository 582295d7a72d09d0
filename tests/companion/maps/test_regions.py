"""Free regions (4- for paths, 8-connected for skeleton topology) and the one query sampler."""

from __future__ import annotations

import numpy as np
import pytest

from companion.errors import InputError, NoPathError
from companion.maps.dungeon import generate_dungeons
from companion.maps.regions import (
    PATH_CONNECTIVITY,
    SKELETON_CONNECTIVITY,
    free_regions,
    region_boxes,
    sample_queries,
)
from companion.roadmap.collision import segments_collide
from companion.roadmap.grid_astar import grid_astar

PINCH = np.array(
    [
        [1, 1, 0, 0],
        [1, 1, 0, 0],
        [0, 0, 1, 1],
        [0, 0, 1, 1],
    ],
    dtype=bool,
)


def test_a_diagonal_pinch_splits_paths_but_not_the_skeleton_topology() -> None:
    labels4, n4 = free_regions(PINCH, connectivity=PATH_CONNECTIVITY)
    labels8, n8 = free_regions(PINCH, connectivity=SKELETON_CONNECTIVITY)
    assert (n4, n8) == (2, 1)
    assert labels4.dtype == np.int32 and labels4[0, 0] == 1 and labels4[3, 3] == 2 and labels4[0, 3] == 0
    assert (labels8[PINCH] == 1).all()
    # What a path may cross: neither the exact segment check nor grid A* passes the pinch.
    assert segments_collide(~PINCH, np.array([[1.0, 1.0]]), np.array([[2.0, 2.0]]))[0]
    with pytest.raises(NoPathError):
        grid_astar(PINCH, (1, 1), (2, 2))


def _maps() -> list[np.ndarray]:
    rng = np.random.default_rng(5)
    noise = [rng.random((48, 56)) < p for p in (0.55, 0.62, 0.7)]  # many diagonal pinches
    return noise + [m == 0 for m in generate_dungeons(3, seed=17)[0]]


@pytest.mark.parametrize("index", range(6))
def test_path_regions_agree_with_what_a_path_may_cross(index: int) -> None:
    """4-connected regions refine the 8-connected ones, and they say exactly which pairs a path joins."""
    free = _maps()[index]
    labels4, _ = free_regions(free, connectivity=PATH_CONNECTIVITY)
    labels8, _ = free_regions(free, connectivity=SKELETON_CONNECTIVITY)
    cells = np.argwhere(free)
    # Every 4-connected region lies inside one 8-connected region.
    pairs = np.unique(np.stack([labels4[free], labels8[free]], axis=1), axis=0)
    assert len(np.unique(pairs[:, 0])) == len(pairs)
    rng = np.random.default_rng(index)
    crossed = 0
    for i, j in rng.integers(0, len(cells), size=(40, 2)):
        s, g = (int(cells[i][0]), int(cells[i][1])), (int(cells[j][0]), int(cells[j][1]))
        if labels4[s] == labels4[g]:
            grid_astar(free, s, g)  # a path exists
            continue
        with pytest.raises(NoPathError):
            grid_astar(free, s, g)
        crossed += labels8[s] == labels8[g]  # joined only through a corner: no path either
    if index < 3:
        assert crossed > 0  # the noise maps did test pairs across a pinch


def test_connectivity_must_be_4_or_8() -> None:
    with pytest.raises(InputError, match="connectivity must be 4 or 8, got 6"):
        free_regions(PINCH, connectivity=6)  # type: ignore[arg-type]


def test_queries_share_a_region_and_follow_the_seed() -> None:
    free = _maps()[0]
    labels, count = free_regions(free, connectivity=PATH_CONNECTIVITY)
    queries = sample_queries(free, 3000, np.random.default_rng(1))
    assert len(queries) == 3000
    sizes = np.bincount(labels.ravel())
    for s, g in queries:
        assert labels[s] > 0 and labels[s] == labels[g]
        assert (s != g) == (sizes[labels[s]] > 1)
    assert queries == sample_queries(free, 3000, np.random.default_rng(1))
    # The start is uniform over the free cells: the largest region's share of starts matches its area.
    big = int(np.argmax(sizes[1:])) + 1
    share = np.mean([labels[s] == big for s, _ in queries])
    assert share == pytest.approx(sizes[big] / free.sum(), abs=0.03)
    # The goal is uniform over the rest of the region: every cell of a small region is reached.
    two = np.array([[1, 1, 1, 0, 1]], dtype=bool)
    goals = {g for _, g in sample_queries(two, 200, np.random.default_rng(0)) if g[1] < 3}
    assert goals == {(0, 0), (0, 1), (0, 2)}
    assert count > 1


def test_query_sampler_edge_cases() -> None:
    assert sample_queries(np.zeros((4, 4), dtype=bool), 5, np.random.default_rng(0)) == []
    assert sample_queries(PINCH, 0, np.random.default_rng(0)) == []
    with pytest.raises(InputError, match=">= 0"):
        sample_queries(PINCH, -1, np.random.default_rng(0))


@pytest.mark.parametrize("connectivity", [PATH_CONNECTIVITY, SKELETON_CONNECTIVITY])
def test_labels_are_scipys_raster_order_numbering(connectivity: int) -> None:
    """The same labels as scipy.ndimage.label: regions numbered in raster order of their first cell,
    whatever OpenCV's threads (one and two)."""
    import cv2
    from scipy import ndimage

    rng = np.random.default_rng(connectivity)
    structure = ndimage.generate_binary_structure(2, 1 if connectivity == 4 else 2)
    shapes = [(1, 1), (1, 37), (41, 1), (300, 420)] + [tuple(rng.integers(1, 160, 2)) for _ in range(60)]
    threads = cv2.getNumThreads()
    try:
        for use in (1, 2):
            cv2.setNumThreads(use)
            for shape in shapes:
                free = rng.random(shape) < rng.random()
                want, n = ndimage.label(free, structure=structure)
                labels, count = free_regions(free, connectivity=connectivity)  # type: ignore[arg-type]
                assert labels.dtype == np.int32 and count == n
                assert np.array_equal(labels, want)
    finally:
        cv2.setNumThreads(threads)
    empty, count = free_regions(np.zeros((0, 5), dtype=bool), connectivity=connectivity)  # type: ignore[arg-type]
    assert empty.shape == (0, 5) and count == 0


def test_region_boxes_are_find_objects_boxes() -> None:
    from scipy import ndimage

    rng = np.random.default_rng(9)
    for _ in range(80):
        free = rng.random(tuple(rng.integers(1, 120, 2))) < rng.random()
        labels, n = free_regions(free, connectivity=PATH_CONNECTIVITY)
        boxes = region_boxes(labels, n)
        assert boxes.shape == (n + 1, 4) and (boxes[0] == 0).all()
        for k, sl in enumerate(ndimage.find_objects(labels), start=1):
            assert tuple(boxes[k]) == (sl[0].start, sl[0].stop, sl[1].start, sl[1].stop)
    # a label with no cell (count larger than the labels hold) has an empty box
    assert region_boxes(np.array([[0, 2]], dtype=np.int32), 3).tolist() == [
        [0] * 4,
        [0] * 4,
        [0, 1, 1, 2],
        [0] * 4,
    ]
