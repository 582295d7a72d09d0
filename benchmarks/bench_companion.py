"""The companion daemon's speed: start → mission uploaded, upload against MAVSDK, telemetry bridge latency.

Three tables, every figure measured in this run on this machine:

1. **Start → mission uploaded** on the bundled map and goal (configs/companion.toml), by stage: map load +
   roadmap build, plan, simplification, upload + verify (download) to ``vehicle_sim``; medians of N runs.
2. **Mission upload, 10 / 100 / 500 waypoints**: the companion's ``MissionClient.upload`` against MAVSDK's
   ``mission_raw.upload_mission``, both to one ``vehicle_sim`` (two links), alternating; medians and the
   ratio companion / MAVSDK (< 1: the companion is faster).
3. **Telemetry latency**: a vehicle stand-in sends GLOBAL_POSITION_INT over UDP at 50 Hz; the companion's
   link + bridge publishes ``skelnav.pose`` on Zenoh; a subscriber (another Zenoh session over TCP on
   127.0.0.1) stamps the arrival. Latency = arrival − send, wall clock of this one machine; median and p99.

Usage: ``python benchmarks/bench_companion.py [--runs 5] [--latency-samples 500]``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402

from companion.bridge.payloads import Keys  # noqa: E402
from companion.bridge.session import open_session, zenoh_config  # noqa: E402
from companion.bridge.telemetry import TelemetryBridge  # noqa: E402
from companion.daemon.config import DEFAULT_CONFIG, load_config  # noqa: E402
from companion.daemon.daemon import prepare_planner  # noqa: E402
from companion.daemon.planning import MissionShape, plan_mission  # noqa: E402
from companion.mavlink.geodesy import MapAnchor  # noqa: E402
from companion.mavlink.link import MavLink  # noqa: E402
from companion.mavlink.mission_client import MissionClient  # noqa: E402
from companion.mavlink.mission_items import path_mission  # noqa: E402
from companion.mavlink.vehicle import Vehicle  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def _port(kind: int = socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _sim(*ports: int) -> subprocess.Popen:
    args = [sys.executable, "-m", "vehicle_sim", "--speedup", "1"]
    for p in ports:
        args += ["--mavlink", f"udpout:127.0.0.1:{p}"]
    return subprocess.Popen(args, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _stop(proc: subprocess.Popen) -> None:
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(10)


def _med(xs: list[float]) -> float:
    return statistics.median(xs)


# -- 1 ---------------------------------------------------------------------------------------------------
def bench_start_to_upload(runs: int) -> dict[str, float]:
    cfg = load_config(DEFAULT_CONFIG)
    port = _port()
    sim = _sim(port)
    link = MavLink(f"udpin:127.0.0.1:{port}")
    try:
        link.wait_heartbeat(20)
        home = Vehicle(link).home(10).as_tuple()
        stages: dict[str, list[float]] = {}
        for _ in range(runs):
            t0 = time.perf_counter()
            grid, planner, _ = prepare_planner(cfg)
            t1 = time.perf_counter()
            assert cfg.placement.home_px is not None and cfg.mission.goal_px is not None
            start = grid.px_to_cell(*cfg.placement.home_px)
            goal = grid.px_to_cell(*cfg.mission.goal_px)
            here = grid.px_to_world(np.array([[start[1], start[0]]], dtype=float))[0]
            anchor = MapAnchor(*home, 0.0, (float(here[0]), float(here[1])))
            m = cfg.mission
            shape = MissionShape(m.alt_rel_m, m.speed_m_s, m.end, robot_radius_m=cfg.planner.radius_m())
            plan = plan_mission(planner, grid, anchor, start, goal, shape=shape, home_geo=home)
            t2 = time.perf_counter()
            client = MissionClient(link)
            client.upload(plan.items)
            t3 = time.perf_counter()
            client.verify(plan.items)
            t4 = time.perf_counter()
            for k, v in (
                ("map load + roadmap build", (t1 - t0) * 1e3),
                ("plan", plan.timings_ms["plan"]),
                ("simplification", plan.timings_ms["simplify"]),
                ("upload", (t3 - t2) * 1e3),
                ("verify (download)", (t4 - t3) * 1e3),
                ("start → mission uploaded", (t3 - t0) * 1e3),
            ):
                stages.setdefault(k, []).append(v)
        print(f"\n1. start → mission uploaded, bundled map ({len(plan.path_rc)} path points → "
              f"{len(plan.waypoints_rc)} waypoints, {len(plan.items)} items), median of {runs}")  # fmt: skip
        print("| stage | median ms |\n|---|---|")
        out = {}
        for k, v in stages.items():
            out[k] = _med(v)
            print(f"| {k} | {out[k]:.1f} |")
        return out
    finally:
        link.close()
        _stop(sim)


# -- 2 ---------------------------------------------------------------------------------------------------
def _items(home: tuple[float, float, float], n: int) -> list:
    anchor = MapAnchor(*home)
    wps = anchor.map_to_geodetic(np.array([[float(i % 50), float(i // 50)] for i in range(n)]))
    return path_mission([tuple(w) for w in wps], home_geo=home, alt_rel_m=5.0, speed_m_s=2.0, end="none")


async def _mavsdk_uploads(port: int, missions: list[list]) -> dict[int, list[float]]:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.plugins.mission_raw import MissionItem

    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    out: dict[int, list[float]] = {}
    async with Mavsdk(cfg) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=20.0)
        raw = MissionRawAsync(system)
        for items in missions:
            conv = [
                MissionItem(it.seq, it.frame, it.command, it.current, it.autocontinue, it.param1, it.param2,
                            it.param3, it.param4, it.x_int, it.y_int, it.alt_m, 0)
                for it in items
            ]  # fmt: skip
            t = time.perf_counter()
            await raw.upload_mission(conv)
            out.setdefault(len(items), []).append((time.perf_counter() - t) * 1e3)
    return out


def bench_upload(reps: int, sizes: tuple[int, ...] = (10, 100, 500)) -> dict[int, tuple[float, float]]:
    p_companion, p_mavsdk = _port(), _port()
    sim = _sim(p_companion, p_mavsdk)
    link = MavLink(f"udpin:127.0.0.1:{p_companion}")
    try:
        link.wait_heartbeat(20)
        home = Vehicle(link).home(10).as_tuple()
        missions = [_items(home, n - 3) for n in sizes]  # home + takeoff + speed + waypoints = n items
        client = MissionClient(link)
        ours: dict[int, list[float]] = {}
        theirs: dict[int, list[float]] = {}
        for _ in range(reps):
            for items in missions:
                t = time.perf_counter()
                client.upload(items)
                ours.setdefault(len(items), []).append((time.perf_counter() - t) * 1e3)
            got = asyncio.run(_mavsdk_uploads(p_mavsdk, missions))
            for k, v in got.items():
                theirs.setdefault(k, []).extend(v)
        print(f"\n2. mission upload to vehicle_sim (speedup 1), median of {reps} (< 1×: companion faster)")
        print("| items | companion ms | MAVSDK mission_raw ms | companion / MAVSDK |\n|---|---|---|---|")
        out = {}
        for n in sorted(ours):
            a, b = _med(ours[n]), _med(theirs[n])
            out[n] = (a, b)
            print(f"| {n} | {a:.1f} | {b:.1f} | {a / b:.2f}× |")
        return out
    finally:
        link.close()
        _stop(sim)


# -- 3 ---------------------------------------------------------------------------------------------------
def bench_latency(samples: int, rate_hz: float = 50.0) -> tuple[float, float]:
    mav_port, z_port = _port(), _port(socket.SOCK_STREAM)
    session = open_session(zenoh_config(mode="peer", listen=(f"tcp/127.0.0.1:{z_port}",)))
    sub_session = open_session(zenoh_config(mode="peer", connect=(f"tcp/127.0.0.1:{z_port}",)))
    arrivals: dict[int, float] = {}

    def on_pose(s) -> None:
        t = time.time()
        arrivals[int(round(json.loads(s.payload.to_bytes())["t_boot_s"] * 1e3))] = t

    sub = sub_session.declare_subscriber(Keys("bench").pose, on_pose)
    link = MavLink(f"udpin:127.0.0.1:{mav_port}")
    bridge = TelemetryBridge(link, session, Keys("bench"))
    vehicle = mavutil.mavlink_connection(f"udpout:127.0.0.1:{mav_port}", source_system=1, source_component=1)
    sent: dict[int, float] = {}
    try:
        for _ in range(20):  # the companion learns the vehicle from its heartbeat
            vehicle.mav.heartbeat_send(2, 3, 0, 0, 4)
            if link.target_system is not None:
                break
            time.sleep(0.1)
        time.sleep(0.5)
        period = 1.0 / rate_hz
        for i in range(1, samples + 1):
            ms = 1000 + i
            sent[ms] = time.time()
            vehicle.mav.global_position_int_send(ms, -353632610, 1491652300, 584000, 0, 0, 0, 0, 0)
            if i % int(rate_hz) == 0:
                vehicle.mav.heartbeat_send(2, 3, 0, 0, 4)
            time.sleep(period)
        time.sleep(0.5)
    finally:
        bridge.close()
        link.close()
        sub.undeclare()
        sub_session.close()
        session.close()
        vehicle.close()
    lat = sorted((arrivals[k] - sent[k]) * 1e3 for k in sent if k in arrivals)
    if not lat:
        raise RuntimeError("no pose sample arrived")
    med, p99 = float(np.median(lat)), float(np.percentile(lat, 99))
    print(f"\n3. telemetry: GLOBAL_POSITION_INT (UDP) → skelnav.pose (Zenoh TCP, 127.0.0.1), {len(lat)} of "
          f"{samples} samples at {rate_hz:g} Hz")  # fmt: skip
    print(f"| median ms | p99 ms | max ms |\n|---|---|---|\n| {med:.3f} | {p99:.3f} | {lat[-1]:.3f} |")
    return med, p99


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="repetitions of tables 1 and 2")
    ap.add_argument("--latency-samples", type=int, default=500)
    args = ap.parse_args(argv)
    cpu = next(
        (ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")), "?"
    )
    print(f"bench_companion on {cpu}, {os.cpu_count()} cores")
    bench_start_to_upload(args.runs)
    bench_upload(max(1, args.runs // 2 + 1))
    med, p99 = bench_latency(args.latency_samples)
    print(f"\naim: bridge p99 < 5 ms: {'met' if p99 < 5.0 else 'NOT met'} ({p99:.2f} ms)")
    return 0 if math.isfinite(med) else 1


if __name__ == "__main__":
    sys.exit(main())
