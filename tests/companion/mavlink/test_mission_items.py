"""The mission of a path, and the QGC WPL 110 file."""

from __future__ import annotations

import math

import pytest

from companion.errors import InputError
from companion.mavlink.mission_items import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    first_waypoint_seq,
    path_mission,
)
from companion.mavlink.wpl import read_wpl, write_wpl

HOME = (-35.363261, 149.16523, 584.0)
WPS = [(-35.3632, 149.1652), (-35.3631, 149.1653), (-35.3630, 149.1655)]


def test_layout_home_takeoff_speed_waypoints_land() -> None:
    items = path_mission(WPS, home_geo=HOME, alt_rel_m=2.5, speed_m_s=1.5, end="land")
    assert [it.seq for it in items] == list(range(len(items)))
    assert [it.command for it in items] == [
        MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_TAKEOFF, MAV_CMD_DO_CHANGE_SPEED,
        MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LAND,
    ]  # fmt: skip
    home, takeoff, speed = items[:3]
    assert home.frame == MAV_FRAME_GLOBAL and home.alt_m == 584.0 and (home.lat_deg, home.lon_deg) == HOME[:2]
    assert takeoff.frame == MAV_FRAME_GLOBAL_RELATIVE_ALT and takeoff.alt_m == 2.5
    assert speed.param1 == 1 and speed.param2 == 1.5  # ground speed, m/s
    for it, (lat, lon) in zip(items[3:6], WPS, strict=True):
        assert it.frame == MAV_FRAME_GLOBAL_RELATIVE_ALT and it.alt_m == 2.5
        assert (it.x_int, it.y_int) == (round(lat * 1e7), round(lon * 1e7))
    assert (items[-1].lat_deg, items[-1].lon_deg, items[-1].alt_m) == (*WPS[-1], 0.0)
    assert items[first_waypoint_seq()].command == MAV_CMD_DO_CHANGE_SPEED


def test_end_actions() -> None:
    rtl = path_mission(WPS, home_geo=HOME, alt_rel_m=2, speed_m_s=1, end="rtl")
    assert rtl[-1].command == MAV_CMD_NAV_RETURN_TO_LAUNCH
    none = path_mission(WPS, home_geo=HOME, alt_rel_m=2, speed_m_s=1, end="none")
    assert none[-1].command == MAV_CMD_NAV_WAYPOINT and len(none) == len(rtl) - 1


@pytest.mark.parametrize(
    "kw", [dict(alt_rel_m=0.0), dict(alt_rel_m=math.nan), dict(speed_m_s=-1.0), dict(end="crash"),
           dict(acceptance_radius_m=-0.1)],
)  # fmt: skip
def test_bad_values_are_refused(kw: dict) -> None:
    args = dict(home_geo=HOME, alt_rel_m=2.0, speed_m_s=1.0) | kw
    with pytest.raises(ValueError):
        path_mission(WPS, **args)
    with pytest.raises(ValueError):
        path_mission([], home_geo=HOME, alt_rel_m=2.0, speed_m_s=1.0)


def test_same_as_compares_the_wire_values() -> None:
    a = path_mission(WPS, home_geo=HOME, alt_rel_m=2, speed_m_s=1)
    b = path_mission([(lat + 2e-8, lon) for lat, lon in WPS], home_geo=HOME, alt_rel_m=2, speed_m_s=1)
    assert all(x.same_as(y) for x, y in zip(a, b, strict=True))  # below the 1e-7 degree integer step
    c = path_mission([(lat + 3e-7, lon) for lat, lon in WPS], home_geo=HOME, alt_rel_m=2, speed_m_s=1)
    assert not a[3].same_as(c[3])


def test_wpl_round_trip_keeps_the_integers(tmp_path) -> None:
    items = path_mission(WPS, home_geo=HOME, alt_rel_m=2.0, speed_m_s=1.25, acceptance_radius_m=0.5)
    f = tmp_path / "m.waypoints"
    write_wpl(f, items)
    text = f.read_text().splitlines()
    assert text[0] == "QGC WPL 110" and len(text) == len(items) + 1
    assert text[1].split("\t")[:4] == ["0", "1", "0", "16"]  # home at seq 0, current, absolute frame
    back = read_wpl(f)
    assert len(back) == len(items)
    assert all(a.same_as(b) for a, b in zip(items, back, strict=True))


def test_wpl_bad_file(tmp_path) -> None:
    f = tmp_path / "bad.waypoints"
    f.write_text("QGC WPL 110\n0\t1\t0\n")
    with pytest.raises(InputError, match="line 2"):
        read_wpl(f)
    f.write_text("hello\n")
    with pytest.raises(InputError, match="QGC WPL 110"):
        read_wpl(f)


def test_wpl_coordinates_survive_rounding_and_truncation(tmp_path) -> None:
    # QGroundControl rounds lat * 1e7, MAVProxy truncates it: both must give the mission's integers.
    rng = __import__("numpy").random.default_rng(3)
    wps = [(float(a), float(b)) for a, b in rng.uniform(-80, 80, size=(200, 2))]
    items = path_mission(wps, home_geo=(-35.1, -149.2, 10.0), alt_rel_m=2.0, speed_m_s=1.0)
    f = tmp_path / "m.waypoints"
    write_wpl(f, items)
    for line, it in zip(f.read_text().splitlines()[1:], items, strict=True):
        lat, lon = (float(v) for v in line.split("\t")[8:10])
        assert (int(lat * 1e7), int(lon * 1e7)) == (it.x_int, it.y_int)
        assert (round(lat * 1e7), round(lon * 1e7)) == (it.x_int, it.y_int)
