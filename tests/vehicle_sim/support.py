"""Test support: free loopback ports in 15000–15999, a simulator subprocess, a pymavlink ground station."""

from __future__ import annotations

import os
import random
import select
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

os.environ["MAVLINK20"] = "1"  # pymavlink picks MAVLink 2 dialects only when this is set before import

from pymavlink import mavutil  # noqa: E402

from companion.mavlink.mission_client import encode_mission_item  # noqa: E402
from companion.mavlink.mission_items import (  # noqa: E402
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    ned_mission_item,
)

_ENCODER = mavutil.mavlink.MAVLink(None)  # builds unpacked messages; each send packs them on its own link

from vehicle_sim.geo import DEFAULT_HOME  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
HOME = (DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_m)
"""The simulator's default home (lat_deg, lon_deg, alt_m AMSL), as pymap3d's geodetic origin arguments."""
GCS_SYSID = 255
GCS_COMPID = 190


_RECENT_PORTS: deque[int] = deque(maxlen=64)  # the ports free_port gave out last, never given again soon


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A port in 15000–15999 that is free for ``kind`` (UDP or TCP) on 127.0.0.1 right now, and none of
    the last 64 this process was given: a test that asks for several gets distinct ones (two drawn at
    random alone coincide once in a thousand, and a GCS bound to the simulator's own port then reads
    another GCS's packets)."""
    rng = random.Random(os.getpid() ^ time.monotonic_ns())
    for _ in range(200):
        port = rng.randint(15000, 15999)
        if port in _RECENT_PORTS:
            continue
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
        # the other transport too, so that a port serves UDP and TCP tests alike
        other = socket.SOCK_STREAM if kind == socket.SOCK_DGRAM else socket.SOCK_DGRAM
        with socket.socket(socket.AF_INET, other) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
        _RECENT_PORTS.append(port)
        return port
    raise RuntimeError("no free port in 15000-15999")


class SimProcess:
    """``python -m vehicle_sim`` in a subprocess; stderr is collected in the background."""

    def __init__(self, args: list[str]) -> None:
        self.args = args
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "vehicle_sim", *args],
            cwd=REPO,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.stderr_lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.stderr_lines.append(line.rstrip("\n"))

    def stop(self, timeout_s: float = 10.0) -> str:
        """Terminate (SIGTERM), wait, and return the whole stderr."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=timeout_s)
        self._reader.join(timeout=timeout_s)
        return "\n".join(self.stderr_lines)


class Gcs:
    """A pymavlink ground station that sends a 2 Hz heartbeat from a background thread."""

    def __init__(self, url: str, *, heartbeat: bool = True, signing_key: bytes | None = None) -> None:
        self.conn = mavutil.mavlink_connection(
            url,
            source_system=GCS_SYSID,
            source_component=GCS_COMPID,
            dialect="ardupilotmega",
            autoreconnect=False,
        )
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True)
        self.mav = self.conn.mav
        self._stop = threading.Event()
        self._hb: threading.Thread | None = None
        # One MAVLink object is not thread-safe: with signing, parsing a packet raises the outgoing timestamp
        # (read-max-write) while the heartbeat thread's pack increments it, and a lost update makes the next
        # message reuse a timestamp, which the simulator rightly drops as a replay (a signed COMMAND_LONG
        # went unanswered in ~1 of 12 runs). Packing and parsing both hold this lock.
        self._lock = threading.Lock()
        if heartbeat:
            self.start_heartbeat()

    def start_heartbeat(self) -> None:
        self._stop.clear()
        self._hb = threading.Thread(target=self._beat, daemon=True)
        self._hb.start()

    def stop_heartbeat(self) -> None:
        self._stop.set()
        if self._hb is not None:
            self._hb.join(timeout=2.0)

    def _beat(self) -> None:
        while not self._stop.is_set():
            self.send(
                lambda: self.mav.heartbeat_send(
                    mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
                )
            )
            self._stop.wait(0.5)

    def send(self, fn: Callable[[], None]) -> None:
        with self._lock:
            fn()

    def wait(
        self, mtype: str | list[str], *, timeout_s: float = 5.0, cond: Callable[[object], bool] | None = None
    ) -> object | None:
        """The first message of ``mtype`` (meeting ``cond``) within ``timeout_s``, else None."""
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            with self._lock:  # parse what has arrived; wait outside the lock, so the heartbeat thread gets it
                m = self.conn.recv_match(type=mtype, blocking=False)
            if m is None:
                self._wait_readable(min(left, 0.1))
                continue
            if cond is None or cond(m):
                return m

    def _wait_readable(self, timeout_s: float) -> None:
        """Until the link's socket has data (or ``timeout_s``): a blocking wait that holds no lock."""
        fd = getattr(self.conn, "fd", None)
        if fd is None:
            time.sleep(min(timeout_s, 0.005))
            return
        select.select([fd], [], [], timeout_s)

    def drain(self, max_messages: int = 100_000) -> int:
        """Read and drop what is queued on the link now; the count. A socket left unread for seconds fills
        up with telemetry, and the kernel then drops new datagrams, replies included."""
        n = 0
        with self._lock:
            while n < max_messages and self.conn.recv_match(blocking=False) is not None:
                n += 1
        return n

    def wait_heartbeat(self, timeout_s: float = 10.0) -> object:
        hb = self.wait("HEARTBEAT", timeout_s=timeout_s, cond=lambda m: m.get_srcComponent() == 1)
        assert hb is not None, "no HEARTBEAT from the simulator"
        return hb

    def command(self, command: int, *params: float, timeout_s: float = 5.0) -> int:
        """Send COMMAND_LONG to (1, 1) and return the COMMAND_ACK result."""
        p = list(params) + [0.0] * (7 - len(params))
        self.send(lambda: self.mav.command_long_send(1, 1, command, 0, *p))
        ack = self.wait("COMMAND_ACK", timeout_s=timeout_s, cond=lambda m: m.command == command)
        assert ack is not None, f"no COMMAND_ACK for command {command}"
        return int(ack.result)

    def set_mode(self, mode: int) -> int:
        return self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, mode)

    def close(self) -> None:
        self.stop_heartbeat()
        self.conn.close()


