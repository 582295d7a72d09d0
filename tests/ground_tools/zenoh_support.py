"""Shared parts of the ground-tools tests: realistic payloads of one short flight, free ports, Zenoh peers on
127.0.0.1 with multicast scouting off, and a ground-tools subprocess that is always stopped."""

from __future__ import annotations

import base64
import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from companion.bridge.payloads import (
    EVENT_SCHEMA,
    MAP_SCHEMA,
    PLAN_SCHEMA,
    POSE_SCHEMA,
    STATUS_SCHEMA,
    encode,
    keys,
)
from ground_tools.zenoh_session import ZenohOptions, build_config

REPO = Path(__file__).resolve().parents[2]
RES_M = 0.125
ORIGIN_M = (1.0, -2.0)
ANCHOR = {"lat_deg": 19.5, "lon_deg": -99.1, "alt_msl_m": 2240.0, "heading_deg": 0.0, "anchor_m": [1.0, -2.0]}
ALT_M = 2.0


_RECENT_PORTS: deque[int] = deque(maxlen=64)  # the ports free_tcp_port gave out last


def free_tcp_port() -> int:
    """A TCP port in 17000-17999 free on 127.0.0.1 right now, and none of the last 64 this process was
    given (a test that asks for several gets distinct ones)."""
    rng = random.Random(os.getpid() ^ time.monotonic_ns())
    for _ in range(200):
        port = rng.randint(17000, 17999)
        if port in _RECENT_PORTS:
            continue
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
        _RECENT_PORTS.append(port)
        return port
    raise RuntimeError("no free TCP port in 17000-17999")


def open_peer(*, listen: tuple[str, ...] = (), connect: tuple[str, ...] = ()):
    import zenoh

    return zenoh.open(build_config(ZenohOptions(listen=listen, connect=connect)))


def wait_matching(pub, timeout_s: float = 10.0) -> None:
    """Until ``pub`` has a matching subscriber (the route to the recorder is up)."""
    deadline = time.monotonic() + timeout_s
    while not pub.matching_status.matching:
        if time.monotonic() > deadline:
            raise TimeoutError("no subscriber matched the publisher")
        time.sleep(0.02)


# -- a short flight ---------------------------------------------------------------------------------------
def test_map() -> np.ndarray:
    """uint8 (24, 40) image: 255 free, 0 walls on the border and a block in the middle, 127 a corner."""
    img = np.full((24, 40), 255, np.uint8)
    img[0, :] = img[-1, :] = 0
    img[:, 0] = img[:, -1] = 0
    img[8:16, 16:24] = 0  # the block the plan goes around
    img[1:3, 36:39] = 127
    return img


test_map.__test__ = False  # type: ignore[attr-defined]  # not a pytest test

PATH_PX = [(4, 12), (12, 4), (28, 4), (35, 12)]


def px_to_m(px: list[tuple[float, float]], rows: int = 24) -> list[list[float]]:
    return [[ORIGIN_M[0] + (x + 0.5) * RES_M, ORIGIN_M[1] + (rows - 0.5 - y) * RES_M] for x, y in px]


def map_payload(vid: str = "sim1") -> bytes:
    img = test_map()
    ok, png = cv2.imencode(".png", img)
    assert ok
    return encode(
        MAP_SCHEMA,
        vid,
        {
            "map_id": "abc123",
            "name": "test.png",
            "width_px": img.shape[1],
            "height_px": img.shape[0],
            "resolution_m": RES_M,
            "origin_m": list(ORIGIN_M),
            "anchor": ANCHOR,
            "image_png_b64": base64.b64encode(png.tobytes()).decode(),
        },
    )


def plan_payload(vid: str = "sim1", plan_id: int = 1) -> bytes:
    path_m = px_to_m(PATH_PX)
    return encode(
        PLAN_SCHEMA,
        vid,
        {
            "plan_id": plan_id,
            "map_id": "abc123",
            "method": "skelunet",
            "model": None,
            "start_px": list(PATH_PX[0]),
            "goal_px": list(PATH_PX[-1]),
            "path_px": [list(p) for p in PATH_PX],
            "path_m": path_m,
            "path_geo": [[19.5, -99.1]] * len(PATH_PX),
            "waypoints_px": [list(p) for p in PATH_PX],
            "waypoints_m": path_m,
            "waypoints_geo": [[19.5, -99.1]] * len(PATH_PX),
            "length_m": 5.0,
            "alt_rel_m": ALT_M,
            "speed_m_s": 1.0,
            "roadmap": {"vertices": 10, "edges": 20, "method_id": "skelunet"},
            "timings_ms": {"build": 1.0, "plan": 1.0, "simplify": 0.1, "upload": 5.0},
        },
    )


def flown_px(n: int, offset_px: float = 0.0) -> np.ndarray:
    """(n, 2) points along PATH_PX, shifted ``offset_px`` cells down the image (a cross-track error)."""
    path = np.asarray(PATH_PX, float)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.linspace(0, seg.sum(), n)
    cum = np.concatenate([[0], np.cumsum(seg)])
    pts = np.stack([np.interp(s, cum, path[:, 0]), np.interp(s, cum, path[:, 1])], axis=1)
    pts[:, 1] += offset_px
    return pts


