"""The codec: wire bytes to domain requests, the datagram parser reset, signing counters."""

from __future__ import annotations

import math
import time

from pymavlink.dialects.v20 import ardupilotmega as M

from vehicle_sim.mavlink_codec import (
    SIGNING_EPOCH_S,
    CommandRequest,
    MissionItemIn,
    OtherMessage,
    ParamSetIn,
    PositionTargetGlobalIn,
    new_codec,
)


def _gcs() -> M.MAVLink:
    return M.MAVLink(None, srcSystem=255, srcComponent=190)


def test_inbound_messages_decode_to_domain_values_in_domain_units() -> None:
    g = _gcs()
    codec = new_codec(1, 1, signing_key=None, link_id=0)
    packets = [
        M.MAVLink_command_int_message(1, 1, 6, 192, 0, 0, 1, 2, 3, 4, -353632610, 1491652300, 12.5).pack(g),
        M.MAVLink_param_set_message(1, 1, b"KP_BANK", 12.0, M.MAV_PARAM_TYPE_REAL32).pack(g),
        M.MAVLink_set_position_target_global_int_message(
            0, 1, 1, 6, 0, -353632610, 1491652300, 7.0, 0, 0, 0, 0, 0, 0, 0, 0
        ).pack(g),
        M.MAVLink_mission_item_int_message(
            1, 1, 4, 6, 16, 0, 1, 2.0, 1.0, 0, math.nan, -353632610, 1491652300, 10.0, 0
        ).pack(g),
        M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(g),
    ]
    got = [codec.parse(bytes(p), datagram=True) for p in packets]
    assert all(r.bad_packets == 0 and len(r.messages) == 1 for r in got)
    rx = [r.messages[0] for r in got]
    assert (rx[0].src_system, rx[0].src_component, rx[0].target_system, rx[0].target_component) == (
        255,
        190,
        1,
        1,
    )
    cmd = rx[0].request
    assert isinstance(cmd, CommandRequest) and cmd.is_int and cmd.frame == 6 and cmd.command == 192
    assert cmd.param5 == -35.363261 and cmd.param6 == 149.16523 and cmd.param7 == 12.5  # degrees, not ×1e7
    assert rx[1].request == ParamSetIn("KP_BANK", 12.0)
    assert rx[2].request == PositionTargetGlobalIn(6, -35.363261, 149.16523, 7.0)
    item = rx[3].request
    assert isinstance(item, MissionItemIn) and item.item.seq == 4 and item.item.lat_deg == -35.363261
    assert rx[4].request == OtherMessage("HEARTBEAT") and rx[4].target_system == 0


def test_a_truncated_datagram_does_not_swallow_the_next() -> None:
    g = _gcs()
    whole = bytes(M.MAVLink_param_request_list_message(1, 1).pack(g))
    codec = new_codec(1, 1, signing_key=None, link_id=0)
    assert codec.parse(whole[:-4], datagram=True).messages == []
    assert len(codec.parse(whole, datagram=True).messages) == 1  # the parser was reset first
    stream = new_codec(1, 1, signing_key=None, link_id=0)
    assert stream.parse(whole[:5], datagram=False).messages == []
    assert len(stream.parse(whole[5:], datagram=False).messages) == 1  # a byte stream is reassembled


def test_signing_rejections_are_counted_per_kind() -> None:
    key = bytes(range(32))
    codec = new_codec(1, 1, signing_key=key, link_id=0)
    plain = bytes(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(_gcs()))
    wrong = _gcs()
    wrong.signing.secret_key = bytes(32)
    wrong.signing.sign_outgoing = True
    bad = bytes(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(wrong))
    r1, r2 = codec.parse(plain, datagram=True), codec.parse(bad, datagram=True)
    assert (r1.messages, r1.unsigned_rejected, r1.badsig_rejected) == ([], 1, 0)
    assert (r2.messages, r2.unsigned_rejected, r2.badsig_rejected) == ([], 0, 1)
    good = _gcs()
    good.signing.secret_key = key
    good.signing.sign_outgoing = True
    good.signing.timestamp = int((time.time() - SIGNING_EPOCH_S) * 100_000)
    r3 = codec.parse(bytes(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(good)), datagram=True)
    assert len(r3.messages) == 1 and (r3.unsigned_rejected, r3.badsig_rejected, r3.bad_packets) == (0, 0, 0)
