"""Tracking-aware leg speeds: the formula on hand-built corners, the mission's DO_CHANGE_SPEED items, and one
flown corner in vehicle_sim whose deviation stays inside the margin the speed was chosen for."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.daemon.tracking import OVERSHOOT_S, leg_speeds, turn_factor
from companion.mavlink.mission_items import MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_WAYPOINT, path_mission


def test_turn_factor() -> None:
    assert turn_factor(0.0) == 0.0
    assert turn_factor(math.radians(30)) == pytest.approx(0.5)
    assert turn_factor(math.pi / 2) == pytest.approx(1.0)
    assert turn_factor(math.radians(135)) == 1.0


def test_straight_legs_fly_at_cruise_and_corners_slow_down() -> None:
    pts = np.array([[0.0, 0.0], [0.0, 5.0], [0.0, 10.0], [5.0, 10.0], [5.0, 15.0]])
    clear = np.array([1.0, 1.0, 0.5, 0.3, 2.0])
    v = leg_speeds(pts, clear, robot_radius_m=0.2, cruise_m_s=2.0, min_speed_m_s=0.1)
    assert v[1] == 2.0  # no turn at (0, 5)
    assert v[2] == pytest.approx((0.5 - 0.2) / OVERSHOOT_S)  # 90°
    assert v[3] == pytest.approx((0.3 - 0.2) / OVERSHOOT_S)  # 90°
    assert v[4] == pytest.approx(min(2.0, (2.0 - 0.2) / OVERSHOOT_S))  # the stop at the end counts as 180°
    assert v[0] == v[1]
    # no margin left: the floor speed
    assert leg_speeds(pts, clear * 0.1, robot_radius_m=0.2, cruise_m_s=2.0)[2] == 0.1


def test_bad_arguments() -> None:
    pts = np.zeros((3, 2))
    with pytest.raises(ValueError, match="one value per waypoint"):
        leg_speeds(pts, np.ones(2), robot_radius_m=0.1, cruise_m_s=1.0)
    with pytest.raises(ValueError):
        leg_speeds(pts, np.ones(3), robot_radius_m=-1, cruise_m_s=1.0)
    with pytest.raises(ValueError):
        leg_speeds(pts, np.ones(3), robot_radius_m=0.1, cruise_m_s=1.0, min_speed_m_s=2.0)


def test_mission_changes_speed_only_where_it_changes() -> None:
    wps = [(-35.0, 149.0 + i * 1e-5) for i in range(5)]
    items = path_mission(wps, home_geo=(-35.0, 149.0, 10.0), alt_rel_m=2.0, speed_m_s=2.0,
                         leg_speeds_m_s=[1.0, 1.0, 0.5, 0.5, 2.0], end="none")  # fmt: skip
    kinds = [(it.command, it.param2) for it in items[2:]]
    assert kinds == [
        (MAV_CMD_DO_CHANGE_SPEED, 1.0), (MAV_CMD_NAV_WAYPOINT, 0.0), (MAV_CMD_NAV_WAYPOINT, 0.0),
        (MAV_CMD_DO_CHANGE_SPEED, 0.5), (MAV_CMD_NAV_WAYPOINT, 0.0), (MAV_CMD_NAV_WAYPOINT, 0.0),
        (MAV_CMD_DO_CHANGE_SPEED, 2.0), (MAV_CMD_NAV_WAYPOINT, 0.0),
    ]  # fmt: skip
    assert [it.seq for it in items] == list(range(len(items)))
    with pytest.raises(ValueError, match="one speed per waypoint"):
        path_mission(wps, home_geo=(-35.0, 149.0, 10.0), alt_rel_m=2.0, speed_m_s=2.0, leg_speeds_m_s=[1.0])


def test_a_flown_corner_stays_inside_its_margin() -> None:
    """vehicle_sim over MAVLink: a 90° corner flown at the speed leg_speeds picks for a 0.2 m margin deviates
    by at most that margin (and flown at 1 m/s, by more: the limit is what keeps it inside)."""
    from benchmarks.study_tracking import fly_corner

    margin_m = 0.2
    pts = np.array([[0.0, 0.0], [0.0, 12.0], [12.0, 12.0]])
    v = leg_speeds(pts, np.array([5.0, margin_m, 5.0]), robot_radius_m=0.0, cruise_m_s=1.0)[1]
    assert v < 1.0
    assert fly_corner(v, 90.0, 0.1, speedup=20.0) <= margin_m
    assert fly_corner(1.0, 90.0, 0.1, speedup=20.0) > margin_m


def test_leg_clearance_caps_the_margin_and_a_short_leg_is_entered_slowly() -> None:
    from companion.daemon.tracking import BRAKE_M_S2

    pts = np.array([[0.0, 0.0], [0.0, 10.0], [0.3, 10.0], [0.3, 20.0]])  # a 0.3 m leg between two corners
    clear = np.full(4, 2.0)
    free = leg_speeds(pts, clear, robot_radius_m=0.2, cruise_m_s=2.0)
    legs = np.array([2.0, 0.4, 2.0])  # the short leg runs 0.4 m from a wall
    capped = leg_speeds(pts, clear, robot_radius_m=0.2, cruise_m_s=2.0, leg_clearance_m=legs)
    assert capped[2] == pytest.approx((0.4 - 0.2) / OVERSHOOT_S)  # both its ends take the leg's clearance
    assert capped[1] <= math.sqrt(capped[2] ** 2 + 2 * BRAKE_M_S2 * 0.3) + 1e-12  # braked into the short leg
    assert capped[1] < free[1] and free[3] == capped[3]
    with pytest.raises(ValueError, match="one value per leg"):
        leg_speeds(pts, clear, robot_radius_m=0.2, cruise_m_s=2.0, leg_clearance_m=legs[:2])
