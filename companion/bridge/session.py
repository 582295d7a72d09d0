"""Opening the companion's Zenoh session: a JSON5 config file, or a peer/client on explicit endpoints."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from companion.errors import InputError, SkelNavError

__all__ = ["open_session", "zenoh_config", "ZenohError"]


class ZenohError(SkelNavError):
    """A Zenoh session that cannot be opened (a bad endpoint, a port in use)."""


def zenoh_config(
    *,
    mode: str = "peer",
    connect: tuple[str, ...] = (),
    listen: tuple[str, ...] = (),
    config_file: Path | None = None,
) -> Any:  # -> zenoh.Config
    """A Zenoh config: ``config_file`` as it is, else ``mode`` on exactly ``connect``/``listen`` with
    multicast scouting off (nothing on the network is found unless named)."""
    import zenoh  # a native extension: loaded only by what talks to Zenoh

    if config_file is not None:
        try:
            return zenoh.Config.from_file(str(config_file))
        except Exception as exc:  # zenoh.ZError
            raise InputError(f"bad Zenoh config file {config_file}: {exc}") from None
    conf = zenoh.Config()
    try:
        conf.insert_json5("mode", json.dumps(mode))
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
        conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
        conf.insert_json5("scouting/multicast/enabled", "false")
    except Exception as exc:
        raise InputError(
            f"bad Zenoh endpoint in connect {list(connect)} / listen {list(listen)}: {exc}"
        ) from None
    return conf


def open_session(conf: Any) -> Any:  # -> zenoh.Session
    import zenoh

    try:
        return zenoh.open(conf)
    except Exception as exc:
        raise ZenohError(f"cannot open the Zenoh session: {exc}") from None
