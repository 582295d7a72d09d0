"""Outbound MAVLink messages other than the streams: ACKs, the mission and parameter protocols' replies,
events, AUTOPILOT_VERSION, TIMESYNC. Each encoder takes domain values and returns an opaque
:data:`~vehicle_sim.mavlink_codec.link.WireMessage` for
:meth:`~vehicle_sim.mavlink_codec.link.LinkCodec.pack`.
"""

from __future__ import annotations

import math
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicle_sim.mission import MissionItem
from vehicle_sim.mission_protocol import Out, SendAck, SendCount, SendItem, SendRequest

__all__ = [
    "encode_command_ack",
    "encode_mission_out",
    "encode_mission_item_int",
    "encode_mission_item_reached",
    "encode_autopilot_version",
    "encode_param_value",
    "encode_statustext",
    "encode_timesync_reply",
    "STATUSTEXT_MAX_CHARS",
]

M = mavlink

STATUSTEXT_MAX_CHARS = 50
"""STATUSTEXT's text field length; longer texts are cut."""

_CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
)


def encode_command_ack(
    command: int, result: int, target_system: int, target_component: int
) -> mavlink.MAVLink_message:
    """COMMAND_ACK for ``command`` with MAV_RESULT ``result``, addressed to the sender's ids."""
    return M.MAVLink_command_ack_message(command, result, 0, 0, target_system, target_component)


def encode_mission_item_int(
    item: MissionItem, target_system: int, target_component: int
) -> mavlink.MAVLink_message:
    def e7(v: float) -> int:
        return int(round(v * 1e7)) if math.isfinite(v) else 0

    return M.MAVLink_mission_item_int_message(
        target_system,
        target_component,
        item.seq,
        item.frame,
        item.command,
        item.current,
        item.autocontinue,
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        e7(item.lat_deg),
        e7(item.lon_deg),
        item.alt_m,
        item.mission_type,
    )


def encode_mission_out(out: Out) -> mavlink.MAVLink_message:
    """The mission protocol's reply ``out`` (MISSION_REQUEST_INT, _ACK, _COUNT or _ITEM_INT) to its peer."""
    _, sysid, compid = out.peer
    if isinstance(out, SendRequest):
        return M.MAVLink_mission_request_int_message(sysid, compid, out.seq, 0)
    if isinstance(out, SendAck):
        return M.MAVLink_mission_ack_message(sysid, compid, int(out.result), out.mission_type)
    if isinstance(out, SendCount):
        return M.MAVLink_mission_count_message(sysid, compid, out.count, out.mission_type)
    if isinstance(out, SendItem):
        return encode_mission_item_int(out.item, sysid, compid)
    raise TypeError(f"not a mission protocol output: {out!r}")


def encode_mission_item_reached(seq: int) -> mavlink.MAVLink_message:
    return M.MAVLink_mission_item_reached_message(seq)


def encode_autopilot_version(system_id: int) -> mavlink.MAVLink_message:
    """AUTOPILOT_VERSION with MISSION_INT among the capabilities (MAVSDK refuses missions without it)."""
    flight_sw = (4 << 24) | (5 << 16) | (0 << 8) | 255  # 4.5.0 official, ArduCopter-like
    return M.MAVLink_autopilot_version_message(
        _CAPABILITIES, flight_sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x5EE1A0000 + system_id, [0] * 18
    )


def encode_param_value(name: str, value: float, index: int, count: int) -> mavlink.MAVLink_message:
    return M.MAVLink_param_value_message(name.encode("ascii"), value, M.MAV_PARAM_TYPE_REAL32, count, index)


def encode_statustext(severity: int, text: str) -> mavlink.MAVLink_message:
    """STATUSTEXT (MAV_SEVERITY ``severity``), cut to :data:`STATUSTEXT_MAX_CHARS`."""
    return M.MAVLink_statustext_message(
        severity, text.encode("ascii", "replace")[:STATUSTEXT_MAX_CHARS], 0, 0
    )


def encode_timesync_reply(ts1_ns: int) -> mavlink.MAVLink_message:
    """The answer to a TIMESYNC request: our clock (ns since the Unix epoch), the request's ``ts1`` back."""
    return M.MAVLink_timesync_message(time.time_ns(), ts1_ns)
