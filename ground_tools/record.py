"""``python -m ground_tools record``: record SkelNav's Zenoh telemetry into an MCAP file Foxglove opens as is.

It subscribes to ``skelnav/**`` and writes, with foxglove-sdk's MCAP writer:

* every key as its own raw channel (topic = the Zenoh key, message encoding ``json``, the payload bytes as
  received, the payload's ``schema`` as the schema name), log time = receive time;
* Foxglove's well-known schemas in JSON encoding, from :class:`ground_tools.foxglove.FoxgloveConverter`
  (the map as ``foxglove.Grid``, plan and flown trajectory as ``foxglove.SceneUpdate`` lines, the pose,
  ``/tf`` and ``foxglove.LocationFix``).

At start it also asks ``skelnav/*/map`` and ``skelnav/*/plan`` with a Zenoh ``get`` (the daemon answers
from a queryable), and asks ``skelnav/<v>/map`` and ``.../plan`` again when vehicle ``<v>`` is first heard
(a daemon reached only after the start), so a recorder that joins late still has them. Zenoh callbacks
only put ``(receive time, key, bytes)`` on a queue; one writer thread writes. It stops on Ctrl-C, SIGTERM
or ``--duration``, writes what it received and closes the file; a one-line summary goes to stderr.
``--foxglove-ws [PORT]`` also serves the same channels live (see :mod:`ground_tools.foxglove_ws`).
"""

from __future__ import annotations

import argparse
import json
import math
import queue
import signal
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from companion.bridge.payloads import (
    ALL_VEHICLES,
    MAP_SCHEMA,
    PLAN_SCHEMA,
    PayloadError,
    decode,
    keys,
    vehicle_id_of,
)
from ground_tools.foxglove import SCHEMAS, FgMessage, FoxgloveConverter
from ground_tools.foxglove_ws import DEFAULT_PORT, FoxgloveWsError, LiveServer, start_live_server
from ground_tools.zenoh_session import (
    ZenohOptions,
    ZenohSessionError,
    add_zenoh_arguments,
    open_session,
    options_from_args,
)

__all__ = [
    "RecordOptions",
    "RecordSummary",
    "RecordError",
    "run",
    "write_recording",
    "add_commands",
    "LATE_JOIN_KEYS",
]

#: What a late-joining recorder asks for at start.
LATE_JOIN_KEYS = ("skelnav/*/map", "skelnav/*/plan")
_RAW_SCHEMA_FALLBACK = "skelnav.unknown"
_STOP = object()


class RecordError(RuntimeError):
    """The recording cannot start (output file, WebSocket port); the message is one line."""


@dataclass(frozen=True, kw_only=True)
class RecordOptions:
    """What ``record`` does.

    Attributes
    ----------
    out : Path
        The MCAP file to write; its folder must exist.
    zenoh : ZenohOptions
        How to open the Zenoh session.
    duration_s : float or None
        Stop after this many seconds (None: at Ctrl-C or SIGTERM).
    foxglove_ws_port : int or None
        Also serve the channels live on ws://127.0.0.1:PORT (0: a free port); None: no server.
    overwrite : bool
        Replace ``out`` if it exists.
    key_expr : str
        The Zenoh key expression to record.
    query_timeout_s : float
        How long the start-up ``get`` of map and plan waits for answers.
    """

    out: Path
    zenoh: ZenohOptions = field(default_factory=ZenohOptions)
    duration_s: float | None = None
    foxglove_ws_port: int | None = None
    overwrite: bool = False
    key_expr: str = ALL_VEHICLES
    query_timeout_s: float = 2.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "out", Path(self.out))
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"--duration must be a positive number of seconds, got {self.duration_s!r}")
        if not (math.isfinite(self.query_timeout_s) and self.query_timeout_s > 0):
            raise ValueError(f"query_timeout_s must be positive, got {self.query_timeout_s!r}")
        p = self.foxglove_ws_port
        if p is not None and (isinstance(p, bool) or not isinstance(p, int) or not 0 <= p <= 65535):
            raise ValueError(f"--foxglove-ws port must be 0-65535, got {p!r}")


