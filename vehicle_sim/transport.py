"""Byte transports for the MAVLink endpoint: ``udpout:HOST:PORT``, ``udpin:HOST:PORT``, ``tcpin:HOST:PORT``.

One receive thread waits on every socket with a selector (no polling) and hands each datagram or TCP chunk
to ``on_data(channel, data)``, which says whether it held a valid packet. A :class:`Channel` is one
conversation partner: the udpout target, each sender heard on a udpin socket once it has sent a valid packet
(up to 8, the longest-silent forgotten first), or one accepted TCP client. Each channel has its own parser,
streams and rates. Sending happens on the caller's thread.
"""

from __future__ import annotations

import logging
import selectors
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import count

from vehicle_sim.errors import ConfigError, LinkError

__all__ = ["EndpointSpec", "parse_endpoint", "Channel", "Transport"]

log = logging.getLogger(__name__)

_KINDS = ("udpout", "udpin", "tcpin")
_TCP_SEND_TIMEOUT_S = 0.2
_MAX_UDP_PEERS = 8


@dataclass(frozen=True)
class EndpointSpec:
    kind: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}"


def parse_endpoint(url: str) -> EndpointSpec:
    """``KIND:HOST:PORT``, KIND one of udpout, udpin (alias udp), tcpin; else :class:`ConfigError`."""
    parts = url.split(":")
    if len(parts) != 3:
        raise ConfigError(f"--mavlink wants KIND:HOST:PORT (KIND: {', '.join(_KINDS)}), got {url!r}")
    kind, host, port_s = parts
    kind = "udpin" if kind == "udp" else kind
    if kind not in _KINDS:
        raise ConfigError(f"--mavlink kind must be one of {', '.join(_KINDS)}, got {url!r}")
    try:
        port = int(port_s)
    except ValueError:
        raise ConfigError(f"--mavlink port must be an integer, got {url!r}") from None
    if not 1 <= port <= 65535 or not host:
        raise ConfigError(f"--mavlink needs a host and a port in 1..65535, got {url!r}")
    return EndpointSpec(kind, host, port)


class Channel:
    """Where replies to one partner go; ``send`` is thread-safe and never raises."""

    _ids = count()

    def __init__(self, name: str, sender: Callable[[bytes], bool]) -> None:
        self.cid = next(Channel._ids)
        self.name = name
        self._sender = sender
        self.open = True
        self.bytes_sent = 0

    def send(self, data: bytes) -> None:
        if self.open and self._sender(data):
            self.bytes_sent += len(data)


def _udp_sender(sock: socket.socket, addr: tuple[str, int]) -> Callable[[bytes], bool]:
    def send(data: bytes) -> bool:
        try:
            sock.sendto(data, addr)
            return True
        except OSError:
            return False

    return send


@dataclass
class _UdpPeers:
    """A udpin socket's partners: one channel per sender address, most recently heard last."""

    spec: EndpointSpec
    peers: dict[tuple[str, int], Channel] = field(default_factory=dict)


