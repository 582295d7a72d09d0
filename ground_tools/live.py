"""``python -m ground_tools live``: a terminal table of every vehicle on the Zenoh network, updated in place.

One row per vehicle id seen under ``skelnav/**``: mode, armed, position (map metres and latitude/longitude),
altitude above home, mission progress (seq/total and state), link health (heartbeat age, packet loss), the
battery and the last event. The state model is a pure function, :func:`fold`, of the rows and one decoded
payload; the view (:func:`render`) is a ``rich`` table. Zenoh callbacks only queue ``(receive time, key,
bytes)``; the main thread folds and redraws.

The heartbeat age shown is the daemon's ``link.last_heartbeat_age_s`` plus the time since that status
arrived, so a silent daemon shows a growing age too; a row whose last payload is older than
:data:`STALE_S` is dimmed.
"""

from __future__ import annotations

import argparse
import math
import queue
import signal
import sys
import threading
import time
from dataclasses import dataclass, replace
from typing import Any

from companion.bridge.payloads import (
    ALL_VEHICLES,
    EVENT_SCHEMA,
    PLAN_SCHEMA,
    POSE_SCHEMA,
    STATUS_SCHEMA,
    PayloadError,
    decode,
    vehicle_id_of,
)
from ground_tools.zenoh_session import ZenohSessionError, add_zenoh_arguments, open_session, options_from_args

__all__ = ["STALE_S", "VehicleRow", "fold", "render", "LiveOptions", "run", "add_commands"]

#: A vehicle with nothing received for this long is shown dimmed, s.
STALE_S = 5.0


@dataclass(frozen=True)
class VehicleRow:
    """What the table shows of one vehicle (None: not said yet); times are receive times, UNIX s."""

    vehicle_id: str
    last_rx_s: float
    mode: str | None = None
    armed: bool | None = None
    pos_map_m: tuple[float, float] | None = None
    lat_lon_deg: tuple[float, float] | None = None
    alt_rel_m: float | None = None
    mission_seq: int | None = None
    mission_total: int | None = None
    mission_state: str | None = None
    heartbeat_age_s: float | None = None
    status_rx_s: float | None = None
    connected: bool | None = None
    packet_loss_pct: float | None = None
    battery_pct: float | None = None
    plan_id: int | None = None
    last_event: str | None = None
    n_payloads: int = 0


def _pair(v: Any) -> tuple[float, float] | None:
    if isinstance(v, list | tuple) and len(v) >= 2 and all(isinstance(x, int | float) for x in v[:2]):
        return (float(v[0]), float(v[1]))
    return None


def fold(rows: dict[str, VehicleRow], payload: dict[str, Any], rx_s: float) -> dict[str, VehicleRow]:
    """The rows after one decoded payload received at ``rx_s`` (UNIX s); a new dict, the input unchanged.

    Payloads of other schemas only refresh the row's receive time.
    """
    vid = str(payload.get("vehicle_id"))
    row = rows.get(vid) or VehicleRow(vehicle_id=vid, last_rx_s=rx_s)
    row = replace(row, last_rx_s=max(row.last_rx_s, rx_s), n_payloads=row.n_payloads + 1)
    schema = payload.get("schema")
    if schema == STATUS_SCHEMA:
        mission = payload.get("mission") or {}
        link = payload.get("link") or {}
        row = replace(
            row,
            mode=payload.get("mode"),
            armed=payload.get("armed"),
            mission_seq=mission.get("seq"),
            mission_total=mission.get("total"),
            mission_state=mission.get("state"),
            heartbeat_age_s=link.get("last_heartbeat_age_s"),
            status_rx_s=rx_s,
            connected=link.get("connected"),
            packet_loss_pct=link.get("packet_loss_pct"),
            battery_pct=payload.get("battery_remaining_pct"),
        )
    elif schema == POSE_SCHEMA:
        lat, lon = payload.get("lat_deg"), payload.get("lon_deg")
        row = replace(
            row,
            pos_map_m=_pair(payload.get("pos_map_m")),
            lat_lon_deg=(float(lat), float(lon)) if lat is not None and lon is not None else None,
            alt_rel_m=payload.get("alt_rel_m"),
        )
    elif schema == EVENT_SCHEMA:
        kind, msg = payload.get("kind"), payload.get("message")
        row = replace(row, last_event=f"{kind}: {msg}" if msg else str(kind))
    elif schema == PLAN_SCHEMA:
        row = replace(row, plan_id=payload.get("plan_id"))
    return {**rows, vid: row}


