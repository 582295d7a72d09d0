"""SkelUnet input planes: hand-counted values on a small map, padding as obstacle, bad names refused."""

from __future__ import annotations

import numpy as np
import pytest

from companion.skeleton.arch import ARCHITECTURES, FoldUnetArch
from companion.skeleton.features import (
    CELLS_PER_METRE,
    CLIP_CELLS,
    FEATURES,
    model_input,
    training_range,
)


class _Arch:
    def __init__(self, inputs: tuple[str, ...], before: int = 0, after: int = 0) -> None:
        self.inputs, self.before, self.after = inputs, before, after

    def padding_for(self, size_px: int) -> tuple[int, int]:
        return self.before, self.after


def _room() -> np.ndarray:
    """A 5×7 map: a 3×5 free room inside a one-cell wall."""
    m = np.ones((5, 7), dtype=np.uint8)
    m[1:4, 1:6] = 0
    return m


def test_planes_hand_counted() -> None:
    planes = model_input(_room()[None], _Arch(FEATURES))[0]
    p = dict(zip(FEATURES, planes * CELLS_PER_METRE, strict=True))  # distances in cells
    assert np.array_equal(planes[0], _room()) and np.array_equal(planes[1], 1 - _room())
    # Middle row of the room: one cell from the north and south walls by two rows …
    assert p["dist_l1"][2].tolist() == [0, 1, 2, 2, 2, 1, 0]
    assert p["dist_chessboard"][2].tolist() == [0, 1, 2, 2, 2, 1, 0]
    assert p["dist_l1"][1].tolist() == [0, 1, 1, 1, 1, 1, 0]
    assert p["dist_l1"][1, 1] == 1 and p["dist_chessboard"][2, 3] == 2


def test_outside_and_padding_count_as_obstacle() -> None:
    free = np.zeros((1, 4, 4), dtype=np.uint8)  # all free: the map edge is the only wall
    planes = model_input(free, _Arch(("free", "dist_l1", "dist_chessboard"), before=0, after=2))[0]
    assert planes.shape == (3, 6, 6)
    planes[1:] *= CELLS_PER_METRE
    assert planes[0, :4, :4].all() and not planes[0, 4:].any() and not planes[0, :, 4:].any()
    assert planes[1, 0].tolist() == [1, 1, 1, 1, 0, 0]  # the top edge is a wall
    assert planes[2, 1].tolist() == [1, 2, 2, 1, 0, 0]  # the padding is a wall


def test_distances_are_clipped() -> None:
    free = np.zeros((1, 2 * CLIP_CELLS + 20, 2 * CLIP_CELLS + 20), dtype=np.uint8)  # centre: 42 cells
    (dist,) = model_input(free, _Arch(("dist_l1",)))[0]
    assert dist.max() == CLIP_CELLS / CELLS_PER_METRE


def test_distance_planes_are_the_float_transforms_clipped() -> None:
    """The planes (the city-block one from OpenCV's uint8 transform, saturating at 255) equal the float
    transforms clipped, also where the free space is wider than 255 cells."""
    from companion.skeleton.features import wall_distance_cells

    rng = np.random.default_rng(4)
    maps = [
        rng.random(tuple(rng.integers(1, 200, 2))) < p for p in (0.0, 0.02, 0.3, 0.7, 1.0) for _ in range(4)
    ]
    maps.append(np.zeros((600, 700), dtype=bool))  # the centre is 300 cells from the edge
    names = ("dist_l1", "dist_chessboard")
    for obstacle in maps:
        planes = model_input(obstacle[None], _Arch(names))[0]
        for name, plane in zip(names, planes, strict=True):
            want = np.minimum(wall_distance_cells(~obstacle, name), CLIP_CELLS) / np.float32(CELLS_PER_METRE)
            assert plane.dtype == np.float32 and np.array_equal(plane, want.astype(np.float32))


def test_arch_inputs_set_the_stem() -> None:
    two = FoldUnetArch(name="two", widths=(16, 16), convs=(0, 1), inputs=("free", "dist_l1"))
    one = FoldUnetArch(name="one", widths=(16, 16), convs=(0, 1))
    assert two.n_parameters - one.n_parameters == 16 * 4 * 4  # one more plane into the 4×4 stem
    assert ARCHITECTURES["skelunet-paper"].inputs == ("obstacle",)
    with pytest.raises(ValueError, match="inputs"):
        FoldUnetArch(name="bad", widths=(16, 16), convs=(0, 1), inputs=("free", "sonar"))
    with pytest.raises(ValueError, match="inputs"):
        FoldUnetArch(name="bad", widths=(16, 16), convs=(0, 1), inputs=("free", "free"))


