"""A whole mission on loopback: vehicle_sim, ``python -m companion run --once`` and a plain Zenoh subscriber
(written here with the zenoh package only, not the companion's code) that checks what the daemon publishes."""

from __future__ import annotations

import json
import math
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import zenoh

from companion.bridge.payloads import EVENT_KINDS
from tests.vehicle_sim.support import REPO, SimProcess, free_port

CONFIG = REPO / "configs" / "companion.toml"


def write_config(tmp_path: Path, *, mav_port: int, zenoh_port: int, extra: str = "") -> Path:
    """The bundled config on these ports; the daemon connects to a Zenoh peer listening on ``zenoh_port``."""
    text = CONFIG.read_text()
    text = text.replace("udpin:127.0.0.1:14550", f"udpin:127.0.0.1:{mav_port}")
    text = text.replace('listen = ["tcp/127.0.0.1:7447"]', "listen = []")
    text = text.replace("connect = []", f'connect = ["tcp/127.0.0.1:{zenoh_port}"]')
    text = text.replace('"../companion/', f'"{REPO}/companion/')
    p = tmp_path / "companion.toml"
    p.write_text(text + extra)
    return p


class Subscriber:
    """Every sample on skelnav/**, from a peer listening on ``endpoint`` (the daemon connects to it)."""

    def __init__(self, endpoint: str) -> None:
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps("peer"))
        conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        self.session = zenoh.open(conf)
        self.samples: list[tuple[str, dict, float]] = []
        self._lock = threading.Lock()
        self._sub = self.session.declare_subscriber("skelnav/**", self._on)

    def _on(self, s) -> None:
        with self._lock:
            self.samples.append((str(s.key_expr), json.loads(s.payload.to_bytes()), time.time()))

    def of(self, key: str) -> list[dict]:
        with self._lock:
            return [d for k, d, _ in self.samples if k == key]

    def close(self) -> None:
        self._sub.undeclare()
        self.session.close()


def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_mission_flies_to_the_goal_and_is_published(tmp_path: Path) -> None:
    mav_port, z_port = free_port(), _free_tcp_port()
    cfg = write_config(tmp_path, mav_port=mav_port, zenoh_port=z_port)
    sub = Subscriber(f"tcp/127.0.0.1:{z_port}")
    sim = SimProcess(["--mavlink", f"udpout:127.0.0.1:{mav_port}", "--speedup", "20"])
    daemon = subprocess.Popen(
        [sys.executable, "-m", "companion", "run", "--config", str(cfg), "--once"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        _, err = daemon.communicate(timeout=120)
        assert daemon.returncode == 0, err
        time.sleep(0.3)
        events = [e["kind"] for e in sub.of("skelnav/sim1/events")]
        assert set(events) <= set(EVENT_KINDS), events  # only the kinds docs/zenoh.md lists
        for kind in ("connected", "goal_accepted", "upload_done", "takeoff", "mission_done"):
            assert kind in events, (kind, events, err)
        assert events.index("upload_done") < events.index("takeoff") < events.index("mission_done")
        plans = sub.of("skelnav/sim1/plan")
        assert len(plans) == 1
        plan = plans[0]
        assert plan["schema"] == "skelnav.plan" and plan["version"] == 1 and plan["method"] == "skelunet"
        assert plan["goal_px"] == [77, 120] and plan["start_px"] == [13, 53]
        assert 2 <= len(plan["waypoints_px"]) < len(plan["path_px"])
        assert (
            plan["waypoints_px"][0] == plan["path_px"][0] and plan["waypoints_px"][-1] == plan["path_px"][-1]
        )
        poses = sub.of("skelnav/sim1/telemetry/pose")
        assert len(poses) > 50
        airborne = [p for p in poses if p["alt_rel_m"] > 1.0]
        assert airborne and max(p["alt_rel_m"] for p in airborne) < 2.6  # flew at the mission's 2 m
        goal_m = np.array(plan["path_m"][-1])
        closest = min(math.dist(p["pos_map_m"], goal_m) for p in airborne)
        assert closest < 0.6, closest  # reached the goal
        start_m = np.array(plan["path_m"][0])
        assert math.dist(poses[0]["pos_map_m"], start_m) < 0.3  # the map was placed with home on the start
        statuses = sub.of("skelnav/sim1/telemetry/status")
        assert any(s["armed"] and s["mode"] == "AUTO" for s in statuses)
        assert all(st["link"]["connected"] and st["link"]["packets_received"] > 0 for st in statuses[1:])
        done = next(e for e in sub.of("skelnav/sim1/events") if e["kind"] == "mission_done")
        assert 0.8 * plan["length_m"] < done["distance_m"] < 1.5 * plan["length_m"]
    finally:
        if daemon.poll() is None:
            daemon.kill()
            daemon.wait(10)
        sub.close()
        sim.stop()