class Transport:
    """Opens the endpoints, runs the receive thread, tracks channels."""

    def __init__(
        self,
        specs: list[EndpointSpec],
        *,
        on_open: Callable[[Channel], None],
        on_data: Callable[[Channel, bytes], bool],
        on_close: Callable[[Channel], None],
    ) -> None:
        self._specs = specs
        self._on_open = on_open
        self._on_data = on_data
        self._on_close = on_close
        self._sel = selectors.DefaultSelector()
        self._wake_r, self._wake_w = socket.socketpair()
        self._thread: threading.Thread | None = None
        self._stopping = False
        self._sockets: list[socket.socket] = []

    def start(self) -> None:
        self._sel.register(self._wake_r, selectors.EVENT_READ, ("wake", None))
        try:
            for spec in self._specs:
                self._open(spec)
        except OSError as exc:
            self.close()
            raise LinkError(f"cannot open {spec}: {exc.strerror or exc}") from exc
        self._thread = threading.Thread(target=self._run, name="mavlink-rx", daemon=True)
        self._thread.start()

    def _open(self, spec: EndpointSpec) -> None:
        if spec.kind in ("udpout", "udpin"):
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._sockets.append(sock)
            if spec.kind == "udpin":
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                sock.bind((spec.host, spec.port))
                sock.setblocking(False)
                self._sel.register(sock, selectors.EVENT_READ, ("udpin", _UdpPeers(spec)))
            else:
                sock.bind(("127.0.0.1" if spec.host in ("127.0.0.1", "localhost") else "0.0.0.0", 0))
                sock.setblocking(False)
                ch = Channel(str(spec), _udp_sender(sock, (socket.gethostbyname(spec.host), spec.port)))
                self._sel.register(sock, selectors.EVENT_READ, ("udpout", ch))
                self._on_open(ch)
        else:
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self._sockets.append(sock)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind((spec.host, spec.port))
            sock.listen(4)
            sock.setblocking(False)
            self._sel.register(sock, selectors.EVENT_READ, ("listen", spec))

    def _run(self) -> None:
        while not self._stopping:
            for key, _ in self._sel.select():
                kind, data = key.data
                if kind == "wake":
                    return
                try:
                    if kind in ("udpin", "udpout"):
                        self._read_udp(key.fileobj, data)  # type: ignore[arg-type]
                    elif kind == "listen":
                        self._accept(key.fileobj, data)  # type: ignore[arg-type]
                    else:
                        self._read_tcp(key.fileobj, data)  # type: ignore[arg-type]
                except Exception:  # a bad packet must never stop the receiver
                    log.exception("receive error")

    def _read_udp(self, sock: socket.socket, target: Channel | _UdpPeers) -> None:
        for _ in range(64):
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP port unreachable from a udpout target that is not listening yet
                return
            if isinstance(target, Channel):
                self._on_data(target, data)
                continue
            ch = target.peers.pop(addr, None)
            if ch is not None:
                target.peers[addr] = ch  # re-inserted: the dict is ordered by last heard
                self._on_data(ch, data)
                continue
            # A new sender becomes a partner only with a valid (with signing: correctly signed) packet.
            ch = Channel(f"udpin:{addr[0]}:{addr[1]}", _udp_sender(sock, addr))
            self._on_open(ch)
            if not self._on_data(ch, data):
                ch.open = False
                self._on_close(ch)
                continue
            if len(target.peers) >= _MAX_UDP_PEERS:  # forget the longest-silent sender
                old = target.peers.pop(next(iter(target.peers)))
                old.open = False
                self._on_close(old)
            target.peers[addr] = ch

    def _accept(self, lsock: socket.socket, spec: EndpointSpec) -> None:
        try:
            conn, addr = lsock.accept()
        except OSError:
            return
        conn.settimeout(_TCP_SEND_TIMEOUT_S)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

        def send_tcp(data: bytes, conn: socket.socket = conn) -> bool:
            try:
                conn.sendall(data)
                return True
            except OSError:
                return False

        ch = Channel(f"{spec.kind}:{addr[0]}:{addr[1]}", send_tcp)
        self._sel.register(conn, selectors.EVENT_READ, ("tcp", ch))
        self._on_open(ch)

    def _read_tcp(self, conn: socket.socket, ch: Channel) -> None:
        try:
            data = conn.recv(65536)
        except (BlockingIOError, InterruptedError, TimeoutError):
            return
        except OSError:
            data = b""
        if not data:
            self._sel.unregister(conn)
            ch.open = False
            conn.close()
            self._on_close(ch)
            return
        self._on_data(ch, data)

    def close(self) -> None:
        self._stopping = True
        try:
            self._wake_w.send(b"x")
        except OSError:
            pass
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for key in list(self._sel.get_map().values()):
            sock = key.fileobj
            if isinstance(sock, socket.socket):
                sock.close()
        for sock in self._sockets:
            sock.close()
        self._sel.close()
        self._wake_w.close()
