"""Test support for the companion daemon's fault, multi-vehicle and interoperability tests.

* :class:`UdpRelay`: a real UDP relay on 127.0.0.1 between a simulator (``udpout`` to the relay) and a
  companion (``udpin``), dropping a share of the datagrams each way with a seeded RNG, pausable (drops
  everything), and logging every MAVLink message the companion sent (even the dropped ones).
* :class:`DaemonProcess`: ``python -m companion ...`` in a subprocess, its PID kept, stderr collected.
* :class:`ZenohCollector`: a plain ``zenoh`` session on explicit endpoints (multicast scouting off) that
  keeps every sample under ``skelnav/**``, decoded.
* :func:`write_config`: a companion TOML for one test.
"""

from __future__ import annotations

import json
import os
import random
import secrets
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

os.environ["MAVLINK20"] = "1"  # pymavlink picks MAVLink 2 dialects only when this is set before import

from pymavlink import mavutil  # noqa: E402

from tests.vehicle_sim.support import REPO, SimProcess  # noqa: E402

__all__ = [
    "REPO",
    "DEFAULT_MAP",
    "VEHICLE_TOML",
    "UdpRelay",
    "DaemonProcess",
    "ZenohCollector",
    "Sample",
    "write_config",
    "vehicle_config",
    "zenoh_port",
    "local_port",
    "unique_id",
    "start_sim",
    "wait_until",
]

DEFAULT_MAP = REPO / "companion" / "data" / "default_map.png"
VEHICLE_TOML = REPO / "configs" / "vehicle.toml"
DEFAULT_HOME_PX = (13, 53)  # as configs/companion.toml: the disc of the vehicle reaches the goal from here
DEFAULT_GOAL_PX = (77, 120)


def wait_until(cond: Callable[[], Any], timeout_s: float, what: str, *, period_s: float = 0.02) -> Any:
    """Poll ``cond`` until it returns something truthy (returned); AssertionError naming ``what`` after
    ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        got = cond()
        if got:
            return got
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(period_s)


_GIVEN: set[int] = set()


def local_port() -> int:
    """A port free for both UDP and TCP on 127.0.0.1, picked by the kernel from its ephemeral range.

    Not ``tests.vehicle_sim.support.free_port``'s 15000-15999, where the other test modules draw theirs:
    a daemon of another test run that connects to a port this test listens on would mix its telemetry
    in (seen once, with a Zenoh port).
    """
    for _ in range(100):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = int(s.getsockname()[1])
        if port in _GIVEN:  # one test asks for several: never the same one twice
            continue
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as t:
            try:
                t.bind(("127.0.0.1", port))
            except OSError:
                continue
        _GIVEN.add(port)
        return port
    raise RuntimeError("no free loopback port")


zenoh_port = local_port


def unique_id(prefix: str) -> str:
    """A vehicle id no other test run uses: its Zenoh keys are this test's alone."""
    return f"{prefix}-{secrets.token_hex(3)}"


# -- the relay ------------------------------------------------------------------------------------------
class UdpRelay:
    """A UDP relay: the simulator sends to :attr:`vehicle_port` (``--mavlink udpout:127.0.0.1:PORT``), the
    relay forwards to the companion listening on ``companion_port`` (``udpin:127.0.0.1:PORT``) and back.

    ``loss`` is the probability of dropping each datagram, drawn per datagram and direction from
    ``random.Random(seed)``; :meth:`pause` drops everything until :meth:`resume`. :attr:`up` logs every
    MAVLink message the companion sent, ``(wall time, message, passed)``, parsed before the drop.
    """

    def __init__(self, companion_port: int, *, loss: float = 0.0, seed: int = 0) -> None:
        if not 0.0 <= loss < 1.0:
            raise ValueError(f"loss must be in [0, 1), got {loss!r}")
        self.companion_port = companion_port
        self.loss = loss
        self._rng = random.Random(seed)
        self._vehicle_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._vehicle_sock.bind(("127.0.0.1", 0))
        self.vehicle_port = int(self._vehicle_sock.getsockname()[1])
        self._companion_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._companion_sock.bind(("127.0.0.1", 0))
        self._vehicle_addr: tuple[str, int] | None = None
        self._paused = threading.Event()
        self.pause_when: Callable[[Any], bool] | None = None  # a companion message that cuts the link
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._parser = mavutil.mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self.up: list[tuple[float, Any, bool]] = []
        self.counts = {"up_in": 0, "up_dropped": 0, "down_in": 0, "down_dropped": 0}
        self._thread = threading.Thread(target=self._run, name="udp-relay", daemon=True)
        self._thread.start()

    def pause(self) -> None:
        self._paused.set()

    def resume(self) -> None:
        self._paused.clear()

    def _drop(self) -> bool:
        if self._paused.is_set():
            return True
        return self.loss > 0.0 and self._rng.random() < self.loss

    def _run(self) -> None:
        socks = [self._vehicle_sock, self._companion_sock]
        while not self._stop.is_set():
            ready, _, _ = select.select(socks, [], [], 0.05)
            for s in ready:
                try:
                    data, addr = s.recvfrom(65535)
                except OSError:
                    continue
                if s is self._vehicle_sock:
                    self._vehicle_addr = addr
                    self.counts["down_in"] += 1
                    if self._drop():
                        self.counts["down_dropped"] += 1
                        continue
                    self._send(self._companion_sock, data, ("127.0.0.1", self.companion_port))
                else:
                    self.counts["up_in"] += 1
                    msgs = self._parse_up(data)
                    if self.pause_when is not None and any(self.pause_when(m) for m in msgs):
                        self._paused.set()
                    dropped = self._drop()
                    self._log_up(msgs, passed=not dropped)
                    if dropped:
                        self.counts["up_dropped"] += 1
                        continue
                    if self._vehicle_addr is not None:
                        self._send(self._vehicle_sock, data, self._vehicle_addr)

    @staticmethod
    def _send(sock: socket.socket, data: bytes, addr: tuple[str, int]) -> None:
        try:
            sock.sendto(data, addr)
        except OSError:  # nobody listening there (yet): UDP loses it
            pass

    def _parse_up(self, data: bytes) -> list[Any]:
        try:
            msgs = self._parser.parse_buffer(data) or []
        except Exception:  # a datagram the parser cannot read is still relayed
            return []
        return [m for m in msgs if m.get_type() != "BAD_DATA"]

    def _log_up(self, msgs: list[Any], *, passed: bool) -> None:
        now = time.time()
        with self._lock:
            self.up.extend((now, m, passed) for m in msgs)

    def sent(self, msg_type: str, *, since: float = 0.0, cond: Callable[[Any], bool] | None = None) -> list:
        """The companion's messages of ``msg_type`` seen by the relay since wall time ``since`` (dropped or
        not)."""
        with self._lock:
            return [
                m
                for t, m, _ in self.up
                if t >= since and m.get_type() == msg_type and (cond is None or cond(m))
            ]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._vehicle_sock.close()
        self._companion_sock.close()


