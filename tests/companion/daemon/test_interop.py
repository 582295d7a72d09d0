"""The companion daemon with other people's tools: goals put on Zenoh by a plain ``zenoh`` client in flight,
late-joining Zenoh ``get`` of the map and plan, and MAVProxy loading the ``upload --dry-run`` file.

Real processes throughout: ``vehicle_sim`` at ``--speedup 10``, ``python -m companion``, a Zenoh session on
127.0.0.1 with explicit endpoints and multicast scouting off, MAVProxy on the simulator's TCP link.
"""

from __future__ import annotations

import json
import math
import signal
import time
from pathlib import Path

from tests.companion.daemon.support import (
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

SPEEDUP = "10"
VID = unique_id("interop")
NEW_GOAL_PX = (95, 45)  # the room on the right of the bundled map: off the first path
OBSTACLE_PX = (1, 1)  # the map's outer wall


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
        wait_until(lambda: zen.kinds(VID).count("waypoint_reached") >= 3, 30.0, "three waypoints")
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
        assert plan2["start_px"] != plan1["start_px"]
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
