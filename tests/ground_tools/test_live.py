"""``live``: the state model folded from real Zenoh samples (two peers on 127.0.0.1), the table, and a short
subprocess run."""

from __future__ import annotations

import json
import queue
import time

import pytest

from companion.bridge.payloads import decode, keys
from ground_tools.live import STALE_S, VehicleRow, fold, render
from tests.ground_tools.zenoh_support import (
    event_payload,
    flight_samples,
    free_tcp_port,
    open_peer,
    pose_payload,
    start_tool,
    status_payload,
    wait_matching,
)

zenoh = pytest.importorskip("zenoh")


def _text(table, width: int = 200) -> str:
    from rich.console import Console

    console = Console(width=width, record=True, color_system=None)
    console.print(table)
    return console.export_text()


def test_fold_of_real_zenoh_samples_from_two_vehicles() -> None:
    port = free_tcp_port()
    sub_session = open_peer(listen=(f"tcp/127.0.0.1:{port}",))
    pub_session = open_peer(connect=(f"tcp/127.0.0.1:{port}",))
    got: queue.Queue = queue.Queue()
    samples = flight_samples("uav1", n_air=20) + flight_samples("uav2", n_air=10)[:12]
    try:
        sub = sub_session.declare_subscriber(
            "skelnav/**", lambda s: got.put((time.time(), s.payload.to_bytes()))
        )
        pubs = {}
        for key, _ in samples:
            if key not in pubs:
                pubs[key] = pub_session.declare_publisher(
                    key, congestion_control=zenoh.CongestionControl.BLOCK
                )
                wait_matching(pubs[key])
        for key, data in samples:
            pubs[key].put(data)
        rows: dict[str, VehicleRow] = {}
        for _ in samples:
            rx_s, data = got.get(timeout=10)
            before = dict(rows)
            rows = fold(rows, decode(data), rx_s)
            assert all(before[v] is rows[v] for v in before if v != decode(data)["vehicle_id"])  # pure
        sub.undeclare()
    finally:
        pub_session.close()
        sub_session.close()
    assert sorted(rows) == ["uav1", "uav2"]
    a = rows["uav1"]
    # the last status of uav1's flight: disarmed after landing, mission complete
    assert (a.mode, a.armed, a.mission_seq, a.mission_total, a.mission_state) == (
        "GUIDED",
        False,
        4,
        4,
        "complete",
    )
    assert (
        a.heartbeat_age_s == 0.4 and a.packet_loss_pct == 1.0 and a.connected is True and a.battery_pct == 87
    )
    last_pose = json.loads([d for k, d in samples if k == keys("uav1").pose][-1])
    assert a.pos_map_m == tuple(last_pose["pos_map_m"]) and a.alt_rel_m == pytest.approx(0.1)
    assert a.lat_lon_deg == (last_pose["lat_deg"], last_pose["lon_deg"])
    assert a.last_event == "mission_done: done" and a.plan_id == 1
    assert a.n_payloads == sum(1 for k, _ in samples if k.startswith("skelnav/uav1/"))
    b = rows["uav2"]  # in the air: armed, first leg
    assert (b.mode, b.armed, b.mission_state, b.alt_rel_m) == ("AUTO", True, "active", 2.0)
    assert b.last_event == "takeoff: taking off"


def test_table_shows_heartbeat_age_and_dims_a_silent_vehicle() -> None:
    rows = fold({}, decode(status_payload("v1", armed=True, seq=2)), 1000.0)
    rows = fold(rows, decode(pose_payload("v1", (4.0, 12.0), 2.0, 1.0)), 1000.0)
    rows = fold(rows, decode(event_payload("v1", "waypoint_reached", "reached 2", seq=2)), 1000.0)
    fresh = _text(render(rows, 1001.0))
    assert "v1" in fresh and "AUTO" in fresh and "ARMED" in fresh and "2/4 active" in fresh
    assert "hb 1.4 s, loss 1.0 %" in fresh and "waypoint_reached: reached 2" in fresh
    assert "1.56, -0.56" in fresh and "19.499995, -99.099985" in fresh
    later = render(rows, 1000.0 + STALE_S + 1)
    assert "hb 6.4 s" in _text(later) and later.rows[0].style == "dim"
    assert render(rows, 1001.0).rows[0].style is None


def test_live_subprocess_runs_for_its_duration(tmp_path) -> None:
    port = free_tcp_port()
    tool = start_tool("live", "--zenoh-listen", f"tcp/127.0.0.1:{port}", "--duration", "4")
    session = None
    try:
        session = open_peer(connect=(f"tcp/127.0.0.1:{port}",))
        pubs = {}
        samples = flight_samples("sub1", n_air=10)[:12] + flight_samples("sub2", n_air=10)
        for key, _ in samples:
            if key not in pubs:
                pubs[key] = session.declare_publisher(key)
        deadline = time.monotonic() + 10
        for pub in pubs.values():
            while not pub.matching_status.matching and time.monotonic() < deadline:
                time.sleep(0.02)
        for key, data in samples:
            pubs[key].put(data)
        t0 = time.monotonic()
        assert tool.wait(30) == 0, tool.lines
        assert time.monotonic() - t0 < 10
    finally:
        tool.stop()
        if session is not None:
            session.close()
    out = tool.stdout
    assert "SkelNav vehicles (2)" in out and "sub1" in out and "sub2" in out
    assert "ARMED" in out and "disarmed" in out and "complete" in out
    assert tool.lines[-1] == "live: 2 vehicles seen"


def test_live_bad_endpoint_is_one_line_and_exit_2() -> None:
    tool = start_tool("live", "--zenoh-connect", "localhost:7447", "--duration", "1")
    try:
        assert tool.wait(30) == 2
    finally:
        tool.stop()
    assert len(tool.lines) == 1 and "bad Zenoh endpoint 'localhost:7447'" in tool.lines[0], tool.lines
