"""Conservative resampling: a target cell is free only if every source cell it overlaps is free."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from companion.errors import InputError
from companion.maps import OccupancyGrid, load_ros_map, resample


def _grid(rows: list[str], resolution_m: float, origin_m: tuple[float, float] = (0.0, 0.0)) -> OccupancyGrid:
    """'.' free, '#' obstacle, '?' unknown."""
    chars = np.array([list(r) for r in rows])
    return OccupancyGrid(
        free=chars == ".", resolution_m=resolution_m, origin_m=origin_m, unknown=chars == "?"
    )


def _rows(grid: OccupancyGrid) -> list[str]:
    unknown = np.zeros(grid.shape, bool) if grid.unknown is None else grid.unknown
    return [
        "".join("." if f else ("?" if u else "#") for f, u in zip(fr, ur, strict=True))
        for fr, ur in zip(grid.free, unknown, strict=True)
    ]


def test_downsample_by_two_needs_all_four_cells_free() -> None:
    fine = _grid(["..#.", "....", "..?.", "...."], 0.5, origin_m=(1.0, 2.0))
    coarse = resample(fine, 1.0)
    assert _rows(coarse) == [".#", ".?"]
    assert coarse.resolution_m == 1.0 and coarse.origin_m == (1.0, 2.0)


def test_obstacle_wins_over_unknown() -> None:
    assert _rows(resample(_grid(["#?", ".."], 0.5), 1.0)) == ["#"]


def test_upsample_by_two_replicates() -> None:
    coarse = _grid([".#", "?."], 1.0)
    assert _rows(resample(coarse, 0.5)) == ["..##", "..##", "??..", "??.."]


def test_non_integer_ratio_by_hand() -> None:
    # 5 cells of 0.05 m → 2 cells of 0.125 m; coarse cell 0 covers fine [0, 2.5) → 0,1,2; cell 1 → 2,3,4.
    # Bottom-up: fine bottom row is the last string.
    fine = _grid([".....", ".....", ".....", ".....", "..#.."], 0.05)
    coarse = resample(fine, 0.125)
    assert coarse.shape == (2, 2)
    # the blocked fine cell (bottom row, col 2) is shared by both bottom coarse cells
    assert _rows(coarse) == ["..", "##"]


def test_extent_that_does_not_divide_is_padded_with_unknown_at_top_and_right() -> None:
    fine = _grid(["...", "...", "..."], 0.05, origin_m=(-1.0, 4.0))  # 0.15 m → ceil(1.2) = 2 cells
    coarse = resample(fine, 0.125)
    assert coarse.shape == (2, 2) and coarse.origin_m == (-1.0, 4.0)
    assert _rows(coarse) == ["??", ".?"]  # only the bottom-left cell lies wholly inside


def test_same_resolution_is_a_copy() -> None:
    g = _grid([".#", "?."], 0.125)
    out = resample(g, 0.125)
    assert _rows(out) == _rows(g) and out is not g


@pytest.mark.parametrize("factor", [2, 3, 4])
def test_upsample_then_downsample_is_identity(factor: int) -> None:
    free = np.random.default_rng(factor).random((13, 11)) < 0.7
    g = OccupancyGrid(free=free, resolution_m=0.125, origin_m=(0.3, -0.7))
    up = resample(g, 0.125 / factor)
    assert up.shape == (13 * factor, 11 * factor) and up.unknown is None
    np.testing.assert_array_equal(up.free, np.kron(free, np.ones((factor, factor), bool)))
    np.testing.assert_array_equal(resample(up, 0.125).free, free)


@pytest.mark.parametrize(("src", "dst"), [(0.05, 0.125), (0.125, 0.05), (0.1, 0.3), (0.3, 0.125)])
def test_conservative_and_extent_on_random_grids(src: float, dst: float) -> None:
    rng = np.random.default_rng(11)
    fine = OccupancyGrid(free=rng.random((23, 19)) < 0.85, resolution_m=src, origin_m=(2.0, -1.0))
    out = resample(fine, dst)
    rows, cols = fine.shape
    # extent: covers the source and overshoots by less than one target cell
    for n_src, n_dst in ((rows, out.shape[0]), (cols, out.shape[1])):
        assert n_dst * dst >= n_src * src - 1e-9 and n_dst * dst < n_src * src + dst
    assert out.origin_m == fine.origin_m
    # brute force: for each free target cell, every source cell overlapping it (in world metres) is free
    ox, oy = fine.origin_m
    for r, c in np.argwhere(out.free):
        x0, x1 = ox + c * dst, ox + (c + 1) * dst
        y1 = oy + (out.shape[0] - r) * dst
        y0 = y1 - dst
        assert x1 <= ox + cols * src + 1e-9 and y1 <= oy + rows * src + 1e-9
        c_lo, c_hi = math.floor((x0 - ox) / src + 1e-9), math.ceil((x1 - ox) / src - 1e-9)
        b_lo, b_hi = math.floor((y0 - oy) / src + 1e-9), math.ceil((y1 - oy) / src - 1e-9)
        assert fine.free[rows - b_hi : rows - b_lo, c_lo:c_hi].all()
    # world positions agree: the centre of the bottom-left target cell maps into the bottom-left source area
    xy = out.px_to_world(np.array([[0.0, out.shape[0] - 1.0]]))[0]
    assert xy[0] == pytest.approx(ox + dst / 2) and xy[1] == pytest.approx(oy + dst / 2)


def test_house_map_to_the_paper_scale(data_dir: Path) -> None:
    house = load_ros_map(data_dir / "ros_maps/small_house/map.yaml")
    out = resample(house, 0.125)
    assert out.shape == (200, 200) and out.origin_m == (-12.5, -12.5)
    assert out.free.any() and out.unknown is not None
    assert out.free.mean() <= house.free.mean()


@pytest.mark.parametrize("bad", [0.0, -0.1, float("nan"), float("inf")])
def test_bad_resolution(bad: float) -> None:
    with pytest.raises(InputError, match="resolution_m"):
        resample(_grid(["."], 0.1), bad)
