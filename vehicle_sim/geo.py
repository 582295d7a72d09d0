"""Geodesy at the edge: the home NED frame ↔ WGS-84 latitude, longitude, altitude (pymap3d)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymap3d

from vehicle_sim.errors import ConfigError

__all__ = ["Home", "DEFAULT_HOME", "ned_to_geodetic", "geodetic_to_ned"]


@dataclass(frozen=True)
class Home:
    """Home: the origin of the NED frame, on the ground. alt_m is above mean sea level (m)."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lat_deg) and -90.0 < self.lat_deg < 90.0):
            raise ConfigError(f"home latitude must be in (-90, 90) degrees, got {self.lat_deg!r}")
        if not (math.isfinite(self.lon_deg) and -180.0 <= self.lon_deg <= 180.0):
            raise ConfigError(f"home longitude must be in [-180, 180] degrees, got {self.lon_deg!r}")
        if not (math.isfinite(self.alt_m) and -500.0 <= self.alt_m <= 9000.0):
            raise ConfigError(f"home altitude must be in [-500, 9000] m, got {self.alt_m!r}")


DEFAULT_HOME = Home(-35.363261, 149.165230, 584.0)
"""The default home: ArduPilot SITL's CMAC field near Canberra (the ``--home-*`` flags' defaults)."""


def ned_to_geodetic(pos_ned_m: tuple[float, float, float], home: Home) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m AMSL) of a point given in the home NED frame (m).

    North and east go through pymap3d on the ellipsoid; the altitude is home's minus the NED down
    component, so that "altitude above home" and −z agree exactly (no Earth-curvature drop).
    """
    lat, lon, _ = pymap3d.ned2geodetic(
        pos_ned_m[0], pos_ned_m[1], 0.0, home.lat_deg, home.lon_deg, home.alt_m
    )
    return float(lat), float(lon), home.alt_m - pos_ned_m[2]


def geodetic_to_ned(lat_deg: float, lon_deg: float, alt_m: float, home: Home) -> tuple[float, float, float]:
    """The home-NED position (m) of (lat_deg, lon_deg, alt_m AMSL); the inverse of ned_to_geodetic."""
    n, e, _ = pymap3d.geodetic2ned(lat_deg, lon_deg, home.alt_m, home.lat_deg, home.lon_deg, home.alt_m)
    return float(n), float(e), home.alt_m - alt_m
