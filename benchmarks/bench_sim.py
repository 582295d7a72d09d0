"""vehicle_sim speed: simulated seconds per wall-clock second while flying a mission (target ≥ 20×).

Rows, all measured in this run on this machine, flying the same mission (take-off, a 40 m square at 5 m/s,
then RTL and landing):

* ``core``: the vehicle alone (autopilot, cascade at 500 Hz, 1 ms physics) — the ceiling;
* ``sim, 1 link``: the whole simulator, telemetry at the default rates to a real UDP receiver, as fast as
  it goes (the frame loop unpaced);
* ``sim, 3 links @ 50 Hz``: three UDP links, every stream at 50 Hz of simulated time;
* ``--speedup 20``: the simulator's own lockstep pacing asked for 20×; it must deliver 20.0×.

Usage: ``python benchmarks/bench_sim.py [--sim-seconds 120]``.
"""

from __future__ import annotations

import argparse
import math
import socket
import threading
import time

import pymap3d

from vehicle_sim.autopilot import Mode
from vehicle_sim.config import SimConfig
from vehicle_sim.mission import Mission, MissionItem
from vehicle_sim.params import load_vehicle_params
from vehicle_sim.runtime import Simulation
from vehicle_sim.vehicle import Vehicle

TARGET = 20.0
HOME = (-35.363261, 149.165230, 584.0)


def _mission() -> Mission:
    def wp(seq: int, n: float, e: float, command: int = 16) -> MissionItem:
        lat, lon, _ = pymap3d.ned2geodetic(n, e, 0.0, *HOME)
        return MissionItem(seq, 6, command, 0, 1, 0.0, 1.0, 0.0, math.nan, float(lat), float(lon), 10.0)

    pts = [(40, 0), (40, 40), (0, 40), (0, 0)] * 3
    items = [wp(0, 0, 0, 22)] + [wp(i + 1, n, e) for i, (n, e) in enumerate(pts)]
    items.append(MissionItem(len(items), 2, 20, 0, 1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    return Mission(tuple(items))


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


def _home():
    from vehicle_sim.geo import Home

    return Home(*HOME)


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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-seconds", type=float, default=120.0, help="simulated seconds per row")
    args = ap.parse_args(argv)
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
