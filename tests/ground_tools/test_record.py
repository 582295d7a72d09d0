"""The recorder as a subprocess with real Zenoh peers on 127.0.0.1; the MCAP read back with the ``mcap``
package's reader (not the writer that wrote it)."""

from __future__ import annotations

import base64
import json
import signal
import time
from collections import Counter

import numpy as np
import pytest
from mcap.reader import make_reader

from companion.bridge.payloads import keys
from tests.ground_tools.zenoh_support import (
    flight_samples,
    free_tcp_port,
    map_payload,
    open_peer,
    plan_payload,
    pose_payload,
    start_tool,
    test_map,
    wait_matching,
)

zenoh = pytest.importorskip("zenoh")


def read_mcap(path) -> list[tuple[str, str, str, str, int, bytes]]:
    """(topic, schema name, schema encoding, message encoding, log time, data) of every message."""
    with open(path, "rb") as f:
        return [
            (ch.topic, sch.name, sch.encoding, ch.message_encoding, m.log_time, m.data)
            for sch, ch, m in make_reader(f).iter_messages()
        ]


def publish(session, samples: list[tuple[str, bytes]]) -> Counter[str]:
    pubs = {}
    for key, _ in samples:
        if key not in pubs:
            pubs[key] = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    for pub in pubs.values():
        wait_matching(pub)
    sent: Counter[str] = Counter()
    for key, data in samples:
        pubs[key].put(data)
        sent[key] += 1
    return sent


@pytest.mark.parametrize("stop_signal", [signal.SIGTERM, signal.SIGINT])
def test_signal_stops_the_recorder_and_every_sample_is_in_the_file(tmp_path, stop_signal) -> None:
    port = free_tcp_port()
    out = tmp_path / "run.mcap"
    tool = start_tool("record", "--zenoh-listen", f"tcp/127.0.0.1:{port}", "--out", str(out))
    session = None
    try:
        tool.wait_line("recording skelnav/**")
        session = open_peer(connect=(f"tcp/127.0.0.1:{port}",))
        samples = flight_samples(n_air=200)
        sent = publish(session, samples)
        time.sleep(0.3)  # on loopback the last put arrives within milliseconds
        tool.signal(stop_signal)  # the recorder's PID, not a name
        assert tool.wait(30) == 0, tool.lines
    finally:
        tool.stop()
        if session is not None:
            session.close()
    msgs = read_mcap(out)
    got = Counter(t for t, *_ in msgs if t.startswith("skelnav/"))
    assert got == sent and sum(sent.values()) == len(samples) == 232
    # the raw channels carry the payload bytes as sent, in order, with the payload's schema name
    poses = [m for m in msgs if m[0] == keys("sim1").pose]
    assert [m[5] for m in poses] == [d for k, d in samples if k == keys("sim1").pose]
    assert {(m[1], m[2], m[3]) for m in poses} == {("skelnav.pose", "jsonschema", "json")}
    log_times = [m[4] for m in msgs if m[0].startswith("skelnav/")]
    assert log_times == sorted(log_times) and abs(log_times[0] / 1e9 - time.time()) < 120
    summary = tool.lines[-1]
    assert summary.startswith("recorded 232 samples") and "skelnav/sim1/telemetry/pose 206" in summary
    # Foxglove's well-known schemas, JSON encoded
    schemas = {t: (name, enc, menc) for t, name, enc, menc, _, _ in msgs}
    for topic, name in [
        ("/skelnav/sim1/map_grid", "foxglove.Grid"),
        ("/skelnav/sim1/plan_scene", "foxglove.SceneUpdate"),
        ("/skelnav/sim1/trajectory_scene", "foxglove.SceneUpdate"),
        ("/skelnav/sim1/pose_in_map", "foxglove.PoseInFrame"),
        ("/skelnav/sim1/location_fix", "foxglove.LocationFix"),
        ("/tf", "foxglove.FrameTransform"),
    ]:
        assert schemas[topic] == (name, "jsonschema", "json"), topic
    fg = Counter(t for t, *_ in msgs if t.startswith("/"))
    assert fg["/skelnav/sim1/pose_in_map"] == fg["/skelnav/sim1/location_fix"] == 206
    (grid,) = [json.loads(m[5]) for m in msgs if m[0] == "/skelnav/sim1/map_grid"]
    cells = np.frombuffer(base64.b64decode(grid["data"]), np.uint8).reshape(24, 40, 5)
    assert np.array_equal(cells[::-1, :, 4], test_map())  # the grid's first row is the image's bottom row
    tfs = [json.loads(m[5]) for m in msgs if m[0] == "/tf"]
    assert {(t["parent_frame_id"], t["child_frame_id"]) for t in tfs} == {
        ("world", "map"),
        ("map", "sim1/base_link"),
    }
    last_traj = [json.loads(m[5]) for m in msgs if m[0] == "/skelnav/sim1/trajectory_scene"][-1]
    (line,) = last_traj["entities"][0]["lines"]
    assert line["color"]["b"] > 0.9 and len(line["points"]) > 20  # flown, airborne points only
    assert all(p["z"] == pytest.approx(2.0) for p in line["points"])


