"""The telemetry streams on the wire: :func:`encode_stream` builds each streamed message from a
:class:`Snapshot`; :data:`STREAM_IDS` and :data:`DATA_STREAM_GROUPS` say which messages stream."""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["Snapshot", "encode_stream", "STREAM_IDS", "DATA_STREAM_GROUPS"]

M = mavlink

# Message ids streamed, with the [telemetry] rate key that sets their default rate.
STREAM_IDS: dict[int, str] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: "heartbeat_hz",
    M.MAVLINK_MSG_ID_SYS_STATUS: "sys_status_hz",
    M.MAVLINK_MSG_ID_GPS_RAW_INT: "gps_raw_int_hz",
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: "global_position_int_hz",
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: "local_position_ned_hz",
    M.MAVLINK_MSG_ID_ATTITUDE: "attitude_hz",
    M.MAVLINK_MSG_ID_VFR_HUD: "vfr_hud_hz",
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: "extended_sys_state_hz",
    M.MAVLINK_MSG_ID_HOME_POSITION: "home_position_hz",
    M.MAVLINK_MSG_ID_BATTERY_STATUS: "battery_status_hz",
    M.MAVLINK_MSG_ID_MISSION_CURRENT: "mission_current_hz",
}

# REQUEST_DATA_STREAM groups (ArduPilot's grouping) → message ids.
DATA_STREAM_GROUPS: dict[int, tuple[int, ...]] = {
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (
        M.MAVLINK_MSG_ID_SYS_STATUS,
        M.MAVLINK_MSG_ID_GPS_RAW_INT,
        M.MAVLINK_MSG_ID_MISSION_CURRENT,
    ),
    M.MAV_DATA_STREAM_POSITION: (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    M.MAV_DATA_STREAM_EXTRA1: (M.MAVLINK_MSG_ID_ATTITUDE,),
    M.MAV_DATA_STREAM_EXTRA2: (M.MAVLINK_MSG_ID_VFR_HUD,),
    M.MAV_DATA_STREAM_EXTRA3: (
        M.MAVLINK_MSG_ID_BATTERY_STATUS,
        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
        M.MAVLINK_MSG_ID_HOME_POSITION,
    ),
}
DATA_STREAM_GROUPS[M.MAV_DATA_STREAM_ALL] = tuple(i for ids in DATA_STREAM_GROUPS.values() for i in ids)

_SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
)


@dataclass(frozen=True)
class Snapshot:
    """Everything the telemetry streams report, taken once per telemetry tick. SI units, NED."""

    time_boot_ms: int
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates_rad_s: tuple[float, float, float]
    throttle_pct: int
    armed: bool
    custom_mode: int
    guided_like: bool
    failsafe: bool
    landed_state: int
    voltage_v: float
    current_a: float
    consumed_mah: float
    remaining_pct: int
    home_lat_deg: float
    home_lon_deg: float
    home_alt_m: float
    mission_seq: int
    mission_total: int
    mission_state: int
    mission_mode: int
    armable: bool
    comm_errors: int
    unsigned_rejected: int
    badsig_rejected: int


def _clamp_i(v: float, lo: int, hi: int) -> int:
    return max(lo, min(hi, int(round(v))))


