"""``.npy`` obstacle arrays."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from companion.errors import MapFormatError
from companion.maps import load_npy

OBSTACLE = np.array([[1, 0, 0], [1, 1, 0]])


@pytest.mark.parametrize("dtype", [np.bool_, np.uint8, np.int64, np.float32])
def test_nonzero_is_obstacle(tmp_path: Path, dtype: type) -> None:
    np.save(tmp_path / "m.npy", OBSTACLE.astype(dtype))
    grid = load_npy(tmp_path / "m.npy", resolution_m=0.15, origin_m=(1.0, 2.0))
    np.testing.assert_array_equal(grid.free, OBSTACLE == 0)
    assert grid.resolution_m == 0.15 and grid.origin_m == (1.0, 2.0)
    np.testing.assert_array_equal(load_npy(tmp_path / "m.npy", invert=True).free, OBSTACLE == 1)


def test_defaults_are_the_paper_scale(tmp_path: Path) -> None:
    np.save(tmp_path / "m.npy", OBSTACLE)
    grid = load_npy(tmp_path / "m.npy")
    assert grid.resolution_m == 0.125 and grid.origin_m == (0.0, 0.0)


@pytest.mark.parametrize(
    ("array", "message"),
    [
        (np.zeros((2, 3, 3), np.uint8), "2-D"),
        (np.zeros((0, 3), np.uint8), "2-D"),
        (np.array([["a", "b"]]), "bool or numeric"),
        (np.array([[0.0, np.nan]]), "NaN"),
    ],
)
def test_bad_arrays(tmp_path: Path, array: np.ndarray, message: str) -> None:
    np.save(tmp_path / "bad.npy", array)
    with pytest.raises(MapFormatError, match=message) as info:
        load_npy(tmp_path / "bad.npy")
    assert "bad.npy" in str(info.value)


def test_pickles_and_junk_are_refused(tmp_path: Path) -> None:
    np.save(tmp_path / "obj.npy", np.array([[None, 1]], dtype=object), allow_pickle=True)
    with pytest.raises(MapFormatError, match="obj.npy"):
        load_npy(tmp_path / "obj.npy")
    (tmp_path / "junk.npy").write_bytes(b"hello")
    with pytest.raises(MapFormatError, match="junk.npy"):
        load_npy(tmp_path / "junk.npy")
    with pytest.raises(MapFormatError, match="does not exist"):
        load_npy(tmp_path / "none.npy")
