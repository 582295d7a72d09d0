"""vehicle_sim speed: simulated seconds per wall-clock second while flying a mission (target ≥ 20×).

Rows, all measured in this run on this machine, flying the same mission (take-off, a 40 m square at 5 m/s,
then RTL and landing):

* ``core``: the vehicle alone (autopilot, cascade at 500 Hz, 1 ms physics) — the ceiling;
* ``sim, 1 link``: the whole simulator, telemetry at the default rates to a real UDP receiver, as fast as
  it goes (the frame loop unpaced);
* ``sim, 3 links @ 50 Hz``: three UDP links, every stream at 50 Hz of simulated time;
* ``--speedup 20``: the simulator's own lockstep pacing asked for 20×; it must deliver 20.0×.

With ``--uploads N [N ...]`` it instead times mission uploads of N waypoints to ``python -m vehicle_sim`` (a
subprocess, speedup 1, UDP on loopback), by a pymavlink ground station (COUNT, then each ITEM as its
REQUEST arrives, waiting on the socket) and by MAVSDK's ``MissionRawAsync.upload_mission`` when ``mavsdk`` is
installed, against one autopilot frame (20 ms) per item (what a simulator that reads its inbox once per frame
costs).

Usage: ``python benchmarks/bench_sim.py [--sim-seconds 120] [--uploads 100 500]``.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import select
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from companion.mavlink.mission_client import encode_mission_item
from companion.mavlink.mission_items import (
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_FRAME_MISSION,
    ned_mission_item,
)
from companion.mavlink.mission_items import MissionItem as ItemIn
from vehicle_sim.autopilot import Mode
from vehicle_sim.config import SimConfig
from vehicle_sim.geo import DEFAULT_HOME, Home
from vehicle_sim.mission import Mission, MissionItem
from vehicle_sim.params import load_vehicle_params
from vehicle_sim.runtime import Simulation
from vehicle_sim.vehicle import AUTOPILOT_DT_S, Vehicle

TARGET = 20.0
HOME = (DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_m)


def _mission() -> Mission:
    """Take-off, three laps of a 40 m square at 10 m, RTL: built by the companion's mission code."""
    home = HOME
    pts = [(40, 0), (40, 40), (0, 40), (0, 0)] * 3
    items = [ned_mission_item(0, 0, 0, 10.0, home_geo=home, command=MAV_CMD_NAV_TAKEOFF, radius_m=1.0)]
    items += [
        ned_mission_item(i + 1, n, e, 10.0, home_geo=home, radius_m=1.0) for i, (n, e) in enumerate(pts)
    ]
    items.append(ItemIn(len(items), MAV_FRAME_MISSION, MAV_CMD_NAV_RETURN_TO_LAUNCH))
    fields = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4")
    return Mission(
        tuple(
            MissionItem(*(getattr(it, f) for f in fields), it.lat_deg, it.lon_deg, it.alt_m) for it in items
        )
    )


def _start(v: Vehicle) -> None:
    ap = v.autopilot
    ap.set_mission(_mission())
    ap.arm()
    ap.set_mode(Mode.AUTO)
    ap.mission_start()