def encode_stream(msg_id: int, s: Snapshot) -> mavlink.MAVLink_message:
    """The streamed message ``msg_id`` (one of :data:`STREAM_IDS`) for snapshot ``s``."""
    lat = int(round(s.lat_deg * 1e7))
    lon = int(round(s.lon_deg * 1e7))
    vn, ve, vd = s.vel_ned_m_s
    hdg_deg = math.degrees(s.yaw_rad) % 360.0
    if msg_id == M.MAVLINK_MSG_ID_HEARTBEAT:
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        if s.guided_like:
            base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
        if s.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        status = (
            M.MAV_STATE_CRITICAL if s.failsafe else M.MAV_STATE_ACTIVE if s.armed else M.MAV_STATE_STANDBY
        )
        return M.MAVLink_heartbeat_message(
            M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base, s.custom_mode, status, 3
        )
    if msg_id == M.MAVLINK_MSG_ID_SYS_STATUS:
        # GEOFENCE healthy but not present, as ArduPilot reports "no fence breached" (MAVProxy reads it).
        health = _SENSORS | M.MAV_SYS_STATUS_GEOFENCE | (M.MAV_SYS_STATUS_PREARM_CHECK if s.armable else 0)
        return M.MAVLink_sys_status_message(
            _SENSORS | M.MAV_SYS_STATUS_PREARM_CHECK,
            _SENSORS | M.MAV_SYS_STATUS_PREARM_CHECK,
            health,
            100,
            _clamp_i(s.voltage_v * 1000.0, 0, 65535),
            _clamp_i(s.current_a * 100.0, -1, 32767),
            s.remaining_pct,
            0,
            min(s.comm_errors, 65535),
            min(s.unsigned_rejected, 65535),
            min(s.badsig_rejected, 65535),
            0,
            0,
        )
    if msg_id == M.MAVLINK_MSG_ID_GPS_RAW_INT:
        gs = math.hypot(vn, ve)
        cog = _clamp_i((math.degrees(math.atan2(ve, vn)) % 360.0) * 100.0, 0, 35999) if gs > 0.2 else 65535
        return M.MAVLink_gps_raw_int_message(
            s.time_boot_ms * 1000,
            M.GPS_FIX_TYPE_3D_FIX,
            lat,
            lon,
            _clamp_i(s.alt_amsl_m * 1000.0, -(2**31), 2**31 - 1),
            80,
            120,
            _clamp_i(gs * 100.0, 0, 65534),
            cog,
            16,
        )
    if msg_id == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
        return M.MAVLink_global_position_int_message(
            s.time_boot_ms,
            lat,
            lon,
            _clamp_i(s.alt_amsl_m * 1000.0, -(2**31), 2**31 - 1),
            _clamp_i(-s.pos_ned_m[2] * 1000.0, -(2**31), 2**31 - 1),
            _clamp_i(vn * 100, -32768, 32767),
            _clamp_i(ve * 100, -32768, 32767),
            _clamp_i(vd * 100, -32768, 32767),
            _clamp_i(hdg_deg * 100.0, 0, 35999),
        )
    if msg_id == M.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        return M.MAVLink_local_position_ned_message(s.time_boot_ms, *s.pos_ned_m, vn, ve, vd)
    if msg_id == M.MAVLINK_MSG_ID_ATTITUDE:
        return M.MAVLink_attitude_message(s.time_boot_ms, s.roll_rad, s.pitch_rad, s.yaw_rad, *s.rates_rad_s)
    if msg_id == M.MAVLINK_MSG_ID_VFR_HUD:
        gs = math.hypot(vn, ve)
        return M.MAVLink_vfr_hud_message(gs, gs, _clamp_i(hdg_deg, 0, 359), s.throttle_pct, s.alt_amsl_m, -vd)
    if msg_id == M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
        return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, s.landed_state)
    if msg_id == M.MAVLINK_MSG_ID_HOME_POSITION:
        return M.MAVLink_home_position_message(
            int(round(s.home_lat_deg * 1e7)),
            int(round(s.home_lon_deg * 1e7)),
            int(round(s.home_alt_m * 1000)),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            s.time_boot_ms * 1000,
        )
    if msg_id == M.MAVLINK_MSG_ID_BATTERY_STATUS:
        cells = [65535] * 10
        cells[0] = _clamp_i(s.voltage_v * 1000.0, 0, 65534)
        return M.MAVLink_battery_status_message(
            0,
            M.MAV_BATTERY_FUNCTION_ALL,
            M.MAV_BATTERY_TYPE_LIPO,
            32767,
            cells,
            _clamp_i(s.current_a * 100, -1, 32767),
            _clamp_i(s.consumed_mah, 0, 2**31 - 1),
            -1,
            s.remaining_pct,
            0,
            M.MAV_BATTERY_CHARGE_STATE_OK,
            [0, 0, 0, 0],
            0,
            0,
        )
    if msg_id == M.MAVLINK_MSG_ID_MISSION_CURRENT:
        return M.MAVLink_mission_current_message(
            s.mission_seq, s.mission_total, s.mission_state, s.mission_mode
        )
    raise ValueError(f"not a streamed message id: {msg_id!r}")
