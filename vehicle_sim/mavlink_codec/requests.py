"""Inbound MAVLink messages as domain values: :func:`decode` turns each one into a :class:`Received`.

Units are the domain's: degrees (not ×1e7), metres, seconds where the wire has them; names as text.
Messages the vehicle does not act on (a ground station's HEARTBEAT, say) become :class:`OtherMessage`, so
that the server still sees who is talking.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicle_sim.mission import MissionItem

__all__ = [
    "Received",
    "Request",
    "CommandRequest",
    "SetModeRequest",
    "MissionCountIn",
    "MissionItemIn",
    "MissionRequestIn",
    "MissionRequestListIn",
    "MissionClearAllIn",
    "MissionAckIn",
    "MissionSetCurrentIn",
    "ParamRequestListIn",
    "ParamRequestReadIn",
    "ParamSetIn",
    "RequestDataStreamIn",
    "PositionTargetLocalIn",
    "PositionTargetGlobalIn",
    "TimesyncIn",
    "OtherMessage",
    "decode",
    "decode_command",
    "decode_mission_item",
]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class CommandRequest:
    """A COMMAND_LONG or COMMAND_INT. For COMMAND_INT, x/y arrive ×1e7 and are given here in degrees."""

    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    param5: float
    param6: float
    param7: float
    is_int: bool
    frame: int


@dataclass(frozen=True)
class SetModeRequest:
    """SET_MODE: MAV_MODE_FLAG bits and the autopilot-specific mode number (floats: checked by the server)."""

    base_mode: float
    custom_mode: float


@dataclass(frozen=True)
class MissionCountIn:
    count: int
    mission_type: int


@dataclass(frozen=True)
class MissionItemIn:
    """MISSION_ITEM_INT or legacy MISSION_ITEM (its ``mission_type`` is ``item.mission_type``)."""

    item: MissionItem


@dataclass(frozen=True)
class MissionRequestIn:
    """MISSION_REQUEST_INT or legacy MISSION_REQUEST (both are answered with MISSION_ITEM_INT)."""

    seq: int
    mission_type: int


@dataclass(frozen=True)
class MissionRequestListIn:
    mission_type: int


@dataclass(frozen=True)
class MissionClearAllIn:
    mission_type: int


@dataclass(frozen=True)
class MissionAckIn:
    mission_type: int


@dataclass(frozen=True)
class MissionSetCurrentIn:
    seq: int


@dataclass(frozen=True)
class ParamRequestListIn:
    pass


@dataclass(frozen=True)
class ParamRequestReadIn:
    """By ``index`` when it is ≥ 0, else by ``name``."""

    name: str
    index: int


@dataclass(frozen=True)
class ParamSetIn:
    name: str
    value: float


@dataclass(frozen=True)
class RequestDataStreamIn:
    stream_id: int
    rate_hz: int
    start: bool


@dataclass(frozen=True)
class PositionTargetLocalIn:
    """SET_POSITION_TARGET_LOCAL_NED: a position in ``frame`` (MAV_FRAME), m."""

    frame: int
    pos_ned_m: Vec3


@dataclass(frozen=True)
class PositionTargetGlobalIn:
    """SET_POSITION_TARGET_GLOBAL_INT: degrees, and ``alt_m`` in ``frame``'s altitude reference."""

    frame: int
    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass(frozen=True)
class TimesyncIn:
    """TIMESYNC; a request has ``tc1_ns`` 0 and is answered with ``ts1_ns`` echoed."""

    tc1_ns: int
    ts1_ns: int


@dataclass(frozen=True)
class OtherMessage:
    """Any other message (HEARTBEAT and so on): not acted on."""

    type_name: str


Request = (
    CommandRequest
    | SetModeRequest
    | MissionCountIn
    | MissionItemIn
    | MissionRequestIn
    | MissionRequestListIn
    | MissionClearAllIn
    | MissionAckIn
    | MissionSetCurrentIn
    | ParamRequestListIn
    | ParamRequestReadIn
    | ParamSetIn
    | RequestDataStreamIn
    | PositionTargetLocalIn
    | PositionTargetGlobalIn
    | TimesyncIn
    | OtherMessage
)