def pose_payload(vid: str, xy_px: tuple[float, float], alt_rel_m: float, t_s: float) -> bytes:
    ((x_m, y_m),) = px_to_m([xy_px])
    return encode(
        POSE_SCHEMA,
        vid,
        {
            "t_boot_s": t_s,
            "rx_wall_s": 1.7e9 + t_s,
            "lat_deg": 19.5 + y_m * 9e-6,
            "lon_deg": -99.1 + x_m * 9.5e-6,
            "alt_msl_m": 2240.0 + alt_rel_m,
            "alt_rel_m": alt_rel_m,
            "pos_ned_m": [y_m, x_m, -alt_rel_m],
            "pos_map_m": [x_m, y_m],
            "pos_px": [float(xy_px[0]), float(xy_px[1])],
            "vel_ned_m_s": [0.0, 1.0, 0.0],
            "roll_rad": 0.0,
            "pitch_rad": 0.0,
            "yaw_rad": 1.5707963,
            "quat_wxyz": [0.70710678, 0.0, 0.0, 0.70710678],
            "heading_deg": 90.0,
        },
    )


def status_payload(vid: str, *, armed: bool, seq: int = 0, state: str = "active", t_s: float = 0.0) -> bytes:
    return encode(
        STATUS_SCHEMA,
        vid,
        {
            "t_wall_s": 1.7e9 + t_s,
            "armed": armed,
            "mode": "AUTO" if armed else "GUIDED",
            "custom_mode": 3 if armed else 4,
            "system_status": 4 if armed else 3,
            "battery_v": 12.4,
            "battery_remaining_pct": 87,
            "mission": {"seq": seq, "total": len(PATH_PX), "state": state},
            "link": {
                "connected": True,
                "last_heartbeat_age_s": 0.4,
                "packets_received": 1000,
                "packets_lost": 10,
                "packet_loss_pct": 1.0,
                "reconnects": 0,
            },
        },
    )


def event_payload(vid: str, kind: str, message: str, t_s: float = 0.0, **more) -> bytes:
    return encode(EVENT_SCHEMA, vid, {"kind": kind, "message": message, "t_wall_s": 1.7e9 + t_s, **more})


def flight_samples(
    vid: str = "sim1", *, n_air: int = 40, offset_px: float = 0.0, dt_s: float = 0.1
) -> list[tuple[str, bytes]]:
    """(key, payload) of one flight: map, plan, 3 poses on the ground, ``n_air`` airborne poses along the
    plan, 3 on the ground again, with statuses and events in between."""
    k = keys(vid)
    out: list[tuple[str, bytes]] = [(k.map, map_payload(vid)), (k.plan, plan_payload(vid))]
    out.append((k.status, status_payload(vid, armed=True, t_s=0.0)))
    out.append((k.events, event_payload(vid, "takeoff", "taking off")))
    t = 0.0
    start = PATH_PX[0]
    for _ in range(3):
        out.append((k.pose, pose_payload(vid, start, 0.1, t)))
        t += dt_s
    for i, p in enumerate(flown_px(n_air, offset_px)):
        out.append((k.pose, pose_payload(vid, (float(p[0]), float(p[1])), ALT_M, t)))
        t += dt_s
        if i % 10 == 0:
            out.append((k.status, status_payload(vid, armed=True, seq=1 + i * 3 // n_air, t_s=t)))
    end = PATH_PX[-1]
    out.append((k.events, event_payload(vid, "mission_done", "done", t, flight_time_s=t, distance_m=5.0)))
    for _ in range(3):
        out.append((k.pose, pose_payload(vid, end, 0.1, t)))
        t += dt_s
    out.append((k.status, status_payload(vid, armed=False, seq=4, state="complete", t_s=t)))
    return out


# -- a ground-tools subprocess ----------------------------------------------------------------------------
@dataclass
class Tool:
    """``python -m ground_tools ARGS`` with stderr collected on a thread; ``stop`` always ends it."""

    proc: subprocess.Popen
    lines: list[str] = field(default_factory=list)
    pumps: list[threading.Thread] = field(default_factory=list)
    out_lines: list[str] = field(default_factory=list)

    @property
    def stdout(self) -> str:
        return "\n".join(self.out_lines)

    def wait_line(self, needle: str, timeout_s: float = 20.0) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in list(self.lines):
                if needle in line:
                    return line
            if self.proc.poll() is not None and not any(needle in x for x in self.lines):
                time.sleep(0.2)  # let the reader thread catch the last lines
                if not any(needle in x for x in self.lines):
                    raise AssertionError(f"exited {self.proc.returncode} without {needle!r}: {self.lines}")
            time.sleep(0.02)
        raise TimeoutError(f"no {needle!r} in {timeout_s} s: {self.lines}")

    def signal(self, signum: int = signal.SIGTERM) -> None:
        self.proc.send_signal(signum)

    def wait(self, timeout_s: float = 30.0) -> int:
        rc = self.proc.wait(timeout=timeout_s)
        for t in self.pumps:
            t.join(timeout=5)
        return int(rc)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)


def start_tool(*args: str, cwd: Path | None = None) -> Tool:
    cmd = [sys.executable, "-m", "ground_tools", *args]
    proc = subprocess.Popen(
        cmd,
        cwd=str(cwd or REPO),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1", "COLUMNS": "160"},
    )
    tool = Tool(proc)

    def pump(stream, into: list[str]) -> None:
        for line in stream:
            into.append(line.rstrip("\n"))

    for stream, into in ((proc.stderr, tool.lines), (proc.stdout, tool.out_lines)):
        t = threading.Thread(target=pump, args=(stream, into), daemon=True)
        t.start()
        tool.pumps.append(t)
    return tool
