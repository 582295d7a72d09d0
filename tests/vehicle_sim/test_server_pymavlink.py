"""The simulator as a separate process, flown by a pymavlink ground station over real UDP/TCP on loopback."""

from __future__ import annotations

import math
import socket
import time

import pytest
from pymavlink import mavutil

from tests.vehicle_sim.support import Gcs, download, free_port, ned_item, upload

M = mavutil.mavlink
SPEEDUP = "4"


@pytest.fixture
def sim_gcs(start_sim, gcs_factory) -> Gcs:
    port = free_port()
    start_sim("--mavlink", f"udpin:127.0.0.1:{port}", "--speedup", SPEEDUP)
    gcs = gcs_factory(f"udpout:127.0.0.1:{port}")
    gcs.wait_heartbeat()
    return gcs


def test_heartbeat_sys_status_and_every_stream(sim_gcs: Gcs) -> None:
    hb = sim_gcs.wait_heartbeat()
    assert hb.type == M.MAV_TYPE_QUADROTOR and hb.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert (
        hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    )
    assert hb.custom_mode == 5  # boots in LOITER
    st = sim_gcs.wait("SYS_STATUS")
    need = (
        M.MAV_SYS_STATUS_SENSOR_3D_GYRO
        | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | M.MAV_SYS_STATUS_SENSOR_3D_MAG
        | M.MAV_SYS_STATUS_SENSOR_GPS
        | M.MAV_SYS_STATUS_PREARM_CHECK
    )
    assert st.onboard_control_sensors_present & need == need
    assert st.onboard_control_sensors_health & need == need
    wanted = {
        "HEARTBEAT",
        "SYS_STATUS",
        "GPS_RAW_INT",
        "GLOBAL_POSITION_INT",
        "LOCAL_POSITION_NED",
        "ATTITUDE",
        "VFR_HUD",
        "EXTENDED_SYS_STATE",
        "HOME_POSITION",
        "BATTERY_STATUS",
        "MISSION_CURRENT",
    }
    seen: set[str] = set()
    deadline = time.monotonic() + 5.0
    while seen != wanted and time.monotonic() < deadline:
        m = sim_gcs.wait(list(wanted), timeout_s=1.0)
        if m is not None:
            seen.add(m.get_type())
    assert seen == wanted
    gp = sim_gcs.wait("GLOBAL_POSITION_INT")
    assert (gp.lat, gp.lon, gp.relative_alt) == (-353632610, 1491652300, 0)
    assert sim_gcs.wait("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_ON_GROUND


def _count(gcs: Gcs, mtype: str, seconds: float) -> int:
    n = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if gcs.wait(mtype, timeout_s=end - time.monotonic()) is not None:
            n += 1
    return n


def test_stream_rates_follow_set_message_interval_and_request_data_stream(sim_gcs: Gcs) -> None:
    # 20 Hz of simulated time
    assert sim_gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 50_000) == 0
    _count(sim_gcs, "ATTITUDE", 0.3)  # drain what was queued before
    n = _count(sim_gcs, "ATTITUDE", 1.0)
    assert 65 <= n <= 95  # 20 Hz × speedup 4 = 80 per wall second; measured 80, 80
    assert sim_gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1) == 0
    _count(sim_gcs, "ATTITUDE", 0.3)
    assert _count(sim_gcs, "ATTITUDE", 0.6) == 0
    sim_gcs.send(lambda: sim_gcs.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_EXTRA1, 2, 1))
    _count(sim_gcs, "ATTITUDE", 0.3)
    n = _count(sim_gcs, "ATTITUDE", 1.0)
    assert 6 <= n <= 10  # 2 Hz × 4 = 8
    assert sim_gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 100_000) == M.MAV_RESULT_DENIED