# -- processes ------------------------------------------------------------------------------------------
def start_sim(*args: str) -> SimProcess:
    """``python -m vehicle_sim ARGS`` (stop it with ``.stop()`` in a ``finally``)."""
    return SimProcess(list(args))


class DaemonProcess:
    """``python -m companion ARGS`` in a subprocess; :attr:`pid` is its process id, ``lines`` its stderr."""

    def __init__(self, *args: str) -> None:
        self.args = list(args)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "companion", *args],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        self.pid = self.proc.pid
        self.lines: list[str] = []
        self.out_lines: list[str] = []
        self._pumps = [
            threading.Thread(target=self._pump, args=(self.proc.stderr, self.lines), daemon=True),
            threading.Thread(target=self._pump, args=(self.proc.stdout, self.out_lines), daemon=True),
        ]
        for t in self._pumps:
            t.start()

    @staticmethod
    def _pump(stream: Any, into: list[str]) -> None:
        for line in stream:
            into.append(line.rstrip("\n"))

    @property
    def stderr(self) -> str:
        return "\n".join(self.lines)

    def wait_line(self, needle: str, timeout_s: float) -> str:
        """The first stderr line holding ``needle``; AssertionError after ``timeout_s`` or at exit."""

        def find() -> str | None:
            for line in list(self.lines):
                if needle in line:
                    return line
            if self.proc.poll() is not None:
                time.sleep(0.2)  # the reader threads catch the last lines
                hits = [x for x in self.lines if needle in x]
                if not hits:
                    raise AssertionError(f"exited {self.proc.returncode} without {needle!r}: {self.lines}")
                return hits[0]
            return None

        return wait_until(find, timeout_s, f"{needle!r} from the companion")

    def wait(self, timeout_s: float) -> int:
        """The exit code; on a timeout the process is killed and AssertionError raised."""
        try:
            rc = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(
                f"companion did not exit within {timeout_s:g} s; stderr:\n{self.stderr}"
            ) from None
        for t in self._pumps:
            t.join(timeout=5.0)
        return int(rc)

    def send_signal(self, signum: int) -> None:
        os.kill(self.pid, signum)

    def kill(self) -> None:
        """SIGKILL by PID (when it still runs) and reap."""
        if self.proc.poll() is None:
            os.kill(self.pid, signal.SIGKILL)
            self.proc.wait(timeout=10.0)

    def stop(self) -> None:
        """SIGTERM, then SIGKILL after 10 s; always reaps."""
        if self.proc.poll() is None:
            os.kill(self.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                self.kill()


# -- Zenoh ------------------------------------------------------------------------------------------------
def zenoh_conf(*, mode: str = "peer", connect: tuple[str, ...] = (), listen: tuple[str, ...] = ()) -> Any:
    """A plain ``zenoh.Config`` on exactly these endpoints, multicast scouting off."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


@dataclass(frozen=True)
class Sample:
    key: str
    body: dict[str, Any]
    t_wall_s: float


class ZenohCollector:
    """A Zenoh session that keeps every sample under ``key_expr`` (JSON decoded) in arrival order."""

    def __init__(
        self,
        *,
        mode: str = "peer",
        connect: tuple[str, ...] = (),
        listen: tuple[str, ...] = (),
        key_expr: str = "skelnav/**",
    ) -> None:
        import zenoh

        self.session = zenoh.open(zenoh_conf(mode=mode, connect=connect, listen=listen))
        self.samples: list[Sample] = []
        self._cond = threading.Condition()
        self._sub = self.session.declare_subscriber(key_expr, self._on_sample)

    def _on_sample(self, sample: Any) -> None:  # a Zenoh thread
        try:
            body = json.loads(sample.payload.to_bytes())
        except ValueError:
            body = {"undecodable": True}
        with self._cond:
            self.samples.append(Sample(str(sample.key_expr), body, time.time()))
            self._cond.notify_all()

    def snapshot(self) -> list[Sample]:
        with self._cond:
            return list(self.samples)

    def events(self, vehicle_id: str) -> list[dict[str, Any]]:
        key = f"skelnav/{vehicle_id}/events"
        return [s.body for s in self.snapshot() if s.key == key]

    def kinds(self, vehicle_id: str) -> list[str]:
        return [e["kind"] for e in self.events(vehicle_id)]

    def wait_for(self, pred: Callable[[Sample], bool], timeout_s: float, what: str) -> Sample:
        """The first sample (already here or still to come) meeting ``pred``."""
        deadline = time.monotonic() + timeout_s
        seen = 0
        with self._cond:
            while True:
                for s in self.samples[seen:]:
                    if pred(s):
                        return s
                seen = len(self.samples)
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
                self._cond.wait(timeout=min(left, 0.1))

    def wait_event(self, vehicle_id: str, kind: str, timeout_s: float) -> dict[str, Any]:
        key = f"skelnav/{vehicle_id}/events"
        s = self.wait_for(
            lambda s: s.key == key and s.body.get("kind") == kind, timeout_s, f"event {kind} of {vehicle_id}"
        )
        return s.body

    def put(self, key: str, payload: bytes) -> None:
        self.session.put(key, payload)

    def get(self, key: str, timeout_s: float = 5.0) -> list[tuple[str, dict[str, Any]]]:
        """A Zenoh ``get``: every reply's key and decoded JSON."""
        out = []
        for reply in self.session.get(key, timeout=timeout_s):
            if reply.ok is not None:
                out.append((str(reply.ok.key_expr), json.loads(reply.ok.payload.to_bytes())))
        return out

    def close(self) -> None:
        try:
            self._sub.undeclare()
        finally:
            self.session.close()


# -- config files -----------------------------------------------------------------------------------------
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str | Path):
        return json.dumps(str(v))
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML for {v!r}")


