"""Bad input during a real flight: garbage, truncated, mutated and out-of-order packets, nonsense values.

A pymavlink ground station flies a mission while a second sender fires 10,000+ hostile datagrams at the
same udpin port. The mission must complete exactly as planned, every semantic NACK must be the right one,
and the simulator must report no handler error.
"""

from __future__ import annotations

import math
import socket
import time

import numpy as np
from pymavlink import mavutil

from tests.vehicle_sim.support import Gcs, free_port, ned_item, upload

M = mavutil.mavlink
N_PACKETS = 10_000


def _valid_packets(codec: mavutil.mavlink.MAVLink, rng: np.random.Generator) -> list[bytes]:
    """Well-formed packets whose content must be refused (NACKed or ignored) without changing the flight."""
    nan = math.nan
    msgs = [
        M.MAVLink_command_long_message(1, 1, 31337, 0, 1, 2, 3, 4, 5, 6, 7),  # unknown command
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, nan, nan, 0, 0, 0, 0, 0),
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 77, 0, 0, 0, 0, 0),  # no such mode
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, nan, 0, 0, 0, 0, 0, 0),
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, nan, 0, 0, 0, 0, 0, 0),
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 1e30, -7, 0, 0, 0, 0, 0),
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_MISSION_START, 0, -3, 0, 0, 0, 0, 0, 0),
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, nan),
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_CHANGE_SPEED, 0, 1, nan, 0, 0, 0, 0, 0),
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_REPOSITION, 0, 0, 0, 0, 0, nan, 1e9, 5),
        M.MAVLink_command_int_message(
            1, 1, 6, M.MAV_CMD_DO_SET_MISSION_CURRENT, 0, 0, 9999, 0, 0, 0, 0, 0, 0
        ),
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MISSION_CURRENT, 0, nan, 0, 0, 0, 0, 0, 0),
        M.MAVLink_set_mode_message(1, 0, 4),  # no custom-mode flag
        M.MAVLink_mission_item_int_message(1, 1, 3, 6, 16, 0, 1, 0, 1, 0, nan, 2_000_000_000, 0, 10, 0),
        M.MAVLink_mission_item_message(1, 1, 0, 3, 16, 0, 1, 0, 1, 0, nan, nan, nan, nan, 0),
        M.MAVLink_mission_request_int_message(1, 1, 60000, 0),
        M.MAVLink_mission_request_message(1, 1, 65535, 0),
        M.MAVLink_mission_count_message(1, 1, 65535, 0),  # beyond capacity
        M.MAVLink_mission_count_message(1, 1, 3, 1),  # a fence: unsupported
        M.MAVLink_mission_ack_message(1, 1, 0, 0),
        M.MAVLink_mission_set_current_message(1, 1, 4000),
        M.MAVLink_param_set_message(1, 1, b"KP_BANK", nan, M.MAV_PARAM_TYPE_REAL32),
        M.MAVLink_param_set_message(1, 1, b"LIM_TILT", 1e9, M.MAV_PARAM_TYPE_REAL32),
        M.MAVLink_param_set_message(1, 1, b"NO_SUCH_PARAM", 1, M.MAV_PARAM_TYPE_REAL32),
        M.MAVLink_param_request_read_message(1, 1, b"", 30000),
        M.MAVLink_request_data_stream_message(1, 1, 99, 1000, 1),
        M.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0, nan, nan, nan, 0, 0, 0, 0, 0, 0, 0, 0),
        M.MAVLink_set_position_target_global_int_message(
            0, 1, 1, 6, 0, 2**31 - 1, -(2**31), nan, 0, 0, 0, 0, 0, 0, 0, 0
        ),
        M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3),
    ]
    return [m.pack(codec) for m in msgs]


