"""Autopilot behaviour flown in-process on the full vehicle model (no sockets): modes, missions, failsafe."""

from __future__ import annotations

import math
from collections.abc import Callable

import pymap3d
import pytest

from vehicle_sim.autopilot import CmdResult, ItemReached, LandedState, Mode
from vehicle_sim.geo import DEFAULT_HOME
from vehicle_sim.mission import Mission, MissionItem
from vehicle_sim.mission_exec import MissionState
from vehicle_sim.params import load_vehicle_params, with_param
from vehicle_sim.vehicle import AUTOPILOT_DT_S, Vehicle

HOME = DEFAULT_HOME
P = load_vehicle_params()


def item(
    seq: int,
    north_m: float,
    east_m: float,
    alt_m: float,
    *,
    command: int = 16,
    frame: int = 6,
    hold_s: float = 0.0,
    radius_m: float = 1.0,
    param2: float | None = None,
) -> MissionItem:
    lat, lon, _ = pymap3d.ned2geodetic(north_m, east_m, 0.0, HOME.lat_deg, HOME.lon_deg, HOME.alt_m)
    if frame in (0, 5):
        alt_m += HOME.alt_m
    return MissionItem(
        seq,
        frame,
        command,
        0,
        1,
        hold_s,
        radius_m if param2 is None else param2,
        0.0,
        math.nan,
        float(lat),
        float(lon),
        alt_m,
    )


def speed_item(seq: int, speed_m_s: float) -> MissionItem:
    return MissionItem(seq, 2, 178, 0, 1, 1.0, speed_m_s, -1.0, 0.0, 0.0, 0.0, math.nan)


class Flight:
    def __init__(self, params=P) -> None:
        self.v = Vehicle(params, HOME)
        self.ap = self.v.autopilot
        self.reached: list[tuple[int, float, tuple[float, float, float]]] = []
        self.max_speed_after: dict[float, float] = {}
        self.wall_s = 0.0
        self.speeds: list[tuple[float, float]] = []

    def run(self, until: Callable[[], bool], max_s: float, *, wall_rate: float = 1.0) -> bool:
        for _ in range(int(max_s / AUTOPILOT_DT_S)):
            self.v.advance_frame(self.wall_s)
            self.wall_s += AUTOPILOT_DT_S * wall_rate
            for ev in self.ap.events:
                if isinstance(ev, ItemReached):
                    self.reached.append((ev.seq, self.v.t_s, self.v.body.pos_ned_m))
            self.ap.events.clear()
            self.speeds.append((self.v.t_s, math.hypot(*self.v.body.vel_ned_m_s[:2])))
            if until():
                return True
        return False

    @property
    def pos(self) -> tuple[float, float, float]:
        return self.v.body.pos_ned_m


def test_guided_takeoff_and_hover() -> None:
    f = Flight()
    assert f.ap.takeoff(10.0) == CmdResult.DENIED  # disarmed, LOITER
    assert f.ap.set_mode(Mode.GUIDED) == CmdResult.ACCEPTED
    assert f.ap.arm() == CmdResult.ACCEPTED
    assert f.ap.takeoff(10.0) == CmdResult.ACCEPTED
    assert f.run(lambda: f.pos[2] < -1.0, 15.0)
    assert f.ap.landed_state == LandedState.TAKEOFF
    assert f.run(lambda: f.pos[2] < -9.7, 15.0)
    f.run(lambda: False, 5.0)
    assert f.ap.landed_state == LandedState.IN_AIR
    assert f.pos == pytest.approx((0.0, 0.0, -10.0), abs=0.05)
    assert f.ap.disarm() == CmdResult.DENIED  # flying
    assert f.ap.goto((5.0, 5.0, -10.0)) == CmdResult.ACCEPTED
    assert f.run(lambda: math.dist(f.pos, (5.0, 5.0, -10.0)) < 0.1, 15.0)


def test_arming_checks() -> None:
    f = Flight()
    assert f.ap.set_mode(Mode.RTL) == CmdResult.DENIED  # on the ground
    assert f.ap.set_mode(Mode.AUTO) == CmdResult.DENIED  # no mission
    assert f.ap.mission_start() == CmdResult.DENIED
    f.ap.set_mode(Mode.LAND)
    assert f.ap.arm() == CmdResult.DENIED
    assert f.ap.arm(force=True) == CmdResult.ACCEPTED
    assert f.ap.disarm() == CmdResult.ACCEPTED
    f.ap.set_mode(Mode.LOITER)
    assert f.ap.arm() == CmdResult.ACCEPTED


def test_auto_disarm_when_idle_on_the_ground() -> None:
    f = Flight()
    f.ap.arm()
    assert f.run(lambda: not f.ap.armed, P.autopilot.disarm_delay_s + 1.0)
    assert f.v.t_s == pytest.approx(P.autopilot.disarm_delay_s, abs=0.05)


def _start(f: Flight, items: list[MissionItem]) -> None:
    f.ap.set_mission(Mission(tuple(items)))
    assert f.ap.arm() == CmdResult.ACCEPTED
    assert f.ap.set_mode(Mode.AUTO) == CmdResult.ACCEPTED
    assert f.ap.mission_start() == CmdResult.ACCEPTED


def test_qgc_style_mission_with_home_at_seq_0_flies_every_real_item() -> None:
    f = Flight()
    items = [
        item(0, 0, 0, 0, frame=0),
        item(1, 0, 0, 8, command=22),
        item(2, 15, 0, 8),
        item(3, 15, 10, 8),
        item(4, 15, 10, 0, command=21),
    ]
    _start(f, items)
    assert f.ap.runner.current_seq == 1
    assert f.run(lambda: f.ap.runner.state == MissionState.COMPLETE, 80.0)
    assert [r[0] for r in f.reached] == [1, 2, 3, 4]
    assert math.dist(f.reached[1][2], (15, 0, -8)) <= 1.0 and math.dist(f.reached[2][2], (15, 10, -8)) <= 1.0
    assert not f.ap.armed and f.v.body.on_ground  # landed at the NAV_LAND point
    assert math.hypot(f.pos[0] - 15, f.pos[1] - 10) < 0.5


