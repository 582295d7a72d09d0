"""Serve the recorder's channels live to the Foxglove app over its WebSocket protocol (foxglove-sdk's server).

The server binds 127.0.0.1 only and speaks the subprotocol :data:`SUBPROTOCOL`. In the Foxglove app: *Open
connection* → *Foxglove WebSocket* → ``ws://127.0.0.1:PORT``. Every channel logged on the recorder's
``foxglove.Context`` (raw ``skelnav/...`` keys and the well-known ``/skelnav/<v>/...`` topics) is advertised.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import foxglove

__all__ = ["DEFAULT_PORT", "SUBPROTOCOL", "FoxgloveWsError", "LiveServer", "start_live_server"]

#: Foxglove's conventional WebSocket port.
DEFAULT_PORT = 8765
#: The WebSocket subprotocol foxglove-sdk 0.30 speaks (older servers spoke ``foxglove.websocket.v1``).
SUBPROTOCOL = "foxglove.sdk.v1"
_HOST = "127.0.0.1"


class FoxgloveWsError(RuntimeError):
    """The WebSocket server could not start (port in use, bad port); the message says which."""


@dataclass
class LiveServer:
    """A running server: its ``port`` (the one bound, also when 0 was asked) and ``url``."""

    server: foxglove.WebSocketServer
    port: int

    @property
    def url(self) -> str:
        return f"ws://{_HOST}:{self.port}"

    def stop(self) -> None:
        self.server.stop()


def start_live_server(
    context: foxglove.Context, *, port: int = DEFAULT_PORT, name: str = "skelnav"
) -> LiveServer:
    """Start foxglove-sdk's WebSocket server on 127.0.0.1:``port`` (0: a free port) for ``context``.

    Raises
    ------
    FoxgloveWsError
        When ``port`` is outside 0-65535 or cannot be bound.
    """
    import foxglove

    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise FoxgloveWsError(f"--foxglove-ws port must be 0-65535, got {port!r}")
    try:
        server = foxglove.start_server(name=name, host=_HOST, port=port, context=context)
    except Exception as exc:  # the SDK raises RuntimeError with the OS error
        raise FoxgloveWsError(f"cannot serve Foxglove WebSocket on {_HOST}:{port}: {exc}") from None
    bound = server.port() if callable(server.port) else server.port
    return LiveServer(server=server, port=int(bound))
