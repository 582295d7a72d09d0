"""Paper-convention map images: nonzero / white = obstacle, ``invert`` for the inverse."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.errors import InputError, MapFormatError
from companion.maps import OccupancyGrid, load_image, save_image

OBSTACLE = np.array([[1, 0, 0], [1, 1, 0]], dtype=np.uint8)


@pytest.mark.parametrize("scale", [1, 255])
@pytest.mark.parametrize("suffix", [".png", ".bmp"])
def test_binary_masks_nonzero_is_obstacle(tmp_path: Path, scale: int, suffix: str) -> None:
    path = tmp_path / f"m{suffix}"
    cv2.imwrite(str(path), OBSTACLE * scale)
    grid = load_image(path)
    np.testing.assert_array_equal(grid.free, OBSTACLE == 0)
    assert grid.resolution_m == 0.125 and grid.origin_m == (0.0, 0.0)
    assert grid.unknown is None
    np.testing.assert_array_equal(load_image(path, invert=True).free, OBSTACLE == 1)


def test_threshold_is_fifty_percent_of_full_scale(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "g.png"), np.array([[0, 127, 128, 255]], dtype=np.uint8))
    assert load_image(tmp_path / "g.png").free.tolist() == [[True, True, False, False]]
    cv2.imwrite(str(tmp_path / "g16.png"), np.array([[0, 32767, 32768, 65535]], dtype=np.uint16))
    assert load_image(tmp_path / "g16.png").free.tolist() == [[True, True, False, False]]


def test_colour_and_alpha_images_go_through_gray(tmp_path: Path) -> None:
    # BGR: white, pure green (luma .587 → obstacle), pure blue (luma .114 → free), black
    bgr = np.array([[[255, 255, 255], [0, 255, 0], [255, 0, 0], [0, 0, 0]]], dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "c.png"), bgr)
    assert load_image(tmp_path / "c.png").free.tolist() == [[False, False, True, True]]
    bgra = np.concatenate([bgr, np.zeros((1, 4, 1), np.uint8)], axis=2)  # alpha is ignored
    cv2.imwrite(str(tmp_path / "ca.png"), bgra)
    assert load_image(tmp_path / "ca.png").free.tolist() == [[False, False, True, True]]


def test_resolution_and_origin_overrides(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "m.png"), OBSTACLE * 255)
    grid = load_image(tmp_path / "m.png", resolution_m=0.05, origin_m=(1.5, -2.0))
    assert grid.resolution_m == 0.05 and grid.origin_m == (1.5, -2.0)


@pytest.mark.parametrize("suffix", [".png", ".bmp"])
def test_save_round_trip(tmp_path: Path, suffix: str) -> None:
    free = np.random.default_rng(3).random((17, 29)) < 0.5
    unknown = np.zeros_like(free)
    unknown[0, 0] = free[0, 0] = False
    grid = OccupancyGrid(free=free, resolution_m=0.125, unknown=unknown)
    path = save_image(grid, tmp_path / f"r{suffix}")
    np.testing.assert_array_equal(load_image(path).free, free)
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert raw is not None
    assert raw.dtype == np.uint8 and set(np.unique(raw)) <= {0, 255}


def test_save_refuses_other_formats(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="jpg"):
        save_image(OccupancyGrid(free=np.ones((2, 2), bool)), tmp_path / "x.jpg")


def test_bad_files_raise_map_format_error_naming_the_file(tmp_path: Path) -> None:
    with pytest.raises(MapFormatError, match=r"nope\.png.*does not exist"):
        load_image(tmp_path / "nope.png")
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(MapFormatError, match=r"empty\.png.*is empty"):
        load_image(tmp_path / "empty.png")
    (tmp_path / "junk.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    with pytest.raises(MapFormatError, match=r"junk\.png.*not a readable image"):
        load_image(tmp_path / "junk.png")
    (tmp_path / "dir.png").mkdir()
    with pytest.raises(MapFormatError, match="not a regular file"):
        load_image(tmp_path / "dir.png")
