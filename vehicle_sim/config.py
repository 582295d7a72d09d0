"""The simulator's run-time configuration (one field per command-line flag) and the signing-key file rule."""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

from vehicle_sim.errors import ConfigError
from vehicle_sim.geo import DEFAULT_HOME, Home
from vehicle_sim.params import default_config_path
from vehicle_sim.transport import parse_endpoint
from vehicle_sim.vehicle import AUTOPILOT_DT_S

__all__ = ["SimConfig", "load_signing_key"]


@dataclass(frozen=True)
class SimConfig:
    """Everything ``python -m vehicle_sim`` takes; each field is one ``--flag``."""

    mavlink: tuple[str, ...] = field(
        default=("udpout:127.0.0.1:14550",),
        metadata={"help": "link KIND:HOST:PORT, KIND udpout|udpin|tcpin; repeatable"},
    )
    system_id: int = field(default=1, metadata={"help": "MAVLink system id"})
    component_id: int = field(default=1, metadata={"help": "MAVLink component id"})
    speedup: float = field(default=1.0, metadata={"help": "simulated seconds per wall second, lockstep"})
    home_lat_deg: float = field(default=DEFAULT_HOME.lat_deg, metadata={"help": "home latitude, degrees"})
    home_lon_deg: float = field(default=DEFAULT_HOME.lon_deg, metadata={"help": "home longitude, degrees"})
    home_alt_m: float = field(
        default=DEFAULT_HOME.alt_m, metadata={"help": "home altitude above mean sea level, m"}
    )
    home_yaw_deg: float = field(default=0.0, metadata={"help": "initial heading, degrees from north"})
    vehicle_id: str = field(default="sim1", metadata={"help": "id in the Zenoh key skelnav/<id>/truth/state"})
    vehicle_config: Path = field(default=default_config_path(), metadata={"help": "vehicle TOML file"})
    signing_key: Path | None = field(
        default=None,
        metadata={"help": "MAVLink 2 signing key file: 64 hex digits, or a passphrase hashed with SHA-256"},
    )
    zenoh_listen: tuple[str, ...] = field(default=(), metadata={"help": "Zenoh listen endpoint; repeatable"})
    zenoh_connect: tuple[str, ...] = field(
        default=(), metadata={"help": "Zenoh connect endpoint; repeatable"}
    )
    truth_rate_hz: float = field(default=50.0, metadata={"help": "ground-truth publish rate, simulated Hz"})
    duration_s: float | None = field(
        default=None, metadata={"help": "stop after this many simulated seconds"}
    )
    log_level: str = field(default="warning", metadata={"help": "debug|info|warning|error"})

    def __post_init__(self) -> None:
        if not self.mavlink:
            raise ConfigError("at least one --mavlink link is needed")
        for url in self.mavlink:
            parse_endpoint(url)
        for name in ("system_id", "component_id"):
            v = getattr(self, name)
            if not 1 <= v <= 255:
                raise ConfigError(f"--{name.replace('_', '-')} must be in 1..255, got {v!r}")
        if not (math.isfinite(self.speedup) and 0.01 <= self.speedup <= 1000.0):
            raise ConfigError(f"--speedup must be in [0.01, 1000], got {self.speedup!r}")
        Home(self.home_lat_deg, self.home_lon_deg, self.home_alt_m)
        if not math.isfinite(self.home_yaw_deg):
            raise ConfigError(f"--home-yaw-deg must be finite, got {self.home_yaw_deg!r}")
        if not self.vehicle_id or any(c in self.vehicle_id for c in "/*$?# "):
            raise ConfigError(
                f"--vehicle-id must be non-empty without / * $ ? # or spaces, got {self.vehicle_id!r}"
            )
        if not (math.isfinite(self.truth_rate_hz) and 0.0 < self.truth_rate_hz <= 1.0 / AUTOPILOT_DT_S):
            raise ConfigError(
                f"--truth-rate-hz must be in (0, {1.0 / AUTOPILOT_DT_S:g}], got {self.truth_rate_hz!r}"
            )
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s > 0.0):
            raise ConfigError(f"--duration-s must be > 0, got {self.duration_s!r}")
        if self.log_level not in ("debug", "info", "warning", "error"):
            raise ConfigError(f"--log-level must be debug, info, warning or error, got {self.log_level!r}")


def load_signing_key(path: Path) -> bytes:
    """The 32-byte key in ``path``: 64 hex digits as-is, else a passphrase hashed with SHA-256."""
    try:
        raw = path.read_bytes().strip()
    except OSError as exc:
        raise ConfigError(f"cannot read signing key {str(path)!r}: {exc.strerror}") from exc
    if not raw:
        raise ConfigError(f"signing key file {str(path)!r} is empty")
    try:
        text = raw.decode("ascii")
        if len(text) == 64:
            return bytes.fromhex(text)
    except (UnicodeDecodeError, ValueError):
        pass
    return hashlib.sha256(raw).digest()
