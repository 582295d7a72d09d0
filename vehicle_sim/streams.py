"""Per-link telemetry stream scheduling (SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM), in simulated time."""

from __future__ import annotations

import math

from vehicle_sim.mavlink_codec import DATA_STREAM_GROUPS, STREAM_IDS
from vehicle_sim.params import TelemetryRates

__all__ = ["StreamSchedule"]


class StreamSchedule:
    """Which streamed message is due when, for one link. Intervals in simulated seconds; None = off."""

    def __init__(self, rates: TelemetryRates) -> None:
        self._defaults: dict[int, float | None] = {
            mid: (1.0 / getattr(rates, key) if getattr(rates, key) > 0.0 else None)
            for mid, key in STREAM_IDS.items()
        }
        self.interval_s: dict[int, float | None] = dict(self._defaults)
        self._due_s: dict[int, float] = {mid: 0.0 for mid in STREAM_IDS}

    def set_interval_us(self, msg_id: int, interval_us: float, now_s: float) -> bool:
        """SET_MESSAGE_INTERVAL semantics: −1 off, 0 default, > 0 that interval. False if not streamable."""
        if msg_id not in self.interval_s or not math.isfinite(interval_us):
            return False
        if interval_us == -1:
            self.interval_s[msg_id] = None
        elif interval_us == 0:
            self.interval_s[msg_id] = self._defaults[msg_id]
        elif interval_us > 0:
            self.interval_s[msg_id] = interval_us / 1e6
        else:
            return False
        self._due_s[msg_id] = now_s
        return True

    def request_data_stream(self, stream_id: int, rate_hz: int, start: bool, now_s: float) -> bool:
        """REQUEST_DATA_STREAM: set every message of the group to ``rate_hz`` (stop if 0 or not ``start``)."""
        group = DATA_STREAM_GROUPS.get(stream_id)
        if group is None:
            return False
        for mid in group:
            self.interval_s[mid] = 1.0 / rate_hz if start and rate_hz > 0 else None
            self._due_s[mid] = now_s
        return True

    def due(self, now_s: float) -> list[int]:
        """Message ids due at ``now_s``; each is rescheduled one interval later (no catch-up bursts)."""
        out = []
        for mid, interval in self.interval_s.items():
            if interval is None:
                continue
            due = self._due_s[mid]
            if now_s + 1e-9 >= due:
                out.append(mid)
                nxt = due + interval
                self._due_s[mid] = nxt if nxt > now_s else now_s + interval
        return out
