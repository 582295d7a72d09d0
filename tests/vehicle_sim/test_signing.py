"""MAVLink 2 signing: with --signing-key the simulator signs what it sends and drops (and counts) unsigned
and wrongly signed packets."""

from __future__ import annotations

import hashlib
from pathlib import Path

from pymavlink import mavutil

from tests.vehicle_sim.support import free_port

M = mavutil.mavlink


def test_signed_link(start_sim, gcs_factory, tmp_path: Path) -> None:
    key_file = tmp_path / "key.txt"
    key_file.write_text("skelnav secret passphrase\n")
    key = hashlib.sha256(b"skelnav secret passphrase").digest()  # the passphrase rule (as MAVProxy's)
    p_signed, p_plain = free_port(), free_port()
    sim = start_sim(
        "--mavlink",
        f"udpin:127.0.0.1:{p_signed}",
        "--mavlink",
        f"udpin:127.0.0.1:{p_plain}",
        "--speedup",
        "4",
        "--signing-key",
        str(key_file),
    )
    good = gcs_factory(f"udpout:127.0.0.1:{p_signed}", signing_key=key)
    hb = good.wait_heartbeat()
    assert hb._signed  # everything the simulator sends is signed
    assert good.conn.mav.signing.goodsig_count > 0 and good.conn.mav.signing.badsig_count == 0

    plain = gcs_factory(f"udpout:127.0.0.1:{p_plain}")  # unsigned
    wrong = gcs_factory(f"udpout:127.0.0.1:{p_plain}", signing_key=hashlib.sha256(b"wrong").digest())
    for g in (plain, wrong):
        g.send(
            lambda g=g: g.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        )
        assert g.wait("COMMAND_ACK", timeout_s=1.5) is None  # dropped: no reply, no telemetry either
        assert g.wait("HEARTBEAT", timeout_s=0.5) is None
    good.drain()  # unread for ~4 s: its full socket buffer would drop the ACK below (which comes within 1 ms)
    assert not good.wait_heartbeat().base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED  # nobody armed it

    assert good.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0  # the signed client may
    st = good.wait("SYS_STATUS", cond=lambda m: m.errors_count1 > 0 and m.errors_count2 > 0)
    assert st is not None  # errors_count1: unsigned rejected, errors_count2: bad signatures
    assert st.errors_comm >= st.errors_count1 + st.errors_count2
    log = sim.stop()
    lines = [line for line in log.splitlines() if "bad signatures " in line]
    assert lines, f"no statistics line in the simulator's stderr:\n{log}"
    stats = lines[-1]  # other threads may log after it
    assert int(stats.split("unsigned rejected ")[1].split(",")[0]) >= 2  # heartbeats + the command
    assert int(stats.split("bad signatures ")[1].split(",")[0]) >= 2


def test_hex_key_file_and_bad_key_file(start_sim, tmp_path: Path) -> None:
    from vehicle_sim.config import load_signing_key

    hex_file = tmp_path / "k.hex"
    hex_file.write_text("ab" * 32)
    assert load_signing_key(hex_file) == bytes([0xAB] * 32)
    empty = tmp_path / "empty"
    empty.write_text("")
    sim = start_sim("--mavlink", f"udpin:127.0.0.1:{free_port()}", "--signing-key", str(empty))
    assert sim.proc.wait(timeout=20) == 2
    err = sim.stop()
    assert err.strip().splitlines() == [f"vehicle_sim: error: signing key file {str(empty)!r} is empty"]


def test_a_replayed_signed_packet_is_dropped(start_sim, tmp_path: Path) -> None:
    import socket
    import time

    key_hex = "0f" * 32
    (tmp_path / "k").write_text(key_hex)
    port = free_port()
    sim = start_sim(
        "--mavlink", f"udpin:127.0.0.1:{port}", "--speedup", "4", "--signing-key", str(tmp_path / "k")
    )
    codec = M.MAVLink(None, srcSystem=255, srcComponent=190)
    codec.signing.secret_key = bytes.fromhex(key_hex)
    codec.signing.sign_outgoing = True
    codec.signing.timestamp = int((time.time() - 1420070400) * 1e5)
    packet = M.MAVLink_command_long_message(
        1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
    ).pack(codec)
    rx = M.MAVLink(None)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.settimeout(0.3)

        def acks_after_sending() -> int:
            s.sendto(packet, ("127.0.0.1", port))
            n = 0
            end = time.monotonic() + 1.5
            while time.monotonic() < end:
                try:
                    data = s.recv(65535)
                except TimeoutError:
                    continue
                n += sum(1 for m in rx.parse_buffer(data) or [] if m.get_type() == "COMMAND_ACK")
            return n

        deadline = time.monotonic() + 10.0
        first = 0
        while first == 0 and time.monotonic() < deadline:  # the simulator may still be starting
            first = acks_after_sending()
        assert first == 1
        assert acks_after_sending() == 0  # the same bytes again: an old timestamp, refused
    log = sim.stop()
    stats = [line for line in log.splitlines() if "bad signatures " in line]
    assert stats, f"no statistics line in the simulator's stderr:\n{log}"
    assert int(stats[-1].split("bad signatures ")[1].split(",")[0]) >= 1
