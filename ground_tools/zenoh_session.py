"""Open the ground tools' Zenoh session from command-line endpoints or a Zenoh JSON5 config file.

The session is a ``peer`` (default) or a ``client``. It listens on and connects to exactly the endpoints given
(``--zenoh-listen``, ``--zenoh-connect``, both repeatable, ``<protocol>/<address>`` such as
``tcp/127.0.0.1:7447``) on top of the JSON5 file's settings when ``--zenoh-config`` names one. Multicast
scouting is off unless the JSON5 file turns it on, so a tool only talks to the peers it was told about.
Unreached ``connect`` endpoints are retried every 0.2 s growing to 1 s (unless the file sets
``connect/retry``), so a tool started before the daemon picks it up within about a second.

Example::

    opts = ZenohOptions(connect=("tcp/127.0.0.1:7447",))
    with open_session(opts) as session:
        session.declare_subscriber("skelnav/**", print)
"""

from __future__ import annotations

import argparse
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:  # the zenoh import is deferred: `--help` should not load the native library
    import zenoh

__all__ = [
    "DEFAULT_CONNECT",
    "ZenohOptions",
    "ZenohSessionError",
    "add_zenoh_arguments",
    "options_from_args",
    "build_config",
    "open_session",
]

Mode = Literal["peer", "client"]
_MODES = ("peer", "client")
# <protocol>/<address>[?<metadata>][#<config>], as Zenoh writes it; the address is checked by Zenoh itself.
#: Where a tool connects when given no endpoint and no config file: the bundled daemon config's listener.
DEFAULT_CONNECT = "tcp/127.0.0.1:7447"
#: Connect retries (Zenoh's default grows to 4 s): a tool started before its daemon reaches it within ~1 s.
_CONNECT_RETRY = "{period_init_ms: 200, period_max_ms: 1000, period_increase_factor: 2}"
_ENDPOINT = re.compile(r"^[a-z][a-z0-9+.-]*/[^/?#\s][^\s]*$")


class ZenohSessionError(RuntimeError):
    """A Zenoh session that cannot be configured or opened; the message is one line naming the cause."""


def _check_endpoint(endpoint: str) -> str:
    if not isinstance(endpoint, str) or _ENDPOINT.match(endpoint) is None:
        raise ZenohSessionError(
            f"bad Zenoh endpoint {endpoint!r}: expected <protocol>/<address>, e.g. tcp/127.0.0.1:7447"
        )
    return endpoint


@dataclass(frozen=True, kw_only=True)
class ZenohOptions:
    """How to open the session.

    Attributes
    ----------
    connect : tuple of str
        Endpoints to connect to (``tcp/HOST:PORT``, ...).
    listen : tuple of str
        Endpoints to listen on.
    config_file : Path or None
        A Zenoh JSON5 config file; the endpoints above are set on top of it when given.
    mode : {"peer", "client"} or None
        The session's Zenoh mode; None: the config file's, else ``peer``. A client needs at least one
        ``connect`` endpoint (a router or a peer).
    """

    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: Path | None = None
    mode: Mode | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "connect", tuple(_check_endpoint(e) for e in self.connect))
        object.__setattr__(self, "listen", tuple(_check_endpoint(e) for e in self.listen))
        if self.mode is not None and self.mode not in _MODES:
            raise ZenohSessionError(f"--zenoh-mode must be one of {', '.join(_MODES)}, got {self.mode!r}")
        if self.config_file is not None:
            path = Path(self.config_file)
            if not path.is_file():
                raise ZenohSessionError(f"Zenoh config file not found: {path}")
            object.__setattr__(self, "config_file", path)
        if self.mode == "client" and not self.connect and self.config_file is None:
            raise ZenohSessionError(
                "--zenoh-mode client needs a --zenoh-connect endpoint (a router or a peer)"
            )


def add_zenoh_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--zenoh-connect``, ``--zenoh-listen``, ``--zenoh-config`` and ``--zenoh-mode`` to ``parser``."""
    g = parser.add_argument_group("Zenoh")
    g.add_argument(
        "--zenoh-connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="connect to this endpoint (repeatable; default tcp/127.0.0.1:7447, the bundled daemon's, "
        "when no endpoint or config file is given)",
    )
    g.add_argument(
        "--zenoh-listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="listen on this endpoint, e.g. tcp/127.0.0.1:7448 (repeatable)",
    )
    g.add_argument(
        "--zenoh-config",
        type=Path,
        default=None,
        metavar="FILE.json5",
        help="a Zenoh JSON5 config file; the endpoints above are added on top of it",
    )
    g.add_argument(
        "--zenoh-mode",
        choices=_MODES,
        default=None,
        help="Zenoh session mode (default: the config file's, else peer)",
    )


def options_from_args(ns: argparse.Namespace) -> ZenohOptions:
    """The :class:`ZenohOptions` from parsed ``add_zenoh_arguments`` flags; ZenohSessionError on bad ones.

    With no endpoint and no config file at all, the session connects to :data:`DEFAULT_CONNECT` (where the
    bundled daemon config listens): with multicast scouting off it would otherwise find nobody.
    """
    nothing = not ns.zenoh_connect and not ns.zenoh_listen and ns.zenoh_config is None
    return ZenohOptions(
        connect=(DEFAULT_CONNECT,) if nothing else tuple(ns.zenoh_connect),
        listen=tuple(ns.zenoh_listen),
        config_file=ns.zenoh_config,
        mode=ns.zenoh_mode,
    )


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    # Zenoh appends the Rust source location ("... at /root/.cargo/...rs:615."); it helps nobody here.
    return re.sub(r"\s+at /\S+\.rs:\d+\.?", "", text)[:300]


def build_config(opts: ZenohOptions) -> zenoh.Config:
    """The ``zenoh.Config`` for ``opts``; ZenohSessionError naming what Zenoh refused."""
    import zenoh

    try:
        conf = (
            zenoh.Config.from_file(str(opts.config_file)) if opts.config_file is not None else zenoh.Config()
        )
    except Exception as exc:  # zenoh raises ZError
        raise ZenohSessionError(f"cannot read Zenoh config {opts.config_file}: {_one_line(exc)}") from None
    try:
        if opts.mode is not None or conf.get_json("mode") == "null":
            conf.insert_json5("mode", json.dumps(opts.mode or "peer"))
        if opts.listen:
            conf.insert_json5("listen/endpoints", json.dumps(list(opts.listen)))
        if opts.connect:
            conf.insert_json5("connect/endpoints", json.dumps(list(opts.connect)))
        if conf.get_json("scouting/multicast/enabled") == "null":  # not set by the file: off
            conf.insert_json5("scouting/multicast/enabled", "false")
        if conf.get_json("connect/retry") == "null":  # not set by the file: retry soon (a daemon starting)
            conf.insert_json5("connect/retry", _CONNECT_RETRY)
    except Exception as exc:
        raise ZenohSessionError(f"bad Zenoh endpoint or setting: {_one_line(exc)}") from None
    return conf


def open_session(opts: ZenohOptions) -> zenoh.Session:
    """Open the session; ZenohSessionError (one line) when Zenoh refuses the config or an endpoint."""
    import zenoh

    conf = build_config(opts)
    try:
        return zenoh.open(conf)
    except Exception as exc:
        where = f"listen {list(opts.listen)}, connect {list(opts.connect)}"
        raise ZenohSessionError(f"cannot open the Zenoh session ({where}): {_one_line(exc)}") from None
