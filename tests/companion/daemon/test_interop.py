"""The companion daemon with other people's tools: goals put on Zenoh by a plain ``zenoh`` client in flight,
late-joining Zenoh ``get`` of the map and plan, and MAVProxy loading the ``upload --dry-run`` file.

Real processes throughout: ``vehicle_sim`` at ``--speedup 10``, ``python -m companion``, a Zenoh session on
127.0.0.1 with explicit endpoints and multicast scouting off, MAVProxy on the simulator's TCP link.
"""

from __future__ import annotations

import json
import math
import signal
import socket
import sys
import time
from pathlib import Path

import pytest

from companion.mavlink.wpl import read_wpl
from tests.companion.daemon.support import (
    DEFAULT_HOME_PX,
    DEFAULT_MAP,
    DaemonProcess,
    Sample,
    ZenohCollector,
    local_port,
    start_sim,
    unique_id,
    wait_until,
    write_config,
    zenoh_port,
)
from tests.vehicle_sim.test_mavproxy import MAVPROXY, Console

SPEEDUP = "10"
VID = unique_id("interop")
NEW_GOAL_PX = (95, 45)  # the room on the right of the bundled map: off the first path
OBSTACLE_PX = (1, 1)  # the map's outer wall


def _tcp_open(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), timeout=1.0).close()
        return True
    except OSError:
        return False


def _goal(px: tuple[int, int]) -> bytes:
    """A ``skelnav.goal`` as docs/zenoh.md writes it, built without the companion's code."""
    return json.dumps(
        {"schema": "skelnav.goal", "version": 1, "vehicle_id": VID, "goal_px": list(px)}
    ).encode()


def _plans(zen: ZenohCollector) -> list[dict]:
    return [s.body for s in zen.snapshot() if s.key == f"skelnav/{VID}/plan"]


def _poses(zen: ZenohCollector, since: float = 0.0) -> list[Sample]:
    key = f"skelnav/{VID}/telemetry/pose"
    return [s for s in zen.snapshot() if s.key == key and s.t_wall_s >= since]


def _away_px(zen: ZenohCollector) -> float:
    """How far the vehicle's latest pose is from its home cell, in cells (0 before any pose)."""
    poses = _poses(zen)
    if not poses or poses[-1].body["pos_px"] is None:
        return 0.0
    return math.dist(poses[-1].body["pos_px"], DEFAULT_HOME_PX)


def test_goals_over_zenoh_in_flight_replan_without_landing(tmp_path: Path) -> None:
    cport, zport, dport = local_port(), zenoh_port(), zenoh_port()
    endpoint, daemon_endpoint = f"tcp/127.0.0.1:{zport}", f"tcp/127.0.0.1:{dport}"
    zen = ZenohCollector(listen=(endpoint,))
    sim = start_sim("--mavlink", f"udpout:127.0.0.1:{cport}", "--speedup", SPEEDUP)
    cfg = write_config(
        tmp_path / "c.toml",
        url=f"udpin:127.0.0.1:{cport}",
        vehicle_id=VID,
        zenoh={"mode": "peer", "connect": [endpoint], "listen": [daemon_endpoint]},
        mission={"speed_m_s": 0.3},
    )
    d = DaemonProcess("run", "--config", str(cfg))  # no --once: it serves goals until stopped
    late = None
    try:
        zen.wait_event(VID, "takeoff", 60.0)
        wait_until(lambda: _away_px(zen) > 30.0, 30.0, "the vehicle 30 cells from home")
        # a goal in an obstacle: refused, and the vehicle keeps its mission
        zen.put(f"skelnav/{VID}/goal", _goal(OBSTACLE_PX))
        refused = zen.wait_event(VID, "goal_refused", 10.0)
        assert refused["goal"] == {"goal_px": list(OBSTACLE_PX)}
        assert "obstacle" in refused["message"]
        assert len(_plans(zen)) == 1 and zen.kinds(VID).count("upload_done") == 1
        # a reachable goal: replanned from where the vehicle is, uploaded, flown on without landing
        t_goal = time.time()
        zen.put(f"skelnav/{VID}/goal", _goal(NEW_GOAL_PX))
        accepted = zen.wait_event(VID, "goal_accepted", 10.0)
        plan2 = zen.wait_for(
            lambda s: s.key == f"skelnav/{VID}/plan" and s.body["plan_id"] == 2, 10.0, "plan 2"
        ).body
        assert plan2["goal_px"] == list(NEW_GOAL_PX)
        plan1 = _plans(zen)[0]
        assert plan1["plan_id"] == 1 and plan1["start_px"] == [13, 53]
        assert math.dist(plan2["start_px"], plan1["start_px"]) > 20.0, (plan2, _poses(zen, t_goal)[:3])
        # the new mission starts where the vehicle was when the goal was accepted
        near = min(_poses(zen, t_goal), key=lambda s: abs(s.t_wall_s - accepted["t_wall_s"]))
        x0, y0 = plan2["waypoints_m"][0]
        xv, yv = near.body["pos_map_m"]
        assert math.hypot(x0 - xv, y0 - yv) < 1.5, (plan2["waypoints_m"][0], near.body["pos_map_m"])
        done = zen.wait_event(VID, "mission_done", 60.0)
        kinds = zen.kinds(VID)
        assert kinds.count("mission_done") == 1 and kinds.count("takeoff") == 1, kinds  # no second flight
        assert kinds.count("upload_done") == 2
        # airborne from the goal until the new mission's last waypoint; then it landed at the new goal
        flown = [s.body for s in _poses(zen, t_goal) if s.t_wall_s <= done["t_wall_s"]]
        i_land = max(i for i, p in enumerate(flown) if p["alt_rel_m"] > 1.5)
        assert i_land > 10 and all(p["alt_rel_m"] > 1.5 for p in flown[:i_land]), "it landed in between"
        last = flown[-1]
        assert last["alt_rel_m"] < 0.3
        assert math.hypot(last["pos_px"][0] - NEW_GOAL_PX[0], last["pos_px"][1] - NEW_GOAL_PX[1]) < 8.0
        # a ground tool that joins late (on the daemon's listen endpoint) gets the current map and plan
        late = ZenohCollector(connect=(daemon_endpoint,), key_expr=f"skelnav/{VID}/nothing")
        maps = wait_until(lambda: late.get(f"skelnav/{VID}/map"), 10.0, "the map by get")
        plans = late.get(f"skelnav/{VID}/plan")
        assert [k for k, _ in maps] == [f"skelnav/{VID}/map"] and [k for k, _ in plans] == [
            f"skelnav/{VID}/plan"
        ]
        assert maps[0][1]["schema"] == "skelnav.map" and maps[0][1]["map_id"] == plan2["map_id"]
        assert maps[0][1]["width_px"] == 128 and maps[0][1]["image_png_b64"]
        assert plans[0][1]["plan_id"] == 2 and plans[0][1]["goal_px"] == list(NEW_GOAL_PX)
        d.send_signal(signal.SIGTERM)
        assert d.wait(20.0) == 0, d.stderr
        assert "Traceback" not in d.stderr
    finally:
        d.stop()
        if late is not None:
            late.close()
        sim.stop()
        zen.close()


