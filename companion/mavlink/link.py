"""The companion's MAVLink link: one pymavlink connection, a receive thread, a heartbeat, commands.

Threads: a receive thread waits on the connection's file descriptor, parses what arrived and hands each
message of the vehicle's system to the subscribers' queues (:meth:`MavLink.subscription`) and to the latest-
message table (:meth:`MavLink.latest`); a heartbeat thread sends the companion's HEARTBEAT at 1 Hz. One
lock covers every pack and parse of the pymavlink object: with signing, parsing raises the outgoing
timestamp while packing increments it, and two threads must not interleave those.

URLs are pymavlink's: ``udpin:HOST:PORT`` (listen, as a ground station does on 14550), ``udpout:HOST:PORT``,
``tcp:HOST:PORT`` (an ArduPilot SITL on 5760; reconnects by itself), or a serial device such as
``/dev/ttyACM0`` with ``baud``.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import queue
import re
import select
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

os.environ.setdefault("MAVLINK20", "1")  # pymavlink picks its MAVLink 2 dialects only when set before import

from pymavlink import mavutil  # noqa: E402

from companion.errors import InputError, SkelNavError  # noqa: E402

__all__ = [
    "MavLink",
    "LinkError",
    "CommandError",
    "Cancelled",
    "HeartbeatInfo",
    "LinkHealth",
    "check_url",
    "load_signing_key",
    "mavlink",
    "MAV_RESULT_NAMES",
    "HEARTBEAT_TIMEOUT_S",
]

log = logging.getLogger(__name__)
mavlink = mavutil.mavlink

#: Without a heartbeat for this long (wall clock), the vehicle counts as lost (MAVLink's usual 3 s).
HEARTBEAT_TIMEOUT_S = 3.0
_HEARTBEAT_PERIOD_S = 1.0
_URL = re.compile(r"^(udpin|udpout|udp|tcp|tcpin):[^:\s]+:\d{1,5}$")
MAV_RESULT_NAMES = {
    k: v.name for k, v in mavlink.enums["MAV_RESULT"].items() if not v.name.endswith("ENUM_END")
}


class LinkError(SkelNavError):
    """The link cannot be opened, or the vehicle does not answer in time."""


class Cancelled(LinkError):
    """A wait given up because the link's ``cancel`` event was set (SIGINT/SIGTERM)."""


class CommandError(LinkError):
    """A COMMAND_LONG refused (``result`` is the MAV_RESULT) or never acknowledged (``result`` None)."""

    def __init__(self, message: str, result: int | None) -> None:
        super().__init__(message)
        self.result = result


def check_url(url: str) -> str:
    """A pymavlink URL this link can open; InputError naming the bad one (before anything is touched)."""
    if not isinstance(url, str) or not url:
        raise InputError(f"a MAVLink URL is needed, got {url!r}")
    if url.startswith("/dev/") or url.upper().startswith("COM"):
        return url
    if not _URL.match(url):
        raise InputError(
            f"bad MAVLink URL {url!r}: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a serial port"
        )
    port = int(url.rsplit(":", 1)[1])
    if not 1 <= port <= 65535:
        raise InputError(f"bad MAVLink URL {url!r}: port {port} is not in 1..65535")
    return url


def load_signing_key(path: Path) -> bytes:
    """The 32-byte MAVLink 2 signing key in ``path``: 64 hex digits as they are, else the SHA-256 of the
    file's text (a passphrase), the rule ``vehicle_sim`` uses too."""
    try:
        raw = Path(path).read_bytes().strip()
    except OSError as exc:
        raise InputError(f"cannot read signing key {str(path)!r}: {exc.strerror}") from None
    if not raw:
        raise InputError(f"signing key file {str(path)!r} is empty")
    try:
        text = raw.decode("ascii")
        if len(text) == 64:
            return bytes.fromhex(text)
    except (UnicodeDecodeError, ValueError):
        pass
    return hashlib.sha256(raw).digest()