@dataclass(frozen=True)
class RecordSummary:
    """Messages written per topic (raw keys and Foxglove topics), samples skipped, and the duration."""

    out: Path
    raw_counts: dict[str, int]
    foxglove_counts: dict[str, int]
    skipped: int
    duration_s: float
    ws_url: str | None = None

    def line(self) -> str:
        raw = ", ".join(f"{k} {n}" for k, n in sorted(self.raw_counts.items())) or "none"
        fg = ", ".join(f"{k} {n}" for k, n in sorted(self.foxglove_counts.items())) or "none"
        total = sum(self.raw_counts.values())
        skipped = f"; skipped {self.skipped} non-JSON" if self.skipped else ""
        head = f"recorded {total} samples in {self.duration_s:.1f} s to {self.out}"
        return f"{head}: {raw}; foxglove: {fg}{skipped}"


class _Writer:
    """Owns the foxglove-sdk channels; runs on the one writer thread."""

    def __init__(self, context: Any, ask: Callable[[str], None] | None = None) -> None:
        self._ctx = context
        self._ask = ask
        self._vehicles: set[str] = set()
        self._channels: dict[str, Any] = {}
        self._converter = FoxgloveConverter()
        self.raw_counts: Counter[str] = Counter()
        self.fg_counts: Counter[str] = Counter()
        self.skipped = 0
        self.last_ns = 0

    def _channel(self, topic: str, schema_name: str, schema: dict[str, Any]) -> Any:
        ch = self._channels.get(topic)
        if ch is None:
            import foxglove

            data = json.dumps(schema).encode()
            ch = foxglove.Channel(
                topic,
                schema=foxglove.Schema(name=schema_name, encoding="jsonschema", data=data),
                message_encoding="json",
                context=self._ctx,
            )
            self._channels[topic] = ch
        return ch

    def _emit(self, msgs: list[FgMessage], t_ns: int) -> None:
        for m in msgs:
            self._channel(m.topic, m.schema_name, SCHEMAS[m.schema_name]).log(m.message, log_time=t_ns)
            self.fg_counts[m.topic] += 1

    def write(self, t_ns: int, key: str, data: bytes) -> None:
        self.last_ns = max(self.last_ns, t_ns)
        try:
            obj = json.loads(data)
        except (UnicodeDecodeError, json.JSONDecodeError):
            self.skipped += 1
            return
        name = obj.get("schema") if isinstance(obj, dict) else None
        name = name if isinstance(name, str) and name else _RAW_SCHEMA_FALLBACK
        raw_schema = {"title": name, "type": "object" if isinstance(obj, dict) else "array"}
        self._channel(key, name, raw_schema).log(data, log_time=t_ns)
        self.raw_counts[key] += 1
        vid = vehicle_id_of(key)
        if vid is not None and vid not in self._vehicles:
            self._vehicles.add(vid)
            if self._ask is not None and name not in (MAP_SCHEMA, PLAN_SCHEMA):
                self._ask(vid)  # a vehicle first heard after the start-up get: ask for its map and plan
        try:
            payload = decode(data)
            self._emit(self._converter.convert(payload, t_ns), t_ns)
        except PayloadError as exc:  # recorded raw; a bad payload gives no Foxglove message
            print(f"warning: {key}: {exc}", file=sys.stderr)

    def finish(self) -> None:
        t_ns = self.last_ns or time.time_ns()
        self._emit(self._converter.finish(t_ns), t_ns)


def write_recording(
    out: str | Path, samples: Iterable[tuple[int, str, bytes]], *, overwrite: bool = False
) -> None:
    """Write ``(receive time ns, key, payload bytes)`` samples to an MCAP file as ``record`` would (the same
    channels and Foxglove messages), without Zenoh: for converting logs and for tests."""
    import foxglove

    ctx = foxglove.Context()
    with foxglove.open_mcap(str(out), allow_overwrite=overwrite, context=ctx):
        writer = _Writer(ctx)
        for t_ns, key, data in samples:
            writer.write(t_ns, key, data)
        writer.finish()


def _writer_loop(q: queue.Queue, writer: _Writer, failures: list[BaseException]) -> None:
    while True:
        item = q.get()
        if item is _STOP:
            return
        try:
            writer.write(*item)
        except Exception as exc:  # keep recording; report once at the end
            failures.append(exc)