def test_a_late_recorder_gets_map_and_plan_from_the_queryable(tmp_path) -> None:
    """The daemon's queryable answers ``skelnav/*/map`` and ``skelnav/*/plan``: a recorder started after
    they were published still records them."""
    port = free_tcp_port()
    daemon = open_peer(listen=(f"tcp/127.0.0.1:{port}",))
    k = keys("late1")
    answers = {k.map: map_payload("late1"), k.plan: plan_payload("late1", plan_id=7)}

    def reply(query) -> None:
        for key, data in answers.items():
            if zenoh.KeyExpr(key).intersects(query.key_expr):
                query.reply(key, data)

    qabl = daemon.declare_queryable("skelnav/late1/**", reply)
    out = tmp_path / "late.mcap"
    tool = start_tool(
        "record", "--zenoh-connect", f"tcp/127.0.0.1:{port}", "--out", str(out), "--duration", "3"
    )
    try:
        assert tool.wait(40) == 0, tool.lines
    finally:
        tool.stop()
        qabl.undeclare()
        daemon.close()
    msgs = read_mcap(out)
    got = Counter(t for t, *_ in msgs)
    assert got[k.map] == 1 and got[k.plan] == 1 and got["/skelnav/late1/map_grid"] == 1
    (plan,) = [json.loads(m[5]) for m in msgs if m[0] == k.plan]
    assert plan["plan_id"] == 7
    assert "recorded 2 samples" in tool.lines[-1]


def test_a_daemon_reached_after_the_start_is_asked_when_first_heard(tmp_path) -> None:
    """The recorder connects to an endpoint where nobody listens yet, so its start-up get finds nothing; the
    daemon comes up later and only publishes poses: the recorder asks that vehicle's map and plan itself."""
    port = free_tcp_port()
    out = tmp_path / "later.mcap"
    tool = start_tool("record", "--zenoh-connect", f"tcp/127.0.0.1:{port}", "--out", str(out))
    daemon = None
    k = keys("later1")
    try:
        tool.wait_line("recording")
        time.sleep(0.3)  # the start-up get has nobody to ask
        daemon = open_peer(listen=(f"tcp/127.0.0.1:{port}",))
        answers = {k.map: map_payload("later1"), k.plan: plan_payload("later1", plan_id=3)}

        def reply(query) -> None:
            for key, data in answers.items():
                if zenoh.KeyExpr(key).intersects(query.key_expr):
                    query.reply(key, data)

        qabl = daemon.declare_queryable("skelnav/later1/**", reply)
        pub = daemon.declare_publisher(k.pose)
        wait_matching(pub, 20)
        for i in range(10):
            pub.put(pose_payload("later1", (5.0 + i, 12.0), 2.0, i * 0.1))
            time.sleep(0.05)
        time.sleep(1.0)  # the get's answers
        tool.signal()
        assert tool.wait(30) == 0, tool.lines
        qabl.undeclare()
    finally:
        tool.stop()
        if daemon is not None:
            daemon.close()
    got = Counter(t for t, *_ in read_mcap(out))
    assert got[k.pose] == 10 and got[k.map] == 1 and got[k.plan] == 1 and got["/skelnav/later1/map_grid"] == 1


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--zenoh-connect", "127.0.0.1:7447"], "bad Zenoh endpoint '127.0.0.1:7447'"),
        (["--zenoh-listen", "tcp/"], "bad Zenoh endpoint"),
        (["--zenoh-connect", "tcp/not a host:1"], "bad Zenoh endpoint"),
        (["--zenoh-mode", "client", "--zenoh-listen", "tcp/127.0.0.1:1"], "needs a --zenoh-connect"),
        (["--zenoh-config", "/nonexistent/z.json5"], "config file not found"),
        (["--duration", "-1"], "--duration"),
        (["--foxglove-ws", "70000"], "--foxglove-ws"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(tmp_path, capsys, args, needle) -> None:
    from ground_tools.cli import main

    assert main(["record", "--out", str(tmp_path / "x.mcap"), *args]) == 2  # the command line, in-process
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and needle in err[0], err
    assert not (tmp_path / "x.mcap").exists()


def test_bad_endpoint_in_a_subprocess(tmp_path) -> None:
    tool = start_tool("record", "--out", str(tmp_path / "x.mcap"), "--zenoh-connect", "7447")
    try:
        assert tool.wait(30) == 2
    finally:
        tool.stop()
    assert tool.lines == [
        "error: bad Zenoh endpoint '7447': expected <protocol>/<address>, e.g. tcp/127.0.0.1:7447"
    ]


def test_output_file_errors(tmp_path) -> None:
    existing = tmp_path / "old.mcap"
    existing.write_bytes(b"keep me")
    for out, needle in [
        (existing, "exists (pass --overwrite"),
        (tmp_path / "no" / "x.mcap", "does not exist"),
    ]:
        tool = start_tool("record", "--out", str(out), "--duration", "1")
        try:
            assert tool.wait(30) == 2
        finally:
            tool.stop()
        assert len(tool.lines) == 1 and needle in tool.lines[0], tool.lines
    assert existing.read_bytes() == b"keep me"