def ned_item(
    seq: int,
    north_m: float,
    east_m: float,
    alt_m: float,
    *,
    command: int = MAV_CMD_NAV_WAYPOINT,
    frame: int = MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    hold_s: float = 0.0,
    radius_m: float = 1.0,
) -> object:
    """A MISSION_ITEM_INT to (1, 1) at a point given in metres from HOME (for ``gcs.mav.send``), built by the
    companion's mission code."""
    item = ned_mission_item(
        seq, north_m, east_m, alt_m, home_geo=HOME, command=command, frame=frame, hold_s=hold_s,
        radius_m=radius_m,
    )  # fmt: skip
    return encode_mission_item(_ENCODER, item=item, target=(1, 1))


def upload(gcs: Gcs, items: list, *, timeout_s: float = 10.0) -> int:
    """Upload ``items`` the way a ground station does; return the final MISSION_ACK type."""
    gcs.send(lambda: gcs.mav.mission_count_send(1, 1, len(items), 0))
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = gcs.wait(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], timeout_s=2.0)
        if m is None:
            continue
        if m.get_type() == "MISSION_ACK":
            return int(m.type)
        gcs.send(lambda m=m: gcs.mav.send(items[m.seq]))
    raise AssertionError("mission upload did not finish")


def download(gcs: Gcs, *, timeout_s: float = 5.0) -> list:
    gcs.send(lambda: gcs.mav.mission_request_list_send(1, 1, 0))
    cnt = gcs.wait("MISSION_COUNT", timeout_s=timeout_s)
    assert cnt is not None
    out = []
    for seq in range(cnt.count):
        gcs.send(lambda seq=seq: gcs.mav.mission_request_int_send(1, 1, seq, 0))
        it = gcs.wait("MISSION_ITEM_INT", timeout_s=timeout_s, cond=lambda m, seq=seq: m.seq == seq)
        assert it is not None, f"no item {seq}"
        out.append(it)
    gcs.send(lambda: gcs.mav.mission_ack_send(1, 1, 0, 0))
    return out