class Receiver:
    """A real UDP sink on 127.0.0.1 that counts what arrives (its thread mostly waits in recv)."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.packets = 0
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.sock.recv(65535)
                self.packets += 1
            except TimeoutError:
                pass

    def close(self) -> None:
        self._stop.set()
        self._t.join()
        self.sock.close()


def bench_core(sim_s: float) -> tuple[float, float, int]:
    v = Vehicle(load_vehicle_params(), _home())
    _start(v)
    t0 = time.perf_counter()
    while v.t_s < sim_s:
        v.advance_frame(time.monotonic())
    return v.t_s, time.perf_counter() - t0, 0


def _home() -> Home:
    return DEFAULT_HOME


def bench_sim(
    sim_s: float, links: int, rate_hz: float | None, speedup: float | None
) -> tuple[float, float, int]:
    rx = [Receiver() for _ in range(links)]
    cfg = SimConfig(
        mavlink=tuple(f"udpout:127.0.0.1:{r.port}" for r in rx), speedup=speedup or 1.0, duration_s=sim_s
    )
    sim = Simulation(cfg)
    sim.open()
    try:
        _start(sim.vehicle)
        if rate_hz is not None:
            for link in sim.server._links.values():
                for mid in list(link.streams.interval_s):
                    link.streams.set_interval_us(mid, 1e6 / rate_hz, 0.0)
        t0 = time.perf_counter()
        if speedup is None:
            while sim.vehicle.t_s < sim_s:
                sim.frame(time.monotonic())
        else:
            sim.run(threading.Event())
        wall = time.perf_counter() - t0
        assert sim.server.stats.handler_errors == 0
    finally:
        sim.close()
        time.sleep(0.3)
        for r in rx:
            r.close()
    return sim.vehicle.t_s, wall, sum(r.packets for r in rx)


def _upload_items(n: int) -> list[ItemIn]:
    """``n`` waypoints 2 m apart, north of home, 10 m up (the companion's mission items)."""
    return [ned_mission_item(i, 2.0 * i, 0.0, 10.0, home_geo=HOME, radius_m=1.0) for i in range(n)]


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _sim_process(link: str) -> subprocess.Popen[bytes]:
    root = Path(__file__).resolve().parents[1]
    return subprocess.Popen(
        [sys.executable, "-m", "vehicle_sim", "--mavlink", link, "--speedup", "1"],
        cwd=root,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def _stop(proc: subprocess.Popen[bytes]) -> None:
    proc.terminate()
    proc.wait(timeout=10.0)


def upload_pymavlink(n: int, reps: int) -> list[float]:
    """Wall seconds of ``reps`` uploads of ``n`` items by a pymavlink ground station."""
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    port = _free_udp_port()
    proc = _sim_process(f"udpin:127.0.0.1:{port}")
    try:
        conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
        deadline = time.monotonic() + 15.0
        while True:  # udpin answers only senders it has heard: knock until the simulator is up
            conn.mav.heartbeat_send(6, 8, 0, 0, 0)
            if conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2) is not None:
                break
            assert time.monotonic() < deadline, "no HEARTBEAT from the simulator"
        items = [encode_mission_item(conn.mav, item=it, target=(1, 1)) for it in _upload_items(n)]
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            conn.mav.mission_count_send(1, 1, n, 0)
            while True:
                msg = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_ACK"], blocking=False)
                if msg is None:
                    select.select([conn.fd], [], [], 1.0)
                    assert time.perf_counter() - t0 < 60.0, "upload did not finish"
                    continue
                if msg.get_type() == "MISSION_ACK":
                    assert msg.type == 0, f"upload refused: {msg}"
                    break
                conn.mav.send(items[msg.seq])
            times.append(time.perf_counter() - t0)
        conn.close()
        return times
    finally:
        _stop(proc)


async def _mavsdk_uploads(port: int, n: int, reps: int) -> list[float]:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.plugins.mission_raw import MissionItem as RawItem

    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=15.0)
        assert system is not None, "MAVSDK found no autopilot"
        mission = MissionRawAsync(system)
        items = [
            RawItem(
                seq=it.seq, frame=it.frame, command=it.command, current=it.current,
                autocontinue=it.autocontinue, param1=it.param1, param2=it.param2, param3=it.param3,
                param4=it.param4, x=it.x_int, y=it.y_int, z=it.alt_m, mission_type=0,
            )
            for it in _upload_items(n)
        ]  # fmt: skip
        await asyncio.sleep(1.0)  # let MAVSDK finish its own start-up requests
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            await mission.upload_mission(items)
            times.append(time.perf_counter() - t0)
        return times


def upload_mavsdk(n: int, reps: int) -> list[float]:
    """Wall seconds of ``reps`` uploads of ``n`` items by MAVSDK's mission_raw plugin."""
    port = _free_udp_port()
    proc = _sim_process(f"udpout:127.0.0.1:{port}")
    try:
        return asyncio.run(_mavsdk_uploads(port, n, reps))
    finally:
        _stop(proc)


def bench_uploads(counts: list[int], reps: int = 3) -> None:
    clients: list[tuple[str, object]] = [("pymavlink", upload_pymavlink)]
    try:
        import mavsdk  # noqa: F401

        clients.append(("MAVSDK mission_raw", upload_mavsdk))
    except ImportError:
        print("(mavsdk not installed: its rows are skipped)")
    frame_s = AUTOPILOT_DT_S
    print(f"mission upload to vehicle_sim at speedup 1, best and worst of {reps}")
    print(f"{'client':20} {'items':>6} {'best s':>8} {'worst s':>8} {'ms/item':>8} {'vs 20 ms/item':>14}")
    for name, fn in clients:
        for n in counts:
            times = fn(n, reps)  # type: ignore[operator]
            best = min(times)
            print(
                f"{name:20} {n:6d} {best:8.3f} {max(times):8.3f} {1000 * best / n:8.2f}"
                f" {n * frame_s / best:13.0f}×"
            )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-seconds", type=float, default=120.0, help="simulated seconds per row")
    ap.add_argument("--uploads", type=int, nargs="+", help="time mission uploads of these many items instead")
    args = ap.parse_args(argv)
    if args.uploads:
        bench_uploads(args.uploads)
        return 0
    rows = [
        ("core (no MAVLink)", lambda: bench_core(args.sim_seconds)),
        ("sim, 1 link, default rates", lambda: bench_sim(args.sim_seconds, 1, None, None)),
        ("sim, 3 links, all streams 50 Hz", lambda: bench_sim(args.sim_seconds, 3, 50.0, None)),
        ("sim, 1 link, --speedup 20", lambda: bench_sim(args.sim_seconds, 1, None, TARGET)),
    ]
    print(f"vehicle_sim speed, {args.sim_seconds:g} simulated s per row (target ≥ {TARGET:g}× real time)")
    print(f"{'configuration':34} {'wall s':>8} {'× real time':>12} {'vs target':>10} {'packets/sim s':>14}")
    core = None
    for name, fn in rows:
        sim_s, wall_s, packets = fn()
        x = sim_s / wall_s
        core = core if core is not None else x
        print(
            f"{name:34} {wall_s:8.2f} {x:12.1f} {x / TARGET:9.2f}× {packets / sim_s:14.0f}"
            + ("" if name.startswith("core") else f"   ({x / core:.0%} of core)")
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