def test_mavsdk_style_mission_climbs_first_and_holds_at_the_end() -> None:
    f = Flight()
    items = [item(0, 10, 0, 10), speed_item(1, 2.0), item(2, 10, 10, 10), item(3, 0, 10, 10)]
    _start(f, items)
    assert f.ap.runner.current_seq == 0
    assert f.run(lambda: f.ap.runner.state == MissionState.COMPLETE, 90.0)
    assert [r[0] for r in f.reached] == [0, 1, 2, 3]
    t_speed = f.reached[1][1]
    first_leg = max(s for t, s in f.speeds if t < t_speed)
    top = max(s for t, s in f.speeds if t > t_speed)
    # Measured: 4.9 m/s on the first leg (WPNAV_SPEED 5), 2.52 m/s peak after DO_CHANGE_SPEED 2 m/s: the
    # cascade lags the accelerating target and overshoots its speed by ~25 % before settling at 1.96 m/s.
    assert first_leg > 4.5
    assert top < 2.7
    f.run(lambda: False, 10.0)
    assert f.ap.armed and f.ap.mode == Mode.AUTO  # MIS_END_ACT 0: hold
    assert math.dist(f.pos, (0, 10, -10)) < 1.0


def test_hold_time_and_end_action_land() -> None:
    f = Flight(with_param(P, "MIS_END_ACT", 1.0))
    _start(f, [item(0, 0, 0, 5, command=22), item(1, 5, 0, 5, hold_s=3.0), item(2, 5, 5, 5)])
    assert f.run(lambda: len(f.reached) == 3, 60.0)
    t1, t2 = f.reached[1][1], f.reached[2][1]
    assert t2 - t1 > 3.0 + 2.0  # the 3 s hold plus the 5 m leg
    assert f.run(lambda: not f.ap.armed, 40.0)
    assert f.ap.mode == Mode.LAND and f.v.body.on_ground
    assert math.hypot(f.pos[0] - 5, f.pos[1] - 5) < 1.0


def test_rtl_climbs_returns_and_lands() -> None:
    f = Flight()
    f.ap.set_mode(Mode.GUIDED)
    f.ap.arm()
    f.ap.takeoff(5.0)
    f.run(lambda: f.pos[2] < -4.8, 10.0)
    f.ap.goto((20.0, -10.0, -5.0))
    f.run(lambda: math.dist(f.pos, (20.0, -10.0, -5.0)) < 0.3, 20.0)
    assert f.ap.set_mode(Mode.RTL) == CmdResult.ACCEPTED
    top = [0.0]

    def done() -> bool:
        top[0] = max(top[0], -f.pos[2])
        return not f.ap.armed

    assert f.run(done, 90.0)
    assert top[0] == pytest.approx(P.autopilot.rtl_alt_m, abs=0.6)  # measured 15.47 m: the climb overshoots
    assert math.hypot(f.pos[0], f.pos[1]) < 0.5 and f.v.body.on_ground


def test_gcs_failsafe_holds_then_returns_to_launch() -> None:
    f = Flight()
    f.ap.gcs_seen(0.0)
    f.ap.set_mode(Mode.GUIDED)
    f.ap.arm()
    f.ap.takeoff(5.0)
    f.ap.gcs_seen(0.0)
    # the link goes silent: wall time runs on, nothing is heard
    assert f.run(lambda: f.ap.mode == Mode.LOITER, P.autopilot.gcs_timeout_s + 1.0)
    assert f.wall_s == pytest.approx(P.autopilot.gcs_timeout_s, abs=0.05)
    assert f.ap.failsafe_active
    t_hold = f.v.t_s
    assert f.run(lambda: f.ap.mode == Mode.RTL, P.autopilot.failsafe_hold_s + 1.0)
    assert f.v.t_s - t_hold == pytest.approx(P.autopilot.failsafe_hold_s, abs=0.05)
    assert f.run(lambda: not f.ap.armed, 60.0)


def test_failsafe_needs_a_link_first_and_respects_zero() -> None:
    f = Flight(with_param(P, "FS_GCS_TIMEOUT", 0.0))
    f.ap.gcs_seen(0.0)
    f.ap.set_mode(Mode.GUIDED)
    f.ap.arm()
    f.ap.takeoff(3.0)
    f.run(lambda: False, 10.0)
    assert f.ap.mode == Mode.GUIDED
    g = Flight()  # never heard a ground station: no failsafe either
    g.ap.set_mode(Mode.GUIDED)
    g.ap.arm()
    g.ap.takeoff(3.0)
    g.run(lambda: False, 10.0)
    assert g.ap.mode == Mode.GUIDED


def test_set_current_and_pause_resume() -> None:
    f = Flight()
    _start(f, [item(0, 0, 0, 5, command=22), item(1, 30, 0, 5), item(2, 0, 0, 5)])
    assert not f.ap.set_current(7)
    f.run(lambda: f.ap.runner.current_seq == 1, 20.0)
    f.run(lambda: False, 3.0)
    f.ap.set_mode(Mode.LOITER)
    assert f.ap.runner.state == MissionState.PAUSED
    f.ap.set_mode(Mode.AUTO)
    assert f.ap.runner.state == MissionState.ACTIVE
    assert f.ap.set_current(2)
    assert f.run(lambda: f.ap.runner.state == MissionState.COMPLETE, 40.0)
    assert 1 not in [r[0] for r in f.reached]
