"""One running simulator: the vehicle, its MAVLink server and links, the optional ground-truth publisher,
and the fixed-frame loop paced by the lockstep clock. Built from a :class:`~vehicle_sim.config.SimConfig`.

Threads and timing. The physics and the autopilot step only on the simulation thread, in fixed frames of
:data:`~vehicle_sim.vehicle.AUTOPILOT_DT_S` simulated seconds. The transport's receive thread parses each
packet, queues the message on the server's inbox and sets the wake-up Event. Between frames the
simulation thread does not sleep blindly until the next frame is due: it waits on that Event, and each time
it is woken it handles the inbox (mission and parameter protocols, commands and their COMMAND_ACKs,
REQUEST_MESSAGE, TIMESYNC) and sends the replies at once, *without advancing simulated time*, then waits
again for what is left of the frame's wall-clock time. So a request is answered well within a millisecond
(a frame costs ~0.1–0.3 ms of CPU; a message that arrives during one waits at most for its end), at any
``--speedup``, while every state change still lands on the same frame boundary (between one frame and the
next) as when the inbox was drained once per frame: the vehicle's state has one writer, the simulation
thread, and needs no lock; the physics and its determinism are unchanged.
"""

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
        self._wake = threading.Event()
        self.server = MavlinkServer(
            self.vehicle,
            system_id=cfg.system_id,
            component_id=cfg.component_id,
            signing_key=key,
            on_inbox=self._wake.set,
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

    def wake(self) -> None:
        """Wake the simulation thread now (call it after setting ``run``'s ``stop`` to stop at once)."""
        self._wake.set()

    def run(self, stop: threading.Event) -> None:
        """Frames paced at ``cfg.speedup`` × real time until ``stop`` or ``cfg.duration_s``.

        Between frames, inbound messages are answered as they arrive (see the module docstring). ``stop`` is
        checked at every wake-up and every frame: set it and call :meth:`wake` to stop at once.
        """
        clock = LockstepClock(self.cfg.speedup)
        duration = self.cfg.duration_s
        try:
            while not stop.is_set():
                self.frame(time.monotonic())
                if duration is not None and self.vehicle.t_s >= duration - 1e-9:
                    break
                self._serve_until_due(clock, stop)
        finally:
            self._slips = clock.slips

    def _serve_until_due(self, clock: LockstepClock, stop: threading.Event) -> None:
        """Answer inbound messages as they arrive until the next frame is due (simulated time stays put)."""
        while not stop.is_set():
            delay = clock.delay_s(self.vehicle.t_s)
            if delay <= 0.0:
                return
            if self._wake.wait(delay):
                self._wake.clear()  # before draining: a message queued after this wakes the next wait
                self.server.serve(time.monotonic())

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
