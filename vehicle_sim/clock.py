"""Pacing simulated time against the wall clock: real time by default, ``speedup``× in lockstep.

The simulation thread asks :meth:`LockstepClock.wait_until` for the wall time at which a simulated instant is
due and sleeps on an Event until then (no polling; ``stop`` wakes it at once). When the machine cannot keep
up, the clock slips instead of bursting to catch up, and counts the slip.
"""

from __future__ import annotations

import threading
import time

__all__ = ["LockstepClock"]

_MAX_LAG_S = 0.25


class LockstepClock:
    def __init__(self, speedup: float, stop: threading.Event) -> None:
        if not speedup > 0.0:
            raise ValueError(f"speedup must be > 0, got {speedup!r}")
        self.speedup = speedup
        self._stop = stop
        self._wall0 = time.monotonic()
        self._sim0 = 0.0
        self.slips = 0

    def wait_until(self, sim_t_s: float) -> None:
        """Return when simulated time ``sim_t_s`` is due on the wall clock (or at once if ``stop`` is set)."""
        target = self._wall0 + (sim_t_s - self._sim0) / self.speedup
        delay = target - time.monotonic()
        if delay > 0.0:
            self._stop.wait(delay)
        elif delay < -_MAX_LAG_S:
            self._wall0, self._sim0 = time.monotonic(), sim_t_s
            self.slips += 1
