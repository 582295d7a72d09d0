"""Map frame ↔ geodetic: round trips to millimetres, the heading's direction, pymap3d as the reference."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest

from companion.mavlink.geodesy import MapAnchor


@pytest.mark.parametrize("heading_deg", [0.0, 37.5, 90.0, -120.0, 359.0])
@pytest.mark.parametrize("lat_deg", [-35.363261, 0.0, 47.397742, 78.2])
def test_round_trip_to_millimetres(lat_deg: float, heading_deg: float) -> None:
    anchor = MapAnchor(lat_deg, 149.16523, 584.0, heading_deg, (12.5, -3.25))
    rng = np.random.default_rng(7)
    xy = rng.uniform(-500.0, 500.0, size=(200, 2))
    back = anchor.geodetic_to_map(anchor.map_to_geodetic(xy))
    assert np.abs(back - xy).max() < 1e-3


def test_heading_zero_puts_x_east_and_y_north() -> None:
    a = MapAnchor(-35.0, 149.0, 100.0, 0.0, (0.0, 0.0))
    (lat_e, lon_e), (lat_n, lon_n) = a.map_to_geodetic(np.array([[10.0, 0.0], [0.0, 10.0]]))
    e, n, _ = pymap3d.geodetic2enu(lat_e, lon_e, 100.0, -35.0, 149.0, 100.0)
    assert e == pytest.approx(10.0, abs=1e-6) and n == pytest.approx(0.0, abs=1e-6)
    e, n, _ = pymap3d.geodetic2enu(lat_n, lon_n, 100.0, -35.0, 149.0, 100.0)
    assert e == pytest.approx(0.0, abs=1e-6) and n == pytest.approx(10.0, abs=1e-6)


def test_heading_is_the_bearing_of_the_map_y_axis() -> None:
    a = MapAnchor(10.0, 20.0, 0.0, 90.0, (5.0, 5.0))  # +y points east, so +x points south
    en = a.map_to_enu_m(np.array([[5.0, 6.0], [6.0, 5.0]]))
    assert en[0] == pytest.approx([1.0, 0.0])
    assert en[1] == pytest.approx([0.0, -1.0])
    # the anchor point itself is the geodetic anchor
    lat, lon = a.map_to_geodetic(np.array([[5.0, 5.0]]))[0]
    assert (lat, lon) == pytest.approx((10.0, 20.0), abs=1e-12)


def test_distances_are_kept() -> None:
    a = MapAnchor(-35.363261, 149.16523, 584.0, 23.0, (0.0, 0.0))
    p = a.map_to_geodetic(np.array([[0.0, 0.0], [30.0, 40.0]]))
    e, n, _ = pymap3d.geodetic2enu(p[1, 0], p[1, 1], 584.0, p[0, 0], p[0, 1], 584.0)
    assert math.hypot(e, n) == pytest.approx(50.0, abs=1e-4)


@pytest.mark.parametrize(
    "kwargs",
    [dict(lat_deg=91.0, lon_deg=0.0), dict(lat_deg=0.0, lon_deg=181.0), dict(lat_deg=0.0, lon_deg=0.0,
     heading_deg=math.nan), dict(lat_deg=math.nan, lon_deg=0.0)],
)  # fmt: skip
def test_bad_anchor_is_refused(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        MapAnchor(**kwargs)