def test_request_message_commands_and_set_mode(sim_gcs: Gcs) -> None:
    assert sim_gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
    av = sim_gcs.wait("AUTOPILOT_VERSION")
    assert av is not None and av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert sim_gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION) == 0
    hp = sim_gcs.wait("HOME_POSITION")
    assert (hp.latitude, hp.longitude, hp.altitude) == (-353632610, 1491652300, 584000)
    assert sim_gcs.command(M.MAV_CMD_REQUEST_MESSAGE, 12345) == M.MAV_RESULT_UNSUPPORTED
    assert sim_gcs.command(31337) == M.MAV_RESULT_UNSUPPORTED
    assert sim_gcs.command(M.MAV_CMD_REQUEST_MESSAGE, math.nan) == M.MAV_RESULT_DENIED
    assert sim_gcs.set_mode(99) == M.MAV_RESULT_DENIED
    assert sim_gcs.set_mode(4) == 0
    assert sim_gcs.wait_heartbeat().custom_mode == 4
    sim_gcs.send(lambda: sim_gcs.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5))
    ack = sim_gcs.wait("COMMAND_ACK", cond=lambda m: m.command == M.MAVLINK_MSG_ID_SET_MODE)
    assert ack is not None and ack.result == 0
    assert sim_gcs.wait("HEARTBEAT", cond=lambda m: m.custom_mode == 5) is not None
    # COMMAND_INT works like COMMAND_LONG; the ACK comes from (1, 1) to the sender's ids
    sim_gcs.send(
        lambda: sim_gcs.mav.command_int_send(
            1, 1, 0, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 1, 0, 0, 0, 0, 0, 0
        )
    )
    ack = sim_gcs.wait("COMMAND_ACK", cond=lambda m: m.command == M.MAV_CMD_COMPONENT_ARM_DISARM)
    assert ack.result == 0 and (ack.get_srcSystem(), ack.get_srcComponent()) == (1, 1)
    assert (ack.target_system, ack.target_component) == (255, 190)
    assert sim_gcs.wait("HEARTBEAT", cond=lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED) is not None


def _rel_alt_m(gcs: Gcs) -> float:
    return gcs.wait("GLOBAL_POSITION_INT").relative_alt / 1000.0


def test_guided_takeoff_and_land(sim_gcs: Gcs) -> None:
    assert sim_gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10) == M.MAV_RESULT_DENIED  # disarmed
    assert sim_gcs.set_mode(4) == 0
    assert sim_gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    assert sim_gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 8) == 0
    assert (
        sim_gcs.wait("GLOBAL_POSITION_INT", timeout_s=8.0, cond=lambda m: m.relative_alt > 7800) is not None
    )
    states = {sim_gcs.wait("EXTENDED_SYS_STATE").landed_state}
    states.add(sim_gcs.wait("EXTENDED_SYS_STATE", cond=lambda m: m.landed_state == 2).landed_state)
    assert states <= {M.MAV_LANDED_STATE_TAKEOFF, M.MAV_LANDED_STATE_IN_AIR}
    assert sim_gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_DENIED  # in flight
    assert sim_gcs.command(M.MAV_CMD_NAV_LAND) == 0
    hb = sim_gcs.wait(
        "HEARTBEAT", timeout_s=12.0, cond=lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    )
    assert hb is not None and hb.custom_mode == 9
    assert abs(_rel_alt_m(sim_gcs)) < 0.05


