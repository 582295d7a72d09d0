"""The disc robot's configuration space: inflation, exact segment–square distances, the vehicle's size.

Independent reference: shapely's exact ``LineString.distance(box)`` against every occupied square (and the
map's outside), never sampling.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point, box
from shapely.ops import unary_union

from companion.errors import InputError
from companion.roadmap.collision import segments_collide
from companion.roadmap.cspace import (
    inflate,
    min_passage_cells,
    segment_square_distance,
    segments_clear,
    square_clearance_px,
    vehicle_half_span_m,
)
from companion.roadmap.grid_astar import grid_astar


def _obstacles(occupied: np.ndarray):
    """The occupied squares and the map's outside as one shapely geometry (image x = col, y = row)."""
    h, w = occupied.shape
    squares = [box(c - 0.5, r - 0.5, c + 0.5, r + 0.5) for r, c in np.argwhere(occupied)]
    outside = box(-1e3, -1e3, w + 1e3, h + 1e3).difference(box(-0.5, -0.5, w - 0.5, h - 0.5))
    return unary_union([*squares, outside])


def _random_map(rng: np.random.Generator, h: int, w: int, p: float) -> np.ndarray:
    return rng.random((h, w)) < p


def test_square_clearance_matches_brute_force() -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        occ = _random_map(rng, 14, 17, 0.08)
        got = square_clearance_px(occ)
        padded = np.pad(occ, 1, constant_values=True)
        occ_rc = np.argwhere(padded) - 1
        for r in range(occ.shape[0]):
            for c in range(occ.shape[1]):
                dr = np.maximum(np.abs(occ_rc[:, 0] - r) - 1, 0)
                dc = np.maximum(np.abs(occ_rc[:, 1] - c) - 1, 0)
                assert got[r, c] == pytest.approx(float(np.min(np.hypot(dr, dc))), abs=1e-12)


def test_segment_square_distance_matches_shapely() -> None:
    rng = np.random.default_rng(2)
    checked = 0
    for trial in range(30):
        h, w = int(rng.integers(6, 25)), int(rng.integers(6, 25))
        occ = _random_map(rng, h, w, float(rng.uniform(0.02, 0.2)))
        obstacles = _obstacles(occ)
        n = 40
        # endpoints: any real point, cell centres, half-integers, a few off the map, some zero-length
        p0 = rng.uniform(-1.0, [w, h], size=(n, 2))
        p1 = p0 + rng.normal(0.0, rng.uniform(0.5, 8.0), size=(n, 2))
        p0[:10] = np.rint(p0[:10])
        p1[:10] = np.rint(p1[:10])
        p0[10:15] = np.rint(p0[10:15] * 2) / 2
        p1[10:15] = np.rint(p1[10:15] * 2) / 2
        p1[15:18] = p0[15:18]
        max_px = 40.0
        got = segment_square_distance(occ, p0, p1, max_px=max_px)
        for i in range(n):
            a, b = tuple(p0[i]), tuple(p1[i])
            geom = Point(a) if a == b else LineString([a, b])
            want = min(obstacles.distance(geom), max_px)
            assert got[i] == pytest.approx(want, abs=1e-9), (trial, i, a, b)
            checked += 1
    assert checked == 1200


def test_segment_distance_is_capped() -> None:
    occ = np.zeros((40, 40), dtype=bool)
    occ[0, 0] = True
    d = segment_square_distance(occ, np.array([[20.0, 20.0]]), np.array([[21.0, 20.0]]), max_px=3.0)
    assert d[0] == 3.0