@dataclass(frozen=True)
class Received:
    """One inbound message: who sent it, whom it is for (0: everyone), and what it asks."""

    src_system: int
    src_component: int
    target_system: int
    target_component: int
    request: Request


def decode_command(msg: mavlink.MAVLink_message) -> CommandRequest:
    if msg.get_type() == "COMMAND_INT":
        return CommandRequest(
            int(msg.command),
            float(msg.param1),
            float(msg.param2),
            float(msg.param3),
            float(msg.param4),
            msg.x / 1e7,
            msg.y / 1e7,
            float(msg.z),
            True,
            int(msg.frame),
        )
    return CommandRequest(
        int(msg.command),
        float(msg.param1),
        float(msg.param2),
        float(msg.param3),
        float(msg.param4),
        float(msg.param5),
        float(msg.param6),
        float(msg.param7),
        False,
        0,
    )


def decode_mission_item(msg: mavlink.MAVLink_message) -> MissionItem:
    """MISSION_ITEM_INT (x, y ×1e7) or legacy MISSION_ITEM (x, y in degrees) as a domain item."""
    scale = 1e-7 if msg.get_type() == "MISSION_ITEM_INT" else 1.0
    return MissionItem(
        seq=int(msg.seq),
        frame=int(msg.frame),
        command=int(msg.command),
        current=int(msg.current),
        autocontinue=int(msg.autocontinue),
        param1=float(msg.param1),
        param2=float(msg.param2),
        param3=float(msg.param3),
        param4=float(msg.param4),
        lat_deg=float(msg.x) * scale,
        lon_deg=float(msg.y) * scale,
        alt_m=float(msg.z),
        mission_type=int(getattr(msg, "mission_type", 0)),
    )


def _text(raw: str | bytes) -> str:
    return raw if isinstance(raw, str) else raw.decode("ascii", "replace")


def _request(msg: mavlink.MAVLink_message) -> Request:
    t = msg.get_type()
    mission_type = int(getattr(msg, "mission_type", 0))
    if t in ("COMMAND_LONG", "COMMAND_INT"):
        return decode_command(msg)
    if t == "SET_MODE":
        return SetModeRequest(float(msg.base_mode), float(msg.custom_mode))
    if t == "MISSION_COUNT":
        return MissionCountIn(int(msg.count), mission_type)
    if t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
        return MissionItemIn(decode_mission_item(msg))
    if t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
        return MissionRequestIn(int(msg.seq), mission_type)
    if t == "MISSION_REQUEST_LIST":
        return MissionRequestListIn(mission_type)
    if t == "MISSION_CLEAR_ALL":
        return MissionClearAllIn(mission_type)
    if t == "MISSION_ACK":
        return MissionAckIn(mission_type)
    if t == "MISSION_SET_CURRENT":
        return MissionSetCurrentIn(int(msg.seq))
    if t == "PARAM_REQUEST_LIST":
        return ParamRequestListIn()
    if t == "PARAM_REQUEST_READ":
        return ParamRequestReadIn(_text(msg.param_id), int(msg.param_index))
    if t == "PARAM_SET":
        return ParamSetIn(_text(msg.param_id), float(msg.param_value))
    if t == "REQUEST_DATA_STREAM":
        return RequestDataStreamIn(int(msg.req_stream_id), int(msg.req_message_rate), bool(msg.start_stop))
    if t == "SET_POSITION_TARGET_LOCAL_NED":
        return PositionTargetLocalIn(int(msg.coordinate_frame), (float(msg.x), float(msg.y), float(msg.z)))
    if t == "SET_POSITION_TARGET_GLOBAL_INT":
        return PositionTargetGlobalIn(
            int(msg.coordinate_frame), msg.lat_int / 1e7, msg.lon_int / 1e7, float(msg.alt)
        )
    if t == "TIMESYNC":
        return TimesyncIn(int(msg.tc1), int(msg.ts1))
    return OtherMessage(t)


def decode(msg: mavlink.MAVLink_message) -> Received:
    """The domain form of a parsed pymavlink message (not BAD_DATA)."""
    return Received(
        int(msg.get_srcSystem()),
        int(msg.get_srcComponent()),
        int(getattr(msg, "target_system", 0)),
        int(getattr(msg, "target_component", 0)),
        _request(msg),
    )