def _hostile_datagrams(rng: np.random.Generator, n: int) -> list[bytes]:
    codec = mavutil.mavlink.MAVLink(None, srcSystem=66, srcComponent=66)
    valid = _valid_packets(codec, rng)
    out: list[bytes] = []
    while len(out) < n:
        kind = int(rng.integers(6))
        base = valid[int(rng.integers(len(valid)))]
        if kind == 0:  # garbage
            out.append(rng.bytes(int(rng.integers(1, 300))))
        elif kind == 1:  # mutated: 1-4 random bytes changed (the CRC almost always catches it)
            b = bytearray(base)
            for _ in range(int(rng.integers(1, 5))):
                b[int(rng.integers(len(b)))] = int(rng.integers(256))
            out.append(bytes(b))
        elif kind == 2:  # truncated
            out.append(base[: int(rng.integers(1, len(base)))])
        elif kind == 3:  # valid but hostile content
            out.append(base)
        elif kind == 4:  # several packets glued, one of them cut short
            a, c = valid[int(rng.integers(len(valid)))], valid[int(rng.integers(len(valid)))]
            out.append(a[: len(a) // 2] + base + c)
        else:  # a MAVLink 2 header claiming a random id and length, with a random payload
            payload = rng.bytes(int(rng.integers(0, 255)))
            hdr = bytes([0xFD, len(payload), int(rng.integers(2)), 0, 0, 66, 66]) + rng.bytes(3)
            out.append(hdr + payload + rng.bytes(2))
    return out


def test_fuzz_during_a_mission(start_sim, gcs_factory) -> None:
    port = free_port()
    sim = start_sim("--mavlink", f"udpin:127.0.0.1:{port}", "--speedup", "4")
    gcs: Gcs = gcs_factory(f"udpout:127.0.0.1:{port}")
    gcs.wait_heartbeat()
    items = [
        ned_item(0, 0, 0, 6, command=22),
        ned_item(1, 12, 0, 6),
        ned_item(2, 12, 12, 6),
        ned_item(3, 0, 12, 6),
    ]
    assert upload(gcs, items) == M.MAV_MISSION_ACCEPTED

    rng = np.random.default_rng(20260101)
    datagrams = _hostile_datagrams(rng, N_PACKETS)
    fuzz = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    fuzz.bind(("127.0.0.1", 0))
    fuzz.settimeout(0.0)

    # the hostile sender's NACKs come back to it: check a few are the right ones
    codec = mavutil.mavlink.MAVLink(None)
    probe = M.MAVLink_mission_count_message(1, 1, 65535, 0).pack(mavutil.mavlink.MAVLink(None, 66, 66))
    fuzz.sendto(probe, ("127.0.0.1", port))
    unknown = M.MAVLink_command_long_message(1, 1, 31337, 0, 0, 0, 0, 0, 0, 0, 0).pack(
        mavutil.mavlink.MAVLink(None, 66, 66)
    )
    fuzz.sendto(unknown, ("127.0.0.1", port))
    fuzz.settimeout(2.0)
    acks: dict[str, int] = {}
    deadline = time.monotonic() + 3.0
    while len(acks) < 2 and time.monotonic() < deadline:
        data = fuzz.recv(65535)
        for m in codec.parse_buffer(data) or []:
            if m.get_type() == "MISSION_ACK":
                acks["mission"] = m.type
            elif m.get_type() == "COMMAND_ACK" and m.command == 31337:
                acks["command"] = m.result
    assert acks == {"mission": M.MAV_MISSION_NO_SPACE, "command": M.MAV_RESULT_UNSUPPORTED}
    fuzz.settimeout(0.0)

    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    assert gcs.command(M.MAV_CMD_MISSION_START) == 0
    reached: list[int] = []
    sent = 0
    t_end = time.monotonic() + 60.0
    while time.monotonic() < t_end and (len(reached) < 4 or sent < N_PACKETS):
        for d in datagrams[sent : sent + 40]:  # ~40 datagrams per 10 ms: 10,000 in about 3 s of wall clock
            fuzz.sendto(d, ("127.0.0.1", port))
        sent = min(N_PACKETS, sent + 40)
        try:
            while fuzz.recv(65535):
                pass  # drain the replies the fuzzer earns
        except (BlockingIOError, OSError):
            pass
        m = gcs.wait(["MISSION_ITEM_REACHED"], timeout_s=0.01)
        if m is not None and m.seq not in reached:
            reached.append(m.seq)
    assert sent == N_PACKETS
    assert reached == [0, 1, 2, 3], reached
    gp = gcs.wait("LOCAL_POSITION_NED")
    assert math.dist((gp.x, gp.y, gp.z), (0.0, 12.0, -6.0)) < 1.0
    hb = gcs.wait_heartbeat()
    assert hb.custom_mode == 3 and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED  # still flying its mission
    fuzz.close()
    log = sim.stop()
    lines = [line for line in log.splitlines() if "handler errors " in line]
    assert lines, f"no statistics line in the simulator's stderr:\n{log}"
    stats = lines[-1]  # other threads may log after it
    assert "handler errors 0" in stats, stats
    bad = int(stats.split("bad ")[1].split(",")[0])
    assert bad > 3000, stats  # garbage, truncated and mutated packets were seen and counted
