"""MAVLink 2 wire ↔ domain: the only place that reads or builds pymavlink message fields.

* :mod:`~vehicle_sim.mavlink_codec.link`: one link's parser and packer (:class:`LinkCodec`, signing, the
  parser reset), which decodes every inbound message;
* :mod:`~vehicle_sim.mavlink_codec.requests`: the inbound messages as domain dataclasses (:class:`Received`
  carrying one :data:`Request`);
* :mod:`~vehicle_sim.mavlink_codec.replies`: the encoders of ACKs, protocol replies and events;
* :mod:`~vehicle_sim.mavlink_codec.stream_messages`: the telemetry streams from a :class:`Snapshot`.

Everything else (the server above all) deals in domain values, MAVLink's enum numbers
(``mavlink.MAV_CMD_*``, ``MAV_FRAME_*``, message ids) and opaque :data:`WireMessage` objects.
"""

from __future__ import annotations

from vehicle_sim.mavlink_codec.link import (
    SIGNING_EPOCH_S,
    LinkCodec,
    ParseResult,
    WireMessage,
    mavlink,
    new_codec,
)
from vehicle_sim.mavlink_codec.replies import (
    STATUSTEXT_MAX_CHARS,
    encode_autopilot_version,
    encode_command_ack,
    encode_mission_item_int,
    encode_mission_item_reached,
    encode_mission_out,
    encode_param_value,
    encode_statustext,
    encode_timesync_reply,
)
from vehicle_sim.mavlink_codec.requests import (
    CommandRequest,
    MissionAckIn,
    MissionClearAllIn,
    MissionCountIn,
    MissionItemIn,
    MissionRequestIn,
    MissionRequestListIn,
    MissionSetCurrentIn,
    OtherMessage,
    ParamRequestListIn,
    ParamRequestReadIn,
    ParamSetIn,
    PositionTargetGlobalIn,
    PositionTargetLocalIn,
    Received,
    Request,
    RequestDataStreamIn,
    SetModeRequest,
    TimesyncIn,
    decode,
    decode_command,
    decode_mission_item,
)
from vehicle_sim.mavlink_codec.stream_messages import DATA_STREAM_GROUPS, STREAM_IDS, Snapshot, encode_stream

__all__ = [
    "mavlink",
    "WireMessage",
    "LinkCodec",
    "ParseResult",
    "new_codec",
    "SIGNING_EPOCH_S",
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
    "encode_command_ack",
    "encode_mission_out",
    "encode_mission_item_int",
    "encode_mission_item_reached",
    "encode_autopilot_version",
    "encode_param_value",
    "encode_statustext",
    "encode_timesync_reply",
    "STATUSTEXT_MAX_CHARS",
    "Snapshot",
    "encode_stream",
    "STREAM_IDS",
    "DATA_STREAM_GROUPS",
]
