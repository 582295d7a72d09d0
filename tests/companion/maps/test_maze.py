"""The maze generator: a perfect maze (a spanning tree of its cells), corridors and walls as asked."""

from __future__ import annotations

import numpy as np
import pytest

from companion.errors import InputError
from companion.maps.maze import generate_maze
from companion.maps.regions import PATH_CONNECTIVITY, free_regions


@pytest.mark.parametrize(("size", "corridor"), [(3, 1), (64, 1), (97, 2), (100, 3), (512, 2)])
def test_a_maze_is_one_region_and_a_tree_of_its_cells(size: int, corridor: int) -> None:
    occupied = generate_maze(size, corridor, np.random.default_rng(size + corridor))
    assert occupied.shape == (size, size) and occupied.dtype == np.uint8
    free = occupied == 0
    _, count = free_regions(free, connectivity=PATH_CONNECTIVITY)
    assert count == 1
    pitch = corridor + 1
    n = (size - 1) // pitch
    # n² cells of corridor² and, for a spanning tree, n² - 1 wall openings of corridor cells each.
    assert int(free.sum()) == n * n * corridor * corridor + (n * n - 1) * corridor
    assert not free[0].any() and not free[:, 0].any()  # the outer wall
    assert not free[::pitch, ::pitch].any()  # where the wall rows and columns cross, never opened
    assert not free[n * pitch :].any() and not free[:, n * pitch :].any()  # past the last cells


def test_the_same_seed_gives_the_same_maze_and_bad_sizes_fail() -> None:
    a = generate_maze(64, 2, np.random.default_rng(1))
    assert np.array_equal(a, generate_maze(64, 2, np.random.default_rng(1)))
    assert not np.array_equal(a, generate_maze(64, 2, np.random.default_rng(2)))
    for size, corridor in ((2, 1), (10, 0)):
        with pytest.raises(InputError):
            generate_maze(size, corridor, np.random.default_rng(0))