@pytest.mark.parametrize("radius_px", [0.0, 0.5, 1.0, 1.4, 2.0, 2.27, 3.5])
def test_segments_on_unblocked_squares_keep_the_radius(radius_px: float) -> None:
    """The soundness the planners rest on: a segment that touches only unblocked squares keeps >= R."""
    rng = np.random.default_rng(int(radius_px * 100))
    kept = 0
    for _ in range(12):
        occ = _random_map(rng, 30, 30, 0.03)
        blocked = inflate(occ, radius_px)
        cells = np.argwhere(~blocked)
        if len(cells) < 2:
            continue
        obstacles = _obstacles(occ)
        i = rng.integers(0, len(cells), size=(200, 2))
        p0 = cells[i[:, 0], ::-1].astype(float)
        p1 = cells[i[:, 1], ::-1].astype(float)
        ok = ~segments_collide(blocked, p0, p1)
        assert np.array_equal(segments_clear(occ, p0[ok], p1[ok], radius_px), np.ones(ok.sum(), dtype=bool))
        for a, b in zip(p0[ok][:20], p1[ok][:20], strict=True):
            geom = Point(a) if tuple(a) == tuple(b) else LineString([tuple(a), tuple(b)])
            assert obstacles.distance(geom) >= radius_px - 1e-9
            kept += 1
    assert kept > 0


def test_grid_astar_on_the_inflated_map_keeps_the_radius() -> None:
    rng = np.random.default_rng(5)
    radius_px = 1.8
    found = 0
    for _ in range(15):
        occ = _random_map(rng, 40, 40, 0.02)
        free = ~inflate(occ, radius_px)
        cells = np.argwhere(free)
        s, g = (tuple(int(v) for v in cells[k]) for k in rng.integers(0, len(cells), size=2))
        try:
            path, _ = grid_astar(free, s, g)
        except Exception:  # noqa: BLE001 - apart in the inflated map: nothing to check
            continue
        line = Point(path[0, ::-1]) if len(path) == 1 else LineString(path[:, ::-1].astype(float))
        assert _obstacles(occ).distance(line) >= radius_px - 1e-9
        found += 1
    assert found >= 5


@pytest.mark.parametrize("radius_px", [0.0, 0.9, 1.0, 2.0, 2.27, 2.5, 3.0, 4.6])
def test_corridor_width_needed(radius_px: float) -> None:
    """A straight corridor of W free cells passes a disc iff W >= min_passage_cells (2·ceil(ρ) + 1)."""
    need = min_passage_cells(radius_px)
    assert need >= 2 * radius_px  # never less than the exact disc needs
    assert need - 2 * radius_px < 3.0
    for width in range(1, 14):
        occ = np.ones((20, width + 2), dtype=bool)
        occ[:, 1 : width + 1] = False
        occ = np.pad(occ, ((0, 0), (3, 3)), constant_values=True)
        free = ~inflate(occ, radius_px)
        # the map's outside counts as occupied, so look at the corridor's middle, away from its ends
        through = bool(np.all(free[6:-6], axis=0).any())
        assert through == (width >= need), (width, need)


def test_inflate_radius_zero_is_identity_and_bad_radius_refused() -> None:
    occ = _random_map(np.random.default_rng(0), 10, 10, 0.2)
    assert np.array_equal(inflate(occ, 0.0), occ)
    with pytest.raises(InputError, match="radius"):
        inflate(occ, -1.0)
    with pytest.raises(InputError, match="radius"):
        inflate(occ, math.nan)


def test_vehicle_half_span(tmp_path) -> None:
    f = tmp_path / "v.toml"
    f.write_text("[physical]\nspan_m = 0.47\n")
    assert vehicle_half_span_m(f) == pytest.approx(0.235)
    f.write_text("[physical]\narm_length_m = 0.17\n")
    assert vehicle_half_span_m(f) == pytest.approx((0.34 + 0.127) / 2)
    f.write_text("[physical]\nmass_kg = 1.0\n")
    with pytest.raises(InputError, match="neither span_m nor arm_length_m"):
        vehicle_half_span_m(f)
    f.write_text("[physical]\nspan_m = -1\n")
    with pytest.raises(InputError, match="positive"):
        vehicle_half_span_m(f)
    with pytest.raises(InputError, match="cannot read"):
        vehicle_half_span_m(tmp_path / "missing.toml")
    assert 0.1 < vehicle_half_span_m() < 0.5  # the repository's vehicle
