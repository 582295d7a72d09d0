"""Indoor map families: valid maps, reproducible from the seed, each with the structure it is named for."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from companion.maps.indoor import DEFAULT_MIX, FAMILIES, generate_indoor_map, generate_indoor_maps
from companion.skeleton.features import wall_distance_cells


@pytest.mark.parametrize("family", list(FAMILIES))
def test_every_family_draws_valid_maps(family: str) -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        m = generate_indoor_map(family, rng)
        assert m.shape == (64, 64) and m.dtype == np.uint8 and set(np.unique(m)) <= {0, 1}
        assert (m == 0).mean() >= 0.05 and (m == 1).any()


def test_families_have_their_structure() -> None:
    rng = np.random.default_rng(11)
    # Mazes: passages at most 5 wide, so no free cell is more than 3 from a wall.
    for _ in range(20):
        assert wall_distance_cells(generate_indoor_map("maze", rng) == 0).max() <= 3
    # Clutter: a dungeon with more, smaller obstacle pieces than the dungeon it came from.
    pieces = [
        cv2.connectedComponents(generate_indoor_map(f, rng))[0]
        for f in ("dungeon", "clutter")
        for _ in range(20)
    ]
    assert np.mean(pieces[20:]) > 2 * np.mean(pieces[:20])
    # Warehouses: aisles 2-8 wide everywhere (no free cell 8 from a wall; dungeon rooms reach 8-21);
    # scattered blocks cover 3-30 % of the map (up to 45 % with chance merges and a border wall);
    # houses: rooms joined through doors, so few free regions unless furniture blocks a door.
    assert all(wall_distance_cells(generate_indoor_map("warehouse", rng) == 0).max() < 8 for _ in range(40))
    share = [(generate_indoor_map("scatter", rng)[1:-1, 1:-1] == 1).mean() for _ in range(40)]
    assert 0.02 <= min(share) and max(share) <= 0.45 and np.std(share) > 0.03
    free_regions = [
        cv2.connectedComponents((generate_indoor_map("house", rng) == 0).view(np.uint8), connectivity=8)[0]
        - 1
        for _ in range(40)
    ]
    assert np.median(free_regions) <= 2


def test_mixture_reproducible_and_shared_as_asked() -> None:
    a, fa = generate_indoor_maps(400, seed=5)
    b, fb = generate_indoor_maps(400, seed=5)
    c, _ = generate_indoor_maps(400, seed=6)
    assert np.array_equal(a, b) and fa == fb and not np.array_equal(a, c)
    for family, share in DEFAULT_MIX.items():
        assert abs(fa.count(family) / 400 - share) < 0.06, family
    mazes, families = generate_indoor_maps(5, seed=1, mix={"maze": 1.0})
    assert families == ["maze"] * 5 and mazes.shape == (5, 64, 64)


def test_bad_family_or_mix() -> None:
    with pytest.raises(ValueError, match="unknown map family"):
        generate_indoor_map("castle", np.random.default_rng(0))
    with pytest.raises(ValueError, match="mix"):
        generate_indoor_maps(3, seed=0, mix={"maze": 0.0})
    with pytest.raises(ValueError, match="count"):
        generate_indoor_maps(-1, seed=0)