def _num(v: float | None, fmt: str) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def render(rows: dict[str, VehicleRow], now_s: float) -> Any:
    """A ``rich.table.Table`` of the rows (sorted by vehicle id) as seen at ``now_s`` (UNIX s)."""
    from rich.table import Table

    table = Table(title=f"SkelNav vehicles ({len(rows)})", expand=False)
    for col in (
        "vehicle",
        "mode",
        "armed",
        "map x,y m",
        "lat, lon",
        "alt m",
        "mission",
        "link",
        "batt",
        "event",
    ):
        table.add_column(col, overflow="fold")
    for vid in sorted(rows):
        r = rows[vid]
        pos = "-" if r.pos_map_m is None else f"{r.pos_map_m[0]:.2f}, {r.pos_map_m[1]:.2f}"
        geo = "-" if r.lat_lon_deg is None else f"{r.lat_lon_deg[0]:.6f}, {r.lat_lon_deg[1]:.6f}"
        total = "?" if r.mission_total is None else str(r.mission_total)
        mission = "-" if r.mission_state is None else f"{_num(r.mission_seq, 'd')}/{total} {r.mission_state}"
        if r.heartbeat_age_s is None or r.status_rx_s is None:
            link = "-"
        else:
            age = float(r.heartbeat_age_s) + max(0.0, now_s - r.status_rx_s)
            down = "" if r.connected is not False else " DOWN"
            link = f"hb {age:.1f} s, loss {_num(r.packet_loss_pct, '.1f')} %{down}"
        armed = "-" if r.armed is None else ("ARMED" if r.armed else "disarmed")
        style = "dim" if now_s - r.last_rx_s > STALE_S else None
        table.add_row(
            vid,
            r.mode or "-",
            armed,
            pos,
            geo,
            _num(r.alt_rel_m, ".1f"),
            mission,
            link,
            "-" if r.battery_pct is None else f"{_num(r.battery_pct, '.0f')} %",
            r.last_event or "-",
            style=style,
        )
    return table


@dataclass(frozen=True, kw_only=True)
class LiveOptions:
    """``live``: the Zenoh session, how long (None: until Ctrl-C/SIGTERM) and the redraw rate."""

    duration_s: float | None = None
    refresh_hz: float = 4.0

    def __post_init__(self) -> None:
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"--duration must be a positive number of seconds, got {self.duration_s!r}")
        if not (math.isfinite(self.refresh_hz) and 0 < self.refresh_hz <= 50):
            raise ValueError(f"--refresh-hz must be in (0, 50], got {self.refresh_hz!r}")


def run(opts: LiveOptions, session: Any, *, stop: threading.Event | None = None) -> dict[str, VehicleRow]:
    """Show the table until ``stop`` or the duration; returns the last rows. ``session`` is an open Zenoh
    session (the caller closes it)."""
    from rich.console import Console
    from rich.live import Live

    stop = stop if stop is not None else threading.Event()
    q: queue.Queue = queue.Queue()
    sub = session.declare_subscriber(
        ALL_VEHICLES, lambda s: q.put((time.time(), str(s.key_expr), s.payload.to_bytes()))
    )
    rows: dict[str, VehicleRow] = {}
    t_end = math.inf if opts.duration_s is None else time.monotonic() + opts.duration_s
    period_s = 1.0 / opts.refresh_hz
    console = Console()
    try:
        with Live(render(rows, time.time()), console=console, refresh_per_second=opts.refresh_hz) as live:
            next_draw = 0.0
            while not stop.is_set() and time.monotonic() < t_end:
                try:
                    rx_s, key, data = q.get(timeout=min(period_s, max(0.0, t_end - time.monotonic())))
                    if vehicle_id_of(key) is not None:
                        try:
                            rows = fold(rows, decode(data), rx_s)
                        except PayloadError:
                            pass  # not a SkelNav payload of this version: nothing to show
                except queue.Empty:
                    pass
                if time.monotonic() >= next_draw:
                    live.update(render(rows, time.time()))
                    next_draw = time.monotonic() + period_s
            live.update(render(rows, time.time()))
    finally:
        sub.undeclare()
    return rows


def _handler(ns: argparse.Namespace) -> int:
    try:
        opts = LiveOptions(duration_s=ns.duration, refresh_hz=ns.refresh_hz)
        zopts = options_from_args(ns)
        session = open_session(zopts)
    except (ValueError, ZenohSessionError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        rows = run(opts, session, stop=stop)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        session.close()
    print(f"live: {len(rows)} vehicles seen", file=sys.stderr)
    return 0


def add_commands(sub: Any) -> None:
    """Register ``live`` on argparse subparsers."""
    p = sub.add_parser("live", help="a live terminal table of every vehicle on the Zenoh network")
    add_zenoh_arguments(p)
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    p.add_argument("--refresh-hz", type=float, default=4.0, help="redraws per second (default 4)")
    p.set_defaults(func=_handler)
