"""How far vehicle_sim strays from a mission's polyline at a corner, by speed, turn and acceptance radius.

Each row flies one mission over real MAVLink (``vehicle_sim`` at ``--speedup``, the companion's link and
mission client): take-off to 2 m, a 12 m leg north, then a 12 m leg turning by the angle, at one speed with
one acceptance radius. The deviation is the largest distance of a flown position (GLOBAL_POSITION_INT at
50 Hz of vehicle time) from the two-leg polyline, from the first waypoint until the last one is reached
and farther than 4 m from the last one (the stop at the end is not counted: a stop overshoots the point by
about the same as a 180° turn).
The table feeds the speed limits of ``companion.mavlink.tracking``.

Usage: ``python benchmarks/study_tracking.py [--speedup 20]``.
"""

from __future__ import annotations

import argparse
import math
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from companion.mavlink.geodesy import MapAnchor
from companion.mavlink.link import MavLink, mavlink
from companion.mavlink.mission_client import MissionClient
from companion.mavlink.mission_items import path_mission
from companion.mavlink.vehicle import GUIDED, Vehicle

REPO = Path(__file__).resolve().parents[1]
ALT_M = 2.0


def _port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((p - a) @ ab) / float(ab @ ab), 0.0, 1.0)
    return np.hypot(*(p - (a + t[:, None] * ab)).T)


def fly_corner(speed_m_s: float, turn_deg: float, radius_m: float, speedup: float) -> float:
    """The largest deviation (m) from the polyline of one corner flight."""
    port = _port()
    sim = subprocess.Popen(
        [sys.executable, "-m", "vehicle_sim", "--mavlink", f"udpout:127.0.0.1:{port}",
         "--speedup", str(speedup)],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    link = MavLink(f"udpin:127.0.0.1:{port}")
    try:
        link.wait_heartbeat(20)
        v = Vehicle(link)
        home = v.home(10).as_tuple()
        link.set_message_interval(mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 50.0)
        anchor = MapAnchor(*home)
        th = math.radians(turn_deg)
        pts_m = np.array([[0.0, 0.0], [0.0, 12.0], [12.0 * math.sin(th), 12.0 + 12.0 * math.cos(th)]])
        wps = anchor.map_to_geodetic(pts_m)
        items = path_mission([tuple(w) for w in wps], home_geo=home, alt_rel_m=ALT_M, speed_m_s=speed_m_s,
                             end="none", acceptance_radius_m=radius_m)  # fmt: skip
        MissionClient(link).upload(items)
        last = len(items) - 1
        track: list[tuple[float, float]] = []
        link.add_listener(
            lambda m: (
                track.append((m.lat / 1e7, m.lon / 1e7))
                if m.get_type() == "GLOBAL_POSITION_INT" and v.state.mission_seq >= 3
                else None
            )
        )
        v.set_mode(GUIDED)
        v.arm()
        v.takeoff(ALT_M, timeout_s=60)
        v.start_mission()
        v.wait_until(
            lambda s: s.last_reached >= last or s.mission_state == 5, 600 / speedup + 30, "the corner"
        )
        time.sleep(2.0 / speedup)
        xy = anchor.geodetic_to_map(np.array(track))
        xy = xy[np.hypot(*(xy - pts_m[2]).T) > 4.0]  # the corner, not the stop at the end of the last leg
        d = np.minimum(_seg_dist(xy, pts_m[0], pts_m[1]), _seg_dist(xy, pts_m[1], pts_m[2]))
        return float(d.max())
    finally:
        link.close()
        sim.terminate()
        sim.wait(10)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speedup", type=float, default=20.0)
    ap.add_argument("--speeds", type=float, nargs="+", default=[0.25, 0.5, 1.0, 2.0])
    ap.add_argument("--turns", type=float, nargs="+", default=[30.0, 60.0, 90.0, 135.0])
    ap.add_argument("--radii", type=float, nargs="+", default=[0.1, 1.0])
    args = ap.parse_args(argv)
    print("| acceptance radius m | speed m/s | " + " | ".join(f"turn {t:g}°" for t in args.turns) + " |")
    print("|---|---|" + "---|" * len(args.turns))
    for r in args.radii:
        for s in args.speeds:
            row = [fly_corner(s, t, r, args.speedup) for t in args.turns]
            print(f"| {r:g} | {s:g} | " + " | ".join(f"{d:.3f}" for d in row) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