def test_wall_distance_matches_the_plane() -> None:
    from companion.skeleton.features import wall_distance_cells

    room = _room()
    (plane,) = model_input(room[None], _Arch(("dist_chessboard",)))[0]
    assert np.array_equal(wall_distance_cells(room == 0), plane * CELLS_PER_METRE)
    assert wall_distance_cells(np.ones((3, 3), dtype=bool))[1, 1] == 2  # the map edge is a wall


def test_max_wall_distance_over_maps() -> None:
    """The widest free space over a stack of maps, in chessboard cells; the map edge counts as wall."""
    room = np.zeros((2, 9, 9), dtype=np.uint8)
    room[0] = np.pad(_room(), ((2, 2), (1, 1)), constant_values=1)  # the 3×5 room: 2 cells
    assert training_range(room[:1])["max_wall_distance_cells"] == 2
    assert training_range(room)["max_wall_distance_cells"] == 5  # the all-free 9×9 map: its centre is 5
    assert training_range(np.ones((3, 4, 4), dtype=np.uint8))["max_wall_distance_cells"] == 0


def test_region_wall_stats_and_training_range() -> None:
    """Per free region: its width (largest wall distance) and the share of its cells next to a wall;
    over maps, the widest cell, the narrowest region and the largest share."""
    from companion.maps.regions import free_regions
    from companion.skeleton.features import region_wall_stats, wall_distance_cells

    obstacle = np.ones((12, 20), dtype=np.uint8)
    obstacle[1:6, 1:8] = 0  # a 5×7 room: width 3, its 20 boundary cells of 35 next to a wall
    obstacle[8:10, 1:19] = 0  # a corridor two cells wide: width 1, every cell next to a wall
    obstacle[1:4, 12:15] = 0  # a 3×3 closet: width 2, 8 of 9 cells next to a wall
    free = obstacle == 0
    labels, count = free_regions(free, connectivity=8)
    width, share = region_wall_stats(labels, count, wall_distance_cells(free))
    room, closet, corridor = labels[3, 4], labels[2, 13], labels[8, 5]
    assert (width[room], width[closet], width[corridor]) == (3, 2, 1)
    assert np.isclose(share[room], 20 / 35) and np.isclose(share[closet], 8 / 9) and share[corridor] == 1.0
    assert width[0] == 0 and share[0] == 0.0
    maps = np.stack([obstacle, np.pad(np.zeros((7, 7), np.uint8), ((2, 3), (6, 7)), constant_values=1)])
    seen = training_range(maps)  # the second map: one 7×7 room, width 4, 24 of 49 cells at a wall
    assert seen == {"max_wall_distance_cells": 4, "min_region_width_cells": 1, "max_wall_share": 1.0}
    assert training_range(maps[1:]) == {
        "max_wall_distance_cells": 4,
        "min_region_width_cells": 4,
        "max_wall_share": 24 / 49,
    }
    assert training_range(np.ones((2, 5, 5), dtype=np.uint8))["min_region_width_cells"] == 0


def test_regions_outside_equals_the_statistics_compared_in_numpy() -> None:
    """The compiled bounds check gives what region_wall_stats and numpy's comparisons give, each bound
    on or off, on the fresh and scattered maps and at bounds equal to a region's own values."""
    from companion.maps.dungeon import generate_dungeons
    from companion.maps.regions import free_regions
    from companion.skeleton.features import region_wall_stats, regions_outside, wall_distance_cells

    rng = np.random.default_rng(41)
    maps = [m == 0 for m in generate_dungeons(20, seed=41)[0]]
    maps += [rng.random((48, 64)) >= f for f in (0.05, 0.2, 0.4)]
    checked = 0
    for free in maps:
        labels, count = free_regions(free, connectivity=8)
        dist = wall_distance_cells(free)
        width, share = region_wall_stats(labels, count, dist)
        picks = [None, int(width[1:].max()), int(width[1:].min())]
        shares = [None, float(share[1:].max()), float(share[1:].min()), 0.364]
        for max_width in picks:
            for min_width in picks:
                for max_share in shares:
                    expected = np.zeros(count + 1, dtype=bool)
                    if max_width is not None:
                        expected |= width > max_width
                    if min_width is not None:
                        expected |= width < min_width
                    if max_share is not None:
                        expected |= share > max_share
                    expected[0] = False
                    got, n = regions_outside(
                        labels,
                        count,
                        dist,
                        max_width=max_width,
                        min_width=min_width,
                        max_wall_share=max_share,
                    )
                    assert np.array_equal(got, expected) and n == int(expected.sum())
                    checked += int(expected.any())
    assert checked > 50  # the cases with a region outside (89 here)