def test_mission_upload_download_set_current_and_clear(sim_gcs: Gcs) -> None:
    items = [
        ned_item(0, 0, 0, 0, frame=0),
        ned_item(1, 0, 0, 10, command=22),
        ned_item(2, 20, 0, 10),
        ned_item(3, 20, 20, 10),
    ]
    assert upload(sim_gcs, items) == M.MAV_MISSION_ACCEPTED
    got = download(sim_gcs)
    assert [(i.seq, i.frame, i.command, i.x, i.y, i.z) for i in got] == [
        (i.seq, i.frame, i.command, i.x, i.y, i.z) for i in items
    ]
    # a legacy MISSION_REQUEST is answered with MISSION_ITEM_INT
    sim_gcs.send(lambda: sim_gcs.mav.mission_request_send(1, 1, 2, 0))
    it = sim_gcs.wait("MISSION_ITEM_INT", cond=lambda m: m.seq == 2)
    assert it is not None and it.x == items[2].x
    mc = sim_gcs.wait("MISSION_CURRENT")
    assert (mc.seq, mc.total, mc.mission_state) == (1, 3, 2)  # home excluded from the total; not started
    sim_gcs.send(lambda: sim_gcs.mav.mission_set_current_send(1, 1, 3))
    assert sim_gcs.wait("MISSION_CURRENT", cond=lambda m: m.seq == 3) is not None
    sim_gcs.send(lambda: sim_gcs.mav.mission_clear_all_send(1, 1, 0))
    ack = sim_gcs.wait("MISSION_ACK")
    assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED
    assert download(sim_gcs) == []
    assert sim_gcs.wait("MISSION_CURRENT").mission_state == 1  # no mission


def test_bad_missions_are_refused_and_the_previous_kept(sim_gcs: Gcs) -> None:
    good = [ned_item(0, 0, 0, 5, command=22), ned_item(1, 5, 0, 5)]
    assert upload(sim_gcs, good) == M.MAV_MISSION_ACCEPTED
    nan_item = ned_item(1, 0, 0, 5)
    nan_item.z = math.nan
    assert upload(sim_gcs, [good[0], nan_item]) == M.MAV_MISSION_INVALID_PARAM7
    local = ned_item(1, 0, 0, 5, frame=M.MAV_FRAME_LOCAL_NED)
    assert upload(sim_gcs, [good[0], local]) == M.MAV_MISSION_UNSUPPORTED_FRAME
    assert upload(sim_gcs, [ned_item(0, 0, 0, 5, command=250)]) == M.MAV_MISSION_UNSUPPORTED
    sim_gcs.send(lambda: sim_gcs.mav.mission_count_send(1, 1, 60000, 0))
    assert sim_gcs.wait("MISSION_ACK").type == M.MAV_MISSION_NO_SPACE
    # out of order and duplicate items: the expected one is asked for again
    sim_gcs.send(lambda: sim_gcs.mav.mission_count_send(1, 1, 2, 0))
    assert sim_gcs.wait("MISSION_REQUEST_INT").seq == 0
    sim_gcs.send(lambda: sim_gcs.mav.send(ned_item(1, 5, 5, 5)))
    assert sim_gcs.wait("MISSION_REQUEST_INT").seq == 0
    # silence: the request is retransmitted after ~1.5 s
    t0 = time.monotonic()
    assert sim_gcs.wait("MISSION_REQUEST_INT", timeout_s=3.0).seq == 0
    assert 1.2 < time.monotonic() - t0 < 2.5
    sim_gcs.send(lambda: sim_gcs.mav.mission_ack_send(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, 0))  # give up
    got = download(sim_gcs)
    assert [(i.command, i.x, i.y) for i in got] == [(i.command, i.x, i.y) for i in good]


def test_parameters_list_read_set(sim_gcs: Gcs) -> None:
    sim_gcs.send(lambda: sim_gcs.mav.param_request_list_send(1, 1))
    values = {}
    while True:
        pv = sim_gcs.wait("PARAM_VALUE", timeout_s=2.0)
        if pv is None:
            break
        values[pv.param_id] = pv.param_value
        if len(values) == pv.param_count:
            break
    assert values["KP_BANK"] == 13.5 and values["KP_P"] == 55.0 and values["LIM_TILT"] == pytest.approx(0.7)
    assert len(values) == 26
    sim_gcs.send(lambda: sim_gcs.mav.param_request_read_send(1, 1, b"KP_POS_Z", -1))
    assert sim_gcs.wait("PARAM_VALUE").param_value == 2.5
    sim_gcs.send(lambda: sim_gcs.mav.param_request_read_send(1, 1, b"", 0))
    assert sim_gcs.wait("PARAM_VALUE").param_id == "KP_POS_XY"
    sim_gcs.send(lambda: sim_gcs.mav.param_set_send(1, 1, b"KP_BANK", 12.0, M.MAV_PARAM_TYPE_REAL32))
    assert sim_gcs.wait("PARAM_VALUE", cond=lambda m: m.param_id == "KP_BANK").param_value == 12.0
    sim_gcs.send(lambda: sim_gcs.mav.param_set_send(1, 1, b"KP_BANK", -3.0, M.MAV_PARAM_TYPE_REAL32))
    assert sim_gcs.wait("PARAM_VALUE", cond=lambda m: m.param_id == "KP_BANK").param_value == 12.0  # refused