@dataclass(frozen=True)
class HeartbeatInfo:
    """The vehicle's identity from its HEARTBEAT."""

    system_id: int
    component_id: int
    autopilot: int
    vehicle_type: int


@dataclass(frozen=True)
class LinkHealth:
    connected: bool
    last_heartbeat_age_s: float | None
    packets_received: int
    packets_lost: int
    reconnects: int

    @property
    def packet_loss_pct(self) -> float:
        total = self.packets_received + self.packets_lost
        return 100.0 * self.packets_lost / total if total else 0.0


class MavLink:
    """A MAVLink connection to one vehicle (its system id is learned from its first autopilot heartbeat,
    or given as ``target_system``)."""

    def __init__(
        self,
        url: str,
        *,
        baud: int = 57600,
        source_system: int = 255,
        source_component: int = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER,
        target_system: int | None = None,
        signing_key: bytes | None = None,
        cancel: threading.Event | None = None,
    ) -> None:
        check_url(url)
        self.cancel = cancel  # when set, every wait of this link (and of its Vehicle) ends with Cancelled
        self.url = url
        self.source_system = source_system
        self.source_component = source_component
        self.target_system = target_system
        self.target_component = 1
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._subs: list[tuple[frozenset[str], Callable[[Any], None]]] = []
        self._subs_lock = threading.Lock()
        self._latest: dict[str, Any] = {}
        self._last_hb_wall_s: float | None = None
        self._was_connected = False
        self.reconnects = 0
        self._listeners: list[Callable[[Any], None]] = []
        self._signing = signing_key is not None
        self.signature_rejects = 0  # packets our key refused (signed with another key, or unsigned)
        self.signed_seen = False  # a vehicle message came signed (seen even without a key of our own)
        try:
            self.conn = mavutil.mavlink_connection(
                url,
                baud=baud,
                source_system=source_system,
                source_component=source_component,
                dialect="ardupilotmega",
                autoreconnect=True,
            )
        except Exception as exc:  # pymavlink raises OSError, SerialException, ...
            raise LinkError(f"cannot open MAVLink link {url}: {exc}") from None
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True)
        self._threads = [
            threading.Thread(target=self._receive, name="mavlink-rx", daemon=True),
            threading.Thread(target=self._beat, name="mavlink-hb", daemon=True),
        ]
        for t in self._threads:
            t.start()

    # -- threads ----------------------------------------------------------------------------------------
    def _receive(self) -> None:
        fd = getattr(self.conn, "fd", None)
        while not self._stop.is_set():
            if fd is not None:
                try:
                    select.select([fd], [], [], 0.05)
                except (OSError, ValueError):
                    time.sleep(0.05)
                fd = getattr(self.conn, "fd", fd)  # a TCP reconnect replaces the socket
            got = 0
            while not self._stop.is_set():
                with self._lock:
                    try:
                        msg = self.conn.recv_msg()
                    except Exception:  # a closed or reset socket: pymavlink reconnects TCP by itself
                        msg = None
                if msg is None:
                    break
                got += 1
                self._dispatch(msg)
            if fd is None and not got:
                time.sleep(0.002)

    def _dispatch(self, msg: Any) -> None:
        t = msg.get_type()
        if t == "BAD_DATA":
            if "signature" in str(getattr(msg, "reason", "")).lower():
                self.signature_rejects += 1
            return
        src = msg.get_srcSystem()
        if t == "HEARTBEAT":
            if self.target_system is None and self._is_autopilot(msg):
                self.target_system = src
                self.target_component = msg.get_srcComponent()
            if src == self.target_system and msg.get_srcComponent() == self.target_component:
                now = time.monotonic()
                if (
                    self._was_connected
                    and self._last_hb_wall_s is not None
                    and (now - self._last_hb_wall_s > HEARTBEAT_TIMEOUT_S)
                ):
                    self.reconnects += 1
                self._last_hb_wall_s = now
                self._was_connected = True
        if self.target_system is None or src != self.target_system:
            return
        msg._rx_wall_s = time.time()  # when it arrived, for the bridge's latency figure
        if not self.signed_seen and _is_signed(msg):
            self.signed_seen = True
        self._latest[t] = msg
        with self._subs_lock:
            subs = list(self._subs)
        for types, deliver in subs:
            if t in types:
                try:
                    deliver(msg)
                except Exception:  # a handler's bug must not stop the link
                    log.exception("MAVLink subscription handler failed on %s", t)
        for fn in list(self._listeners):
            try:
                fn(msg)
            except Exception:  # a listener's bug must not stop the link
                log.exception("MAVLink listener failed on %s", t)

    @staticmethod
    def _is_autopilot(hb: Any) -> bool:
        return hb.autopilot != mavlink.MAV_AUTOPILOT_INVALID and hb.type not in (
            mavlink.MAV_TYPE_GCS,
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
        )

    def _beat(self) -> None:
        while not self._stop.is_set():
            with contextlib.suppress(Exception):  # nowhere to send yet (udpin before the first packet)
                self.send(
                    lambda mav: mav.heartbeat_encode(
                        mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                        mavlink.MAV_AUTOPILOT_INVALID,
                        0,
                        0,
                        mavlink.MAV_STATE_ACTIVE,
                    )
                )
            self._stop.wait(_HEARTBEAT_PERIOD_S)

    # -- sending and receiving ----------------------------------------------------------------------------
    def send(self, build: Callable[[Any], Any]) -> None:
        """Pack and send ``build(mav)`` (a pymavlink ``*_encode`` call) under the link's lock."""
        with self._lock:
            self.conn.mav.send(build(self.conn.mav))

    def add_listener(self, fn: Callable[[Any], None]) -> None:
        """Call ``fn(msg)`` on the receive thread for every message of the vehicle (keep it short)."""
        self._listeners.append(fn)

    def remove_listener(self, fn: Callable[[Any], None]) -> None:
        """Stop calling ``fn`` (a call already under way on the receive thread may still finish)."""
        with contextlib.suppress(ValueError):
            self._listeners.remove(fn)

    @contextlib.contextmanager
    def subscription(
        self, types: Iterable[str], *, handler: Callable[[Any], None] | None = None
    ) -> Iterator[queue.Queue[Any]]:
        """A queue that receives the vehicle's messages of ``types`` while the block runs; with ``handler``,
        each is handed to ``handler(msg)`` on the receive thread instead (it must be short: a protocol
        step that answers at once)."""
        q: queue.Queue[Any] = queue.Queue()
        entry = (frozenset(types), q.put if handler is None else handler)
        with self._subs_lock:
            self._subs.append(entry)
        try:
            yield q
        finally:
            with self._subs_lock:
                self._subs.remove(entry)

    def latest(self, msg_type: str) -> Any | None:
        """The vehicle's last message of ``msg_type``, or None."""
        return self._latest.get(msg_type)

    def wait_heartbeat(self, timeout_s: float) -> HeartbeatInfo:
        """Wait for the vehicle's heartbeat; LinkError after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.check_cancel()
            hb = self._latest.get("HEARTBEAT")
            if hb is not None and self.target_system is not None:
                return HeartbeatInfo(self.target_system, self.target_component, hb.autopilot, hb.type)
            time.sleep(0.01)
        raise LinkError(
            f"no heartbeat from an autopilot on {self.url} within {timeout_s:g} s{self.signing_hint()}"
        )

    def wait_message(
        self,
        msg_type: str,
        timeout_s: float,
        *,
        request_id: int | None = None,
        cond: Callable[[Any], bool] | None = None,
    ) -> Any:
        """The next ``msg_type`` (meeting ``cond``); with ``request_id`` it is asked for with REQUEST_MESSAGE
        every second. LinkError after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        with self.subscription([msg_type]) as q:
            next_ask = 0.0
            while (left := deadline - time.monotonic()) > 0:
                self.check_cancel()
                if request_id is not None and time.monotonic() >= next_ask:
                    self.send_command(mavlink.MAV_CMD_REQUEST_MESSAGE, float(request_id))
                    next_ask = time.monotonic() + 1.0
                try:
                    m = q.get(timeout=min(left, 0.1))
                except queue.Empty:
                    continue
                if cond is None or cond(m):
                    return m
        raise LinkError(f"no {msg_type} from the vehicle on {self.url} within {timeout_s:g} s")

    def send_command(self, command: int, *params: float, confirmation: int = 0) -> None:
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        ts, tc = self.target_system or 1, self.target_component
        self.send(lambda mav: mav.command_long_encode(ts, tc, command, confirmation, *p))

    def command(self, command: int, *params: float, timeout_s: float = 1.5, retries: int = 3) -> None:
        """COMMAND_LONG with retries until its COMMAND_ACK; CommandError unless MAV_RESULT_ACCEPTED."""
        with self.subscription(["COMMAND_ACK"]) as q:
            for attempt in range(retries + 1):
                self.send_command(command, *params, confirmation=attempt)
                deadline = time.monotonic() + timeout_s
                while (left := deadline - time.monotonic()) > 0:
                    try:
                        ack = q.get(timeout=left)
                    except queue.Empty:
                        break
                    if ack.command != command:
                        continue
                    if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
                        deadline = time.monotonic() + timeout_s
                        continue
                    if ack.result != mavlink.MAV_RESULT_ACCEPTED:
                        raise CommandError(
                            f"{_cmd_name(command)} refused: {MAV_RESULT_NAMES.get(ack.result, ack.result)}",
                            int(ack.result),
                        )
                    return
        raise CommandError(
            f"{_cmd_name(command)}: no COMMAND_ACK after {retries + 1} tries{self.signing_hint()}", None
        )

    def signing_hint(self) -> str:
        """Why a silent vehicle may be a signing mismatch ('' when nothing points to one)."""
        if self._signing and self.signature_rejects:
            return (
                f" ({self.signature_rejects} packets refused for their signature: does the vehicle sign "
                "with another key, or not at all?)"
            )
        if not self._signing and self.signed_seen:
            return " (the vehicle signs its packets and may refuse unsigned ones: no signing key was given)"
        return ""

    def set_message_interval(self, msg_id: int, rate_hz: float) -> None:
        self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, float(msg_id), 1e6 / rate_hz)

    def check_cancel(self) -> None:
        """Raise Cancelled once the link's ``cancel`` event is set."""
        if self.cancel is not None and self.cancel.is_set():
            raise Cancelled(f"stopped while waiting on {self.url}")

    # -- state ------------------------------------------------------------------------------------------
    def health(self) -> LinkHealth:
        age = None if self._last_hb_wall_s is None else time.monotonic() - self._last_hb_wall_s
        return LinkHealth(
            connected=age is not None and age <= HEARTBEAT_TIMEOUT_S,
            last_heartbeat_age_s=age,
            packets_received=int(getattr(self.conn, "mav_count", 0)),
            packets_lost=int(getattr(self.conn, "mav_loss", 0)),
            reconnects=self.reconnects,
        )

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        with self._lock, contextlib.suppress(Exception):
            self.conn.close()


def _is_signed(msg: Any) -> bool:
    """A MAVLink 2 packet with the signed flag (incompat_flags bit 0), whether or not it was checked."""
    buf = msg.get_msgbuf()
    return len(buf) > 2 and buf[0] == 0xFD and bool(buf[2] & 0x01)


def _cmd_name(command: int) -> str:
    e = mavlink.enums["MAV_CMD"].get(command)
    return e.name if e is not None else f"command {command}"
