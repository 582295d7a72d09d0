"""One running simulator: the vehicle, its MAVLink server and links, the optional ground-truth publisher,
and the fixed-frame loop paced by the lockstep clock. Built from a :class:`~vehicle_sim.config.SimConfig`."""

from __future__ import annotations

import math
import threading
import time
from typing import TYPE_CHECKING

from vehicle_sim.clock import LockstepClock
from vehicle_sim.config import SimConfig, load_signing_key
from vehicle_sim.geo import Home
from vehicle_sim.params import load_vehicle_params
from vehicle_sim.server import MavlinkServer
from vehicle_sim.transport import Transport, parse_endpoint
from vehicle_sim.vehicle import AUTOPILOT_DT_S, Vehicle

if TYPE_CHECKING:
    from vehicle_sim.truth_zenoh import TruthPublisher

__all__ = ["Simulation"]


class Simulation:
    """``open()`` the links, ``run(stop)`` (or call ``frame()`` yourself), ``close()``."""

    def __init__(self, cfg: SimConfig) -> None:
        self.cfg = cfg
        params = load_vehicle_params(cfg.vehicle_config)
        key = load_signing_key(cfg.signing_key) if cfg.signing_key is not None else None
        home = Home(cfg.home_lat_deg, cfg.home_lon_deg, cfg.home_alt_m)
        self.vehicle = Vehicle(params, home, yaw_rad=math.radians(cfg.home_yaw_deg))
        self.server = MavlinkServer(
            self.vehicle, system_id=cfg.system_id, component_id=cfg.component_id, signing_key=key
        )
        self.transport = Transport(
            [parse_endpoint(u) for u in cfg.mavlink],
            on_open=self.server.on_open,
            on_data=self.server.on_data,
            on_close=self.server.on_close,
        )
        self.truth: TruthPublisher | None = None
        self._truth_every = max(1, round(1.0 / (cfg.truth_rate_hz * AUTOPILOT_DT_S)))
        self._frames = 0
        self._wall_start = time.monotonic()
        self._slips = 0

    def open(self) -> None:
        if self.cfg.zenoh_listen or self.cfg.zenoh_connect:
            from vehicle_sim.truth_zenoh import TruthPublisher

            self.truth = TruthPublisher(
                self.cfg.vehicle_id, listen=self.cfg.zenoh_listen, connect=self.cfg.zenoh_connect
            )
        self.transport.start()
        self._wall_start = time.monotonic()

    def frame(self, wall_s: float) -> None:
        """One autopilot period: inbound messages, the vehicle, outbound streams, ground truth."""
        self.server.process_inbox(wall_s)
        self.vehicle.advance_frame(wall_s)
        self.server.tick(wall_s)
        self._frames += 1
        if self.truth is not None and self._frames % self._truth_every == 0:
            self.truth.publish(self.vehicle)

    def run(self, stop: threading.Event) -> None:
        """Frames paced at ``cfg.speedup`` × real time until ``stop`` or ``cfg.duration_s``."""
        clock = LockstepClock(self.cfg.speedup, stop)
        duration = self.cfg.duration_s
        try:
            while not stop.is_set():
                self.frame(time.monotonic())
                if duration is not None and self.vehicle.t_s >= duration - 1e-9:
                    break
                clock.wait_until(self.vehicle.t_s)
        finally:
            self._slips = clock.slips

    def close(self) -> None:
        self.transport.close()
        if self.truth is not None:
            self.truth.close()

    def summary(self) -> str:
        s = self.server.stats
        elapsed = max(time.monotonic() - self._wall_start, 1e-9)
        return (
            f"stopped at t={self.vehicle.t_s:.2f} s (x{self.vehicle.t_s / elapsed:.1f} real time, "
            f"{self._slips} slips); packets in {s.packets_in}, bad {s.bad_packets}, unsigned rejected "
            f"{s.unsigned_rejected}, bad signatures {s.badsig_rejected}, handler errors {s.handler_errors}"
        )