def test_a_speed_limit_set_in_flight_applies_at_once(sim_gcs: Gcs) -> None:
    sim_gcs.set_mode(4)
    sim_gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    sim_gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5)
    assert (
        sim_gcs.wait("GLOBAL_POSITION_INT", timeout_s=8.0, cond=lambda m: m.relative_alt > 4800) is not None
    )
    sim_gcs.send(lambda: sim_gcs.mav.param_set_send(1, 1, b"LIM_SPEED_XY", 1.0, M.MAV_PARAM_TYPE_REAL32))
    assert sim_gcs.wait("PARAM_VALUE", cond=lambda m: m.param_id == "LIM_SPEED_XY").param_value == 1.0
    sim_gcs.send(
        lambda: sim_gcs.mav.set_position_target_local_ned_send(
            0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000, 40.0, 0.0, -5.0, 0, 0, 0, 0, 0, 0, 0, 0
        )
    )
    speeds = []
    end = time.monotonic() + 3.0
    while time.monotonic() < end:
        m = sim_gcs.wait("VFR_HUD", timeout_s=1.0)
        if m is not None:
            speeds.append(m.groundspeed)
    assert max(speeds) > 0.8  # it does fly
    assert max(speeds) < 1.15  # measured 1.00 m/s under LIM_SPEED_XY = 1 (5 m/s before)


def test_gcs_failsafe_over_the_wire(sim_gcs: Gcs) -> None:
    sim_gcs.send(lambda: sim_gcs.mav.param_set_send(1, 1, b"FS_GCS_TIMEOUT", 1.0, M.MAV_PARAM_TYPE_REAL32))
    assert sim_gcs.wait("PARAM_VALUE", cond=lambda m: m.param_id == "FS_GCS_TIMEOUT") is not None
    sim_gcs.set_mode(4)
    sim_gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    sim_gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5)
    assert (
        sim_gcs.wait("GLOBAL_POSITION_INT", timeout_s=8.0, cond=lambda m: m.relative_alt > 3000) is not None
    )
    sim_gcs.stop_heartbeat()  # the ground goes silent (we only listen)
    t0 = time.monotonic()
    hold = sim_gcs.wait("HEARTBEAT", timeout_s=4.0, cond=lambda m: m.custom_mode == 5)
    assert hold is not None and hold.system_status == M.MAV_STATE_CRITICAL
    # FS_GCS_TIMEOUT is 1 s of wall clock since the last packet, sent at most 0.5 s before t0
    assert 0.45 < time.monotonic() - t0 < 2.0
    assert sim_gcs.wait("HEARTBEAT", timeout_s=4.0, cond=lambda m: m.custom_mode == 6) is not None  # then RTL


