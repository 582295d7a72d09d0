"""Pacing simulated time against the wall clock: real time by default, ``speedup``× in lockstep.

:meth:`LockstepClock.delay_s` says how many wall seconds remain until a simulated instant is due; the
simulation thread waits that long on an Event (no polling), so that anything that wakes it in between (a
MAVLink message, a stop request) is served at once without advancing simulated time. When the machine
cannot keep up, the clock slips instead of bursting to catch up, and counts the slip.
"""

from __future__ import annotations

import time

__all__ = ["LockstepClock", "MAX_LAG_S"]

MAX_LAG_S = 0.25
"""Wall seconds behind schedule after which the clock slips (re-anchors) instead of catching up."""


class LockstepClock:
    def __init__(self, speedup: float) -> None:
        if not speedup > 0.0:
            raise ValueError(f"speedup must be > 0, got {speedup!r}")
        self.speedup = speedup
        self._wall0 = time.monotonic()
        self._sim0 = 0.0
        self.slips = 0

    def delay_s(self, sim_t_s: float) -> float:
        """Wall seconds until simulated time ``sim_t_s`` is due (≤ 0: due now).

        More than :data:`MAX_LAG_S` late, the clock re-anchors at ``sim_t_s`` = now, counts a slip and
        returns 0.
        """
        now = time.monotonic()
        delay = self._wall0 + (sim_t_s - self._sim0) / self.speedup - now
        if delay < -MAX_LAG_S:
            self._wall0, self._sim0 = now, sim_t_s
            self.slips += 1
            return 0.0
        return delay
