"""Footprint collisions: hand-computed cases, and the exact disc-square test checked by dense sampling."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from companion.errors import InputError
from companion.maps.grid import OccupancyGrid
from ground_tools.collision import (
    VEHICLE_CONFIG,
    FootprintOptions,
    densify,
    disc_square_distance_m,
    footprint_collisions,
    footprint_collisions_px,
    vehicle_footprint_radius_m,
)

# 8 x 8 at 0.125 m, origin (0, 0); one obstacle at (row 4, col 6): x in [0.75, 0.875], y in [0.375, 0.5].
OCC = np.zeros((8, 8), dtype=np.uint8)
OCC[4, 6] = 1
GRID = OccupancyGrid.from_obstacles(OCC, resolution_m=0.125)


def _one(xy: tuple[float, float], radius_m: float, near_margin_m: float = 0.1):
    opts = FootprintOptions(radius_m=radius_m, near_margin_m=near_margin_m, outside_is_obstacle=False)
    return footprint_collisions(GRID, np.array([xy]), opts)


def test_a_disc_exactly_touching_a_side_collides() -> None:
    rep = _one((0.5, 0.4375), 0.25)  # 0.25 m left of the square's left side
    assert rep.clearance_m.tolist() == [0.25]
    assert rep.collision.tolist() == [True] and rep.near.tolist() == [False]
    rep = _one((0.5, 0.4375), 0.25 - 2.0**-30)
    assert rep.collision.tolist() == [False] and rep.near.tolist() == [True]


def test_a_disc_exactly_touching_a_corner_collides() -> None:
    # 3-4-5 from the square's top-left corner (0.75, 0.5): (-3/16, +4/16) -> 5/16 m
    xy = (0.75 - 0.1875, 0.5 + 0.25)
    rep = _one(xy, 0.3125)
    assert rep.clearance_m.tolist() == [0.3125] and rep.collision.tolist() == [True]
    rep = _one(xy, 0.3125 - 2.0**-30)
    assert rep.collision.tolist() == [False] and rep.near.tolist() == [True]
    rep = _one(xy, 0.2, near_margin_m=0.1125)  # 0.2 + 0.1125 = 0.3125: just near
    assert rep.near.tolist() == [True]
    rep = _one(xy, 0.2, near_margin_m=0.1)
    assert rep.near.tolist() == [False] and rep.clearance_m.tolist() == [math.inf]


def test_a_centre_inside_an_obstacle() -> None:
    rep = _one((0.8, 0.4), 0.01)
    assert rep.clearance_m.tolist() == [0.0] and rep.collision.tolist() == [True]


def test_counts_along_a_corridor_by_hand() -> None:
    # 3 x 10 cells of 1 m; obstacle (row 0, col 5): x in [5, 6], y in [2, 3]. Fly y = 1.5 from x = 0.5 to
    # 9.5: samples every 0.5 m (18 steps), 0.5 m below the square: x = 5, 5.5, 6 touch it (collisions);
    # near within 0.75 m: dx <= sqrt(0.75**2 - 0.5**2) = 0.559, so x = 4.5 and 6.5.
    occ = np.zeros((3, 10), dtype=np.uint8)
    occ[0, 5] = 1
    grid = OccupancyGrid.from_obstacles(occ, resolution_m=1.0)
    traj = np.array([[0.5, 1.5], [9.5, 1.5]])
    opts = FootprintOptions(radius_m=0.5, near_margin_m=0.25, outside_is_obstacle=False)
    rep = footprint_collisions(grid, traj, opts)
    assert rep.n_samples == 19
    np.testing.assert_allclose(rep.samples_xy_m[:, 0], np.arange(0.5, 9.75, 0.5))
    assert rep.samples_xy_m[rep.collision, 0].tolist() == [5.0, 5.5, 6.0]
    assert rep.samples_xy_m[rep.near, 0].tolist() == [4.5, 6.5]
    assert (rep.n_collisions, rep.n_collision_events, rep.n_near) == (3, 1, 2)
    # With the outside of the map as obstacle, both ends (0.5 m from the edge) collide as well.
    opts = FootprintOptions(radius_m=0.5, near_margin_m=0.25, outside_is_obstacle=True)
    rep = footprint_collisions(grid, traj, opts)
    assert (rep.n_collisions, rep.n_collision_events, rep.n_near) == (5, 3, 2)
    assert rep.summary()["min_clearance_m"] == 0.5


def test_collision_radius_adds_the_margin() -> None:
    opts = FootprintOptions(radius_m=0.2, collision_margin_m=0.05, outside_is_obstacle=False)
    rep = footprint_collisions(GRID, np.array([[0.5, 0.4375]]), opts)
    assert rep.radius_m == 0.25 and rep.collision.tolist() == [True]


def test_densify_never_steps_more_than_half_a_cell() -> None:
    pts = np.array([[0.0625, 0.0625], [0.9375, 0.0625], [0.9375, 0.9], [0.9375, 0.9], [0.1, 0.2]])
    samples, seg = densify(pts, 0.0625)
    steps = np.hypot(*np.diff(samples, axis=0).T)
    assert steps.max() <= 0.0625 + 1e-12
    assert samples.shape[0] == 1 + 14 + math.ceil(0.8375 / 0.0625) + 1 + math.ceil(
        math.hypot(0.8375, 0.7) / 0.0625
    )
    # every input point is a sample, and segment indices run 0..N-1 in order
    for p in pts:
        assert np.any(np.all(np.isclose(samples, p, atol=1e-12), axis=1))
    assert seg[0] == 0 and seg[-1] == len(pts) - 1 and np.all(np.diff(seg) >= 0)


def test_a_fast_pass_across_a_corner_is_not_skipped() -> None:
    # Two fixes 1.06 m apart whose straight line touches the obstacle's corner (0.75, 0.5). Every point of
    # the densified line is within a quarter cell (0.03125 m) of a sample, so a disc of that radius
    # finds the corner; the two fixes alone are 0.35 m from it.
    traj = np.array([[0.25, 0.0], [1.0, 0.75]])  # y = x - 0.25
    opts = FootprintOptions(radius_m=0.03125, near_margin_m=0.0, outside_is_obstacle=False)
    rep = footprint_collisions(GRID, traj, opts)
    assert rep.n_collisions >= 1 and not rep.collision[0] and not rep.collision[-1]


def test_pixel_trajectory_is_the_same_as_metres() -> None:
    px = np.array([[1.0, 1.0], [6.0, 4.0]])
    opts = FootprintOptions(radius_m=0.1, outside_is_obstacle=False)
    a = footprint_collisions_px(GRID, px, opts)
    b = footprint_collisions(GRID, GRID.px_to_world(px), opts)
    assert np.array_equal(a.samples_xy_m, b.samples_xy_m) and np.array_equal(a.collision, b.collision)
    assert a.collision[-1]  # X,Y = 6,4 is the obstacle cell


def test_default_radius_is_half_the_span(tmp_path: Path) -> None:
    cfg = tmp_path / "v.toml"
    cfg.write_text("[physical]\nspan_m = 0.47\narm_length_m = 0.17\n")
    assert vehicle_footprint_radius_m(cfg) == 0.235
    cfg.write_text("[physical]\narm_length_m = 0.17\n")  # no span: two arms + a 5-inch propeller
    assert vehicle_footprint_radius_m(cfg) == pytest.approx((2 * 0.17 + 0.127) / 2)
    for text in ("[physical]\nspan_m = -1.0\n", "[physical]\nspan_m = true\n", "[other]\n", "[physical]\n"):
        cfg.write_text(text)
        with pytest.raises(InputError):
            vehicle_footprint_radius_m(cfg)
    with pytest.raises(InputError, match="missing.toml"):
        vehicle_footprint_radius_m(tmp_path / "missing.toml")
    r = vehicle_footprint_radius_m()  # the repository's own config
    assert VEHICLE_CONFIG.is_file() and 0.2 < r < 0.3
    rep = footprint_collisions(GRID, np.array([[0.5, 0.5]]))
    assert rep.radius_m == r


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"radius_m": 0.0}, "radius_m"),
        ({"radius_m": math.nan}, "radius_m"),
        ({"near_margin_m": -0.1}, "near_margin_m"),
        ({"collision_margin_m": math.inf}, "collision_margin_m"),
        ({"max_step_cells": 0.75}, "0.75"),
        ({"max_step_cells": 0}, "max_step_cells"),
    ],
)
def test_bad_options(kwargs: dict, needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        FootprintOptions(**kwargs)


def test_bad_trajectories() -> None:
    opts = FootprintOptions(radius_m=0.1)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        footprint_collisions(GRID, np.zeros(3), opts)
    with pytest.raises(ValueError, match="point 1 is not finite"):
        footprint_collisions(GRID, np.array([[0.0, 0.0], [np.nan, 1.0]]), opts)
    with pytest.raises(ValueError, match="OccupancyGrid"):
        footprint_collisions(OCC, np.zeros((1, 2)), opts)  # type: ignore[arg-type]


# ---- independent checks by dense sampling (sampling can only confirm; the implementation is exact) ----


def test_disc_square_distance_against_dense_sampling_of_the_square() -> None:
    rng = np.random.default_rng(7)
    n = 400
    lo = rng.uniform(-2, 2, (n, 2))
    hi = lo + rng.uniform(0.05, 1.0, (n, 1))  # squares
    p = rng.uniform(-3, 3, (n, 2))
    dist, dist2 = disc_square_distance_m(p, lo, hi)
    assert np.allclose(dist * dist, dist2)
    g = np.linspace(0.0, 1.0, 201)
    for i in range(n):
        xs = lo[i, 0] + g * (hi[i, 0] - lo[i, 0])
        ys = lo[i, 1] + g * (hi[i, 1] - lo[i, 1])
        sq = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
        sampled = np.hypot(*(sq - p[i]).T).min()
        step = (hi[i, 0] - lo[i, 0]) / 200
        assert dist[i] <= sampled + 1e-12  # no sample is closer than the exact distance
        assert sampled <= dist[i] + step  # and the samples come within one step of it


def test_footprint_against_dense_sampling_of_the_disc_on_random_maps() -> None:
    rng = np.random.default_rng(2024)
    for trial in range(30):
        h, w = rng.integers(3, 14, size=2) if trial < 20 else rng.integers(30, 60, size=2)
        res = float(rng.uniform(0.05, 0.3))
        origin = tuple(rng.uniform(-3, 3, 2))
        # the large maps are sparse, so that the distance pre-filter skips most samples
        occ = rng.random((h, w)) < (rng.uniform(0.05, 0.4) if trial < 20 else rng.uniform(0.002, 0.01))
        grid = OccupancyGrid.from_obstacles(occ, resolution_m=res, origin_m=origin)
        radius = float(rng.uniform(0.2, 2.5) * res)
        lo_m = np.array(origin)
        hi_m = lo_m + res * np.array([w, h])
        traj = rng.uniform(lo_m, hi_m, size=(6, 2))
        near_m = float(rng.uniform(0.0, 3.0) * res)
        outside = bool(trial % 2)
        opts = FootprintOptions(radius_m=radius, near_margin_m=near_m, outside_is_obstacle=outside)
        rep = footprint_collisions(grid, traj, opts)
        # the window search against all occupied squares of the map
        rows, cols = np.nonzero(occ)
        sq_lo = np.stack([origin[0] + cols * res, origin[1] + (h - 1 - rows) * res], axis=1)
        all_d, _ = disc_square_distance_m(rep.samples_xy_m[:, None, :], sq_lo[None], sq_lo[None] + res)
        brute = all_d.min(axis=1) if rows.size else np.full(rep.n_samples, np.inf)
        if outside:  # the four half-planes beyond the map's edges
            lo_d = np.minimum(rep.samples_xy_m - lo_m, hi_m - rep.samples_xy_m).min(axis=1)
            brute = np.minimum(brute, np.maximum(lo_d, 0.0))
        within = brute <= radius
        assert np.array_equal(rep.collision, within)
        reach = brute <= radius + near_m
        assert np.array_equal(rep.near, reach & ~within)
        assert np.allclose(rep.clearance_m[reach], brute[reach]) and np.all(np.isinf(rep.clearance_m[~reach]))
        # dense points of each disc (boundary included), looked up in the map
        k = 41
        g = np.linspace(-radius, radius, k)
        offs = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
        offs = offs[np.hypot(*offs.T) <= radius]
        ring = radius * np.stack(
            [np.cos(np.linspace(0, 2 * np.pi, 720)), np.sin(np.linspace(0, 2 * np.pi, 720))], 1
        )
        offs = np.vstack([offs, ring])
        h_step = 2 * radius / (k - 1)
        for i, c in enumerate(rep.samples_xy_m):
            pts = c + offs
            col = np.floor((pts[:, 0] - origin[0]) / res).astype(int)
            vb = np.floor((pts[:, 1] - origin[1]) / res).astype(int)
            ok = (col >= 0) & (col < w) & (vb >= 0) & (vb < h)
            hit = bool(occ[h - 1 - vb[ok], col[ok]].any()) or (outside and not ok.all())
            if hit:
                assert rep.collision[i], f"sample {c} touches an obstacle but was not flagged"
            if rep.collision[i] and rep.clearance_m[i] < radius - 2 * h_step:
                assert hit, f"sample {c} flagged with clearance {rep.clearance_m[i]} but no disc point hits"
