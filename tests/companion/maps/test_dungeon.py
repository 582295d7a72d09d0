import csv

import cv2
import numpy as np
import pytest

from companion.cli import main
from companion.maps.dungeon import DungeonParams, generate_dungeons
from companion.maps.regions import PATH_CONNECTIVITY, free_regions


def test_deterministic_from_the_seed():
    a, sa = generate_dungeons(20, seed=4)
    b, sb = generate_dungeons(20, seed=4)
    c, _ = generate_dungeons(20, seed=5)
    np.testing.assert_array_equal(a, b)
    assert sa == sb
    assert not np.array_equal(a, c)


def test_distribution_matches_the_paper():
    maps, specs = generate_dungeons(400, seed=1)
    assert maps.shape == (400, 64, 64) and maps.dtype == np.uint8 and set(np.unique(maps)) <= {0, 1}
    rooms = [len(s.rooms) for s in specs]
    assert min(rooms) == 2 and max(rooms) == 8
    sides = np.array([r[2:] for s in specs for r in s.rooms])
    assert sides.min() == 16 and sides.max() == 30
    widths = np.array([c[0] for s in specs for c in s.corridors])
    assert widths.min() == 7 and widths.max() == 13
    assert all(len(s.corridors) == len(s.rooms) - 1 for s in specs)
    regions = [free_regions(m == 0, connectivity=PATH_CONNECTIVITY)[1] for m in maps]
    assert max(regions) >= 2  # missing joins leave several free regions
    assert all(r >= 1 for r in regions)
    touches_edge = sum(bool((m[0] == 0).any() or (m[:, 0] == 0).any()) for m in maps)
    assert touches_edge > 100  # free space may reach the image edge


def test_cli_writes_pngs_and_csv(tmp_path, capsys):
    out = tmp_path / "d"
    assert main(["maps", "generate", "--count", "5", "--seed", "3", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "maps.csv").open()))
    assert len(rows) == 5 and rows[0]["seed"] == "3"
    maps, specs = generate_dungeons(5, seed=3)
    for row, m, spec in zip(rows, maps, specs, strict=True):
        img = cv2.imread(str(out / row["file"]), cv2.IMREAD_GRAYSCALE)
        np.testing.assert_array_equal(img > 0, m == 1)
        assert int(row["n_rooms"]) == len(spec.rooms)
    assert main(["maps", "generate", "--count", "0", "--seed", "3", "--out", str(out)]) == 2


def test_bad_params():
    with pytest.raises(ValueError, match="rooms_min"):
        DungeonParams(rooms_min=5, rooms_max=2)
    big = DungeonParams().scaled(256)
    assert big.room_side_min_px == 64 and big.corridor_width_max_px == 52