def run(opts: RecordOptions, *, stop: threading.Event | None = None, ready: Any = None) -> RecordSummary:
    """Record until ``stop`` is set or ``opts.duration_s`` passes; returns what was written.

    ``ready`` (optional callable) is called with the WebSocket URL (or None) once the subscriber is up.
    Raises ZenohSessionError, RecordError.
    """
    import foxglove

    stop = stop if stop is not None else threading.Event()
    out = opts.out
    if not out.parent.is_dir():
        raise RecordError(f"output folder does not exist: {out.parent}")
    if out.exists() and not opts.overwrite:
        raise RecordError(f"{out} exists (pass --overwrite to replace it)")
    session = open_session(opts.zenoh)
    t0 = time.monotonic()
    ctx = foxglove.Context()
    server: LiveServer | None = None
    try:
        if opts.foxglove_ws_port is not None:  # first: a busy port leaves no file behind
            server = start_live_server(ctx, port=opts.foxglove_ws_port)
        try:
            mcap_writer = foxglove.open_mcap(str(out), allow_overwrite=opts.overwrite, context=ctx)
        except Exception as exc:
            if server is not None:
                server.stop()
            raise RecordError(f"cannot write {out}: {exc}") from None
        try:
            q: queue.Queue = queue.Queue()
            stopping = threading.Event()

            def on_sample(sample: Any) -> None:  # Zenoh's thread: hand over, nothing else
                q.put((time.time_ns(), str(sample.key_expr), sample.payload.to_bytes()))

            def on_reply(reply: Any) -> None:
                if reply.ok is not None:
                    on_sample(reply.ok)

            def ask(vehicle_id: str) -> None:  # the writer thread, for a vehicle heard for the first time
                if not stopping.is_set():
                    k = keys(vehicle_id)
                    for sel in (k.map, k.plan):
                        session.get(sel, on_reply, timeout=opts.query_timeout_s)

            writer = _Writer(ctx, ask=ask)
            failures: list[BaseException] = []
            thread = threading.Thread(target=_writer_loop, args=(q, writer, failures), name="mcap-writer")
            thread.start()

            sub = session.declare_subscriber(opts.key_expr, on_sample)
            try:
                for sel in LATE_JOIN_KEYS:
                    session.get(sel, on_reply, timeout=opts.query_timeout_s)
                if ready is not None:
                    ready(server.url if server is not None else None)
                deadline = math.inf if opts.duration_s is None else t0 + opts.duration_s
                # short waits so the main thread's signal handler runs promptly
                while not stop.wait(timeout=min(0.2, max(0.0, deadline - time.monotonic()))):
                    if time.monotonic() >= deadline:
                        break
            finally:
                stopping.set()
                sub.undeclare()  # no callback runs after this: the queue holds everything received
                q.put(_STOP)
                thread.join()
            writer.finish()
            if failures:
                print(f"warning: {len(failures)} samples not written: {failures[0]}", file=sys.stderr)
        finally:
            mcap_writer.close()
            if server is not None:
                server.stop()
    finally:
        session.close()
    return RecordSummary(
        out=out,
        raw_counts=dict(writer.raw_counts),
        foxglove_counts=dict(writer.fg_counts),
        skipped=writer.skipped,
        duration_s=time.monotonic() - t0,
        ws_url=server.url if server is not None else None,
    )


# -- command line ----------------------------------------------------------------------------------------
def _add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("record", help="record the Zenoh telemetry into an MCAP file for Foxglove")
    add_zenoh_arguments(p)
    p.add_argument("--out", type=Path, required=True, help="the MCAP file to write")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    p.add_argument(
        "--foxglove-ws",
        type=int,
        nargs="?",
        const=DEFAULT_PORT,
        default=None,
        metavar="PORT",
        help=f"also serve the channels live to Foxglove on ws://127.0.0.1:PORT (default {DEFAULT_PORT})",
    )
    p.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    p.set_defaults(func=_cmd_record)
    return p


def _cmd_record(ns: argparse.Namespace) -> int:
    stop = threading.Event()

    def on_signal(signum: int, _frame: Any) -> None:
        stop.set()

    try:
        opts = RecordOptions(
            out=ns.out,
            zenoh=options_from_args(ns),
            duration_s=ns.duration,
            foxglove_ws_port=ns.foxglove_ws,
            overwrite=ns.overwrite,
        )
    except (ValueError, ZenohSessionError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}

    def ready(url: str | None) -> None:
        live = f", live on {url}" if url else ""
        print(f"recording {opts.key_expr} to {opts.out}{live}", file=sys.stderr, flush=True)

    try:
        summary = run(opts, stop=stop, ready=ready)
    except (ZenohSessionError, RecordError, FoxgloveWsError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    print(summary.line(), file=sys.stderr, flush=True)
    return 0


def add_commands(sub: Any) -> None:
    """Register ``record`` on argparse subparsers (``set_defaults(func=f)``; ``f(ns)`` is the exit code)."""
    _add_parser(sub)