# -- MAVProxy loads the dry-run file ----------------------------------------------------------------------
ANCHOR = (-35.3640, 149.1640)
START_PX, GOAL_PX = (13, 53), (77, 120)


def _start_geodetic() -> tuple[float, float]:
    """Where ``upload --dry-run --anchor`` puts home: the start cell's centre on the anchored map."""
    import numpy as np

    from companion.maps.io import load_map
    from companion.mavlink.geodesy import MapAnchor

    grid = load_map(DEFAULT_MAP)
    anchor = MapAnchor(ANCHOR[0], ANCHOR[1], 0.0, 0.0, (0.0, 0.0))
    r, c = grid.px_to_cell(*START_PX)
    lat, lon = anchor.map_to_geodetic(grid.px_to_world(np.array([[c, r]], dtype=float)))[0]
    return float(lat), float(lon)


def _download(port: int) -> list:
    from companion.mavlink.link import MavLink
    from companion.mavlink.mission_client import MissionClient

    link = MavLink(f"udpin:127.0.0.1:{port}")
    try:
        link.wait_heartbeat(15.0)
        return MissionClient(link).download()
    finally:
        link.close()


def _upload_cli(*args: str) -> DaemonProcess:
    return DaemonProcess(
        "upload", "--map", str(DEFAULT_MAP), "--start", "{},{}".format(*START_PX),
        "--goal", "{},{}".format(*GOAL_PX), "--anchor", "{},{}".format(*ANCHOR), *args,
    )  # fmt: skip


@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed")
def test_mavproxy_loads_the_dry_run_file_as_the_direct_upload(tmp_path: Path) -> None:
    wpl = tmp_path / "plan.waypoints"
    dry = _upload_cli("--dry-run", str(wpl))
    assert dry.wait(60.0) == 0, dry.stderr
    assert wpl.read_text().splitlines()[0] == "QGC WPL 110"
    from_file = read_wpl(wpl)
    n = len(from_file)
    assert n >= 5 and from_file[0].seq == 0 and from_file[0].frame == 0  # home, take-off, speed, ..., land
    # the vehicle's home where the file's home is: then every item, home included, must agree
    lat, lon = _start_geodetic()
    tport, uport = local_port(), local_port()
    sim = start_sim(
        "--mavlink", f"tcpin:127.0.0.1:{tport}", "--mavlink", f"udpout:127.0.0.1:{uport}",
        "--speedup", SPEEDUP, "--home-lat-deg", repr(lat), "--home-lon-deg", repr(lon), "--home-alt-m", "0",
    )  # fmt: skip
    con = None
    try:
        wait_until(lambda: _tcp_open(tport), 15.0, "the simulator's TCP link")
        assert MAVPROXY is not None
        con = Console(
            [sys.executable, MAVPROXY, f"--master=tcp:127.0.0.1:{tport}", f"--state-basedir={tmp_path}"],
            tmp_path,
        )
        con.expect(r"Detected vehicle 1:1", 30.0)
        assert _download(uport) == []  # a fresh vehicle: what comes next is MAVProxy's
        con.send(f"wp load {wpl}")
        con.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", 30.0)
        via_mavproxy = _download(uport)
        direct = _upload_cli("--mavlink", f"udpin:127.0.0.1:{uport}")
        assert direct.wait(60.0) == 0, direct.stderr
        assert any(f"uploaded and checked {n} items" in line for line in direct.out_lines), direct.out_lines
        via_companion = _download(uport)
    finally:
        if con is not None:  # SIGKILL by its PID: MAVProxy takes ~10 s to honour a SIGTERM
            con.proc.kill()
            con.proc.wait(timeout=10.0)
        sim.stop()
    assert len(via_mavproxy) == len(via_companion) == len(from_file)
    for a, b, f in zip(via_mavproxy, via_companion, from_file, strict=True):
        assert a.same_as(b), (a, b)
        assert a.same_as(f), (a, f)