def test_three_links_at_once(start_sim, gcs_factory) -> None:
    p_out, p_in, p_tcp = free_port(), free_port(), free_port(socket.SOCK_STREAM)
    start_sim(
        "--mavlink",
        f"udpout:127.0.0.1:{p_out}",
        "--mavlink",
        f"udpin:127.0.0.1:{p_in}",
        "--mavlink",
        f"tcpin:127.0.0.1:{p_tcp}",
        "--speedup",
        SPEEDUP,
        "--system-id",
        "7",
    )
    a = gcs_factory(f"udpin:127.0.0.1:{p_out}")
    b = gcs_factory(f"udpout:127.0.0.1:{p_in}")
    deadline = time.monotonic() + 10.0
    while True:  # the TCP server may not be listening yet
        try:
            c = gcs_factory(f"tcp:127.0.0.1:{p_tcp}")
            break
        except OSError:
            assert time.monotonic() < deadline
            time.sleep(0.2)
    for g in (a, b, c):
        hb = g.wait("HEARTBEAT", timeout_s=10.0)
        assert hb is not None and hb.get_srcSystem() == 7
    c.send(
        lambda: c.mav.command_long_send(
            7, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
        )
    )
    assert c.wait("AUTOPILOT_VERSION") is not None
    # commands for another system id are not ours
    a.send(lambda: a.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    assert a.wait("COMMAND_ACK", timeout_s=1.0) is None


def _near(gcs: Gcs, n: float, e: float, d: float, timeout_s: float = 8.0) -> bool:
    close = gcs.wait(
        "LOCAL_POSITION_NED", timeout_s=timeout_s, cond=lambda m: math.dist((m.x, m.y, m.z), (n, e, d)) < 0.5
    )
    return close is not None


def test_guided_fly_to_by_mission_item_and_reposition(sim_gcs: Gcs) -> None:
    sim_gcs.set_mode(4)
    sim_gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    sim_gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5)
    assert _near(sim_gcs, 0, 0, -5)
    # MAVProxy's `guided`: a MISSION_ITEM_INT with current = 2, outside any upload
    item = ned_item(0, 10, 0, 5)
    item.current = 2
    sim_gcs.send(lambda: sim_gcs.mav.send(item))
    assert sim_gcs.wait("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    assert _near(sim_gcs, 10, 0, -5)
    # MAVSDK's goto_location for ArduPilot: DO_REPOSITION as COMMAND_INT, altitude above mean sea level
    target = ned_item(0, 10, 10, 0)
    sim_gcs.send(
        lambda: sim_gcs.mav.command_int_send(
            1,
            1,
            M.MAV_FRAME_GLOBAL_INT,
            M.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1,
            1,
            0,
            math.nan,
            target.x,
            target.y,
            584.0 + 8.0,
        )
    )
    ack = sim_gcs.wait("COMMAND_ACK", cond=lambda m: m.command == M.MAV_CMD_DO_REPOSITION)
    assert ack.result == 0
    assert _near(sim_gcs, 10, 10, -8)
    sim_gcs.send(
        lambda: sim_gcs.mav.command_int_send(
            1,
            1,
            M.MAV_FRAME_GLOBAL_TERRAIN_ALT,
            M.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1,
            1,
            0,
            0,
            target.x,
            target.y,
            5.0,
        )
    )
    ack = sim_gcs.wait("COMMAND_ACK", cond=lambda m: m.command == M.MAV_CMD_DO_REPOSITION)
    assert ack.result == M.MAV_RESULT_UNSUPPORTED
    assert sim_gcs.wait_heartbeat().custom_mode == 4


def test_protocol_requests_are_answered_between_frames(start_sim, gcs_factory) -> None:
    # Regression: the inbox was drained once per 20 ms autopilot frame, so an upload took 20 ms per item
    # (50 items: 1 s). Now the simulation thread answers as messages arrive: ~0.2 ms per item measured.
    port = free_port()
    start_sim("--mavlink", f"udpin:127.0.0.1:{port}", "--speedup", "1")
    gcs = gcs_factory(f"udpout:127.0.0.1:{port}")
    gcs.wait_heartbeat()
    items = [ned_item(i, 2.0 * i, 0.0, 10.0) for i in range(50)]
    t0 = time.monotonic()
    assert upload(gcs, items) == M.MAV_MISSION_ACCEPTED
    upload_s = time.monotonic() - t0
    assert upload_s < 0.5, f"50-item upload took {upload_s:.3f} s (one frame per item would be 1 s)"
    t0 = time.monotonic()
    for _ in range(20):  # 20 round trips: each would wait for a frame (10 ms on average) if drained per frame
        assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
    assert time.monotonic() - t0 < 0.2
    assert len(download(gcs)) == 50
