"""``record --foxglove-ws PORT`` serves the channels live: a WebSocket client speaking Foxglove's protocol
gets serverInfo, the advertised channels and, after subscribing, the messages."""

from __future__ import annotations

import json
import struct
import time

import pytest

from companion.bridge.payloads import keys
from ground_tools.foxglove_ws import SUBPROTOCOL
from tests.ground_tools.zenoh_support import (
    flown_px,
    free_tcp_port,
    map_payload,
    open_peer,
    pose_payload,
    start_tool,
    status_payload,
    wait_matching,
)

zenoh = pytest.importorskip("zenoh")
ws_client = pytest.importorskip("websockets.sync.client")


def test_live_websocket_serves_the_recorded_channels(tmp_path) -> None:
    zport, wport = free_tcp_port(), free_tcp_port()
    while wport == zport:
        wport = free_tcp_port()
    out = tmp_path / "live.mcap"
    tool = start_tool(
        "record", "--zenoh-listen", f"tcp/127.0.0.1:{zport}", "--out", str(out), "--foxglove-ws", str(wport)
    )
    session = None
    k = keys("ws1")
    try:
        assert f"live on ws://127.0.0.1:{wport}" in tool.wait_line("recording")
        session = open_peer(connect=(f"tcp/127.0.0.1:{zport}",))
        pub_map = session.declare_publisher(k.map)
        pub_status = session.declare_publisher(k.status)
        pub_pose = session.declare_publisher(k.pose)
        for p in (pub_map, pub_status, pub_pose):
            wait_matching(p)
        pub_map.put(map_payload("ws1"))
        pub_status.put(status_payload("ws1", armed=True))
        pub_pose.put(pose_payload("ws1", (4.0, 12.0), 2.0, 0.0))
        time.sleep(0.3)  # the channels exist once their first message is written
        with ws_client.connect(f"ws://127.0.0.1:{wport}", subprotocols=[SUBPROTOCOL], open_timeout=10) as ws:
            assert ws.subprotocol == SUBPROTOCOL
            channels: dict[str, dict] = {}
            info = None
            deadline = time.monotonic() + 10
            while (info is None or k.pose not in channels) and time.monotonic() < deadline:
                msg = ws.recv(timeout=5)
                if isinstance(msg, str):
                    obj = json.loads(msg)
                    if obj["op"] == "serverInfo":
                        info = obj
                    elif obj["op"] == "advertise":
                        channels.update({c["topic"]: c for c in obj["channels"]})
            assert info is not None and info["name"] == "skelnav"
            assert channels[k.pose]["encoding"] == "json" and channels[k.pose]["schemaName"] == "skelnav.pose"
            grid = channels["/skelnav/ws1/map_grid"]
            assert (grid["schemaName"], grid["encoding"], grid["schemaEncoding"]) == (
                "foxglove.Grid",
                "json",
                "jsonschema",
            )
            assert "/skelnav/ws1/pose_in_map" in channels and "/tf" in channels
            sub_ids = {1: k.pose, 2: "/skelnav/ws1/pose_in_map"}
            ws.send(
                json.dumps(
                    {
                        "op": "subscribe",
                        "subscriptions": [
                            {"id": i, "channelId": channels[t]["id"]} for i, t in sub_ids.items()
                        ],
                    }
                )
            )
            got: dict[int, dict] = {}
            points = flown_px(50)
            i = 0
            deadline = time.monotonic() + 15
            while len(got) < 2 and time.monotonic() < deadline:
                pub_pose.put(
                    pose_payload("ws1", (float(points[i % 50][0]), float(points[i % 50][1])), 2.0, i)
                )
                i += 1
                try:
                    msg = ws.recv(timeout=0.2)
                except TimeoutError:
                    continue
                if isinstance(msg, bytes) and msg[0] == 0x01:  # MessageData: op, sub id, log time, payload
                    sub_id, log_time_ns = struct.unpack_from("<IQ", msg, 1)
                    got[sub_id] = json.loads(msg[13:])
                    assert abs(log_time_ns / 1e9 - time.time()) < 60
            assert got[1]["schema"] == "skelnav.pose" and got[1]["vehicle_id"] == "ws1"
            assert got[2]["frame_id"] == "map" and set(got[2]["pose"]) == {"position", "orientation"}
        tool.signal()
        assert tool.wait(30) == 0, tool.lines
    finally:
        tool.stop()
        if session is not None:
            session.close()


def test_busy_websocket_port_is_one_line_and_exit_2(tmp_path) -> None:
    import socket

    port = free_tcp_port()
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))
        s.listen(1)
        tool = start_tool("record", "--out", str(tmp_path / "x.mcap"), "--foxglove-ws", str(port))
        try:
            assert tool.wait(30) == 2
        finally:
            tool.stop()
    assert len(tool.lines) == 1 and "cannot serve Foxglove WebSocket on 127.0.0.1" in tool.lines[0], (
        tool.lines
    )
    assert not (tmp_path / "x.mcap").exists()