def write_config(
    path: Path,
    *,
    url: str,
    vehicle_id: str = "sim1",
    zenoh: dict[str, Any] | None = None,
    mission: dict[str, Any] | None = None,
    mavlink: dict[str, Any] | None = None,
    placement: dict[str, Any] | None = None,
    map_file: Path = DEFAULT_MAP,
    planner: dict[str, Any] | None = None,
    extra: str = "",
) -> Path:
    """A companion TOML at ``path``: the bundled map and query (as ``configs/companion.toml``), the link
    ``url`` with short timeouts, and each table updated with the given keys. ``zenoh=None``: Zenoh off."""
    tables: dict[str, dict[str, Any]] = {
        "map": {"file": map_file},
        "planner": {"method": "skelunet", "k": 6, **(planner or {})},
        "mission": {"goal_px": list(DEFAULT_GOAL_PX), "alt_rel_m": 2.0, "speed_m_s": 1.0, "end": "land"},
        "placement": {"home_px": list(DEFAULT_HOME_PX), "heading_deg": 0.0},
        "mavlink": {"url": url, "connect_timeout_s": 20.0, "home_timeout_s": 10.0},
        "zenoh": {"enabled": False} if zenoh is None else zenoh,
    }
    tables["mission"].update(mission or {})
    tables["mission"] = {k: v for k, v in tables["mission"].items() if v is not None}
    tables["mavlink"].update(mavlink or {})
    if placement is not None:
        tables["placement"] = placement
    lines = [f"vehicle_id = {_toml_value(vehicle_id)}", ""]
    for name, table in tables.items():
        lines.append(f"[{name}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
        lines.append("")
    path.write_text("\n".join(lines) + extra, encoding="utf-8")
    return path


def vehicle_config(path: Path, **autopilot: float) -> Path:
    """``configs/vehicle.toml`` with keys of its ``[autopilot]`` table replaced (e.g. ``gcs_timeout_s``)."""
    out = []
    section = ""
    for line in VEHICLE_TOML.read_text(encoding="utf-8").splitlines():
        stripped = line.strip()
        if stripped.startswith("["):
            section = stripped
        key = stripped.split("=", 1)[0].strip()
        if section == "[autopilot]" and "=" in stripped and key in autopilot:
            line = f"{key} = {autopilot[key]!r}"
        out.append(line)
    path.write_text("\n".join(out) + "\n", encoding="utf-8")
    return path
