"""The map frame on the globe: map metres ↔ WGS-84 latitude, longitude (pymap3d).

A map is anchored by one point: the map-frame point ``anchor_m`` (metres, the ROS map frame of the grid: x
to the image's right, y up) lies at the geodetic point (``lat_deg``, ``lon_deg``, ``alt_msl_m``), and the
map's +y axis points at compass bearing ``heading_deg`` (clockwise from north; 0 puts x east and y north).
Horizontal conversions go through pymap3d's local East-North-Up frame at the anchor on the WGS-84
ellipsoid; altitudes stay relative (a mission flies at a height above home), so no curvature drop is
applied to them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymap3d

__all__ = ["MapAnchor"]


@dataclass(frozen=True)
class MapAnchor:
    """Where the map frame sits on the globe (see the module docstring)."""

    lat_deg: float
    lon_deg: float
    alt_msl_m: float = 0.0
    heading_deg: float = 0.0
    anchor_m: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lat_deg) and -90.0 < self.lat_deg < 90.0):
            raise ValueError(f"anchor latitude must be in (-90, 90) degrees, got {self.lat_deg!r}")
        if not (math.isfinite(self.lon_deg) and -180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"anchor longitude must be in [-180, 180] degrees, got {self.lon_deg!r}")
        if not (math.isfinite(self.alt_msl_m) and -500.0 <= self.alt_msl_m <= 9000.0):
            raise ValueError(f"anchor altitude must be in [-500, 9000] m, got {self.alt_msl_m!r}")
        if not math.isfinite(self.heading_deg):
            raise ValueError(f"anchor heading must be finite, got {self.heading_deg!r}")
        if len(self.anchor_m) != 2 or not all(math.isfinite(v) for v in self.anchor_m):
            raise ValueError(f"anchor_m must be two finite metres, got {self.anchor_m!r}")
        object.__setattr__(self, "anchor_m", (float(self.anchor_m[0]), float(self.anchor_m[1])))

    # map (x, y) → (east, north) about the anchor: the +y axis at bearing θ, the +x axis at θ + 90°.
    def _rot(self) -> tuple[float, float]:
        th = math.radians(self.heading_deg)
        return math.cos(th), math.sin(th)

    def map_to_enu_m(self, xy_m: np.ndarray) -> np.ndarray:
        """Map-frame points (N, 2) metres → (N, 2) (east, north) metres from the anchor."""
        xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        c, s = self._rot()
        dx = xy[:, 0] - self.anchor_m[0]
        dy = xy[:, 1] - self.anchor_m[1]
        return np.stack([dx * c + dy * s, -dx * s + dy * c], axis=1)

    def enu_to_map_m(self, en_m: np.ndarray) -> np.ndarray:
        """(N, 2) (east, north) metres from the anchor → map-frame points (N, 2) metres."""
        en = np.asarray(en_m, dtype=float).reshape(-1, 2)
        c, s = self._rot()
        e, n = en[:, 0], en[:, 1]
        return np.stack([e * c - n * s + self.anchor_m[0], e * s + n * c + self.anchor_m[1]], axis=1)

    def map_to_geodetic(self, xy_m: np.ndarray) -> np.ndarray:
        """Map-frame points (N, 2) metres → (N, 2) (lat_deg, lon_deg)."""
        en = self.map_to_enu_m(xy_m)
        lat, lon, _ = pymap3d.enu2geodetic(
            en[:, 0], en[:, 1], np.zeros(len(en)), self.lat_deg, self.lon_deg, self.alt_msl_m
        )
        return np.stack([np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)], axis=1).reshape(-1, 2)

    def geodetic_to_map(self, latlon_deg: np.ndarray) -> np.ndarray:
        """(N, 2) (lat_deg, lon_deg) → map-frame points (N, 2) metres (on the anchor's altitude)."""
        ll = np.asarray(latlon_deg, dtype=float).reshape(-1, 2)
        e, n, _ = pymap3d.geodetic2enu(
            ll[:, 0], ll[:, 1], np.full(len(ll), self.alt_msl_m), self.lat_deg, self.lon_deg, self.alt_msl_m
        )
        en = np.stack([np.asarray(e, dtype=float), np.asarray(n, dtype=float)], axis=1).reshape(-1, 2)
        return self.enu_to_map_m(en)

    @classmethod
    def at_home(
        cls,
        home_lat_deg: float,
        home_lon_deg: float,
        home_alt_msl_m: float,
        home_map_m: tuple[float, float],
        *,
        heading_deg: float = 0.0,
    ) -> MapAnchor:
        """The anchor that puts map point ``home_map_m`` (where the vehicle stands) at its home."""
        return cls(home_lat_deg, home_lon_deg, home_alt_msl_m, heading_deg, home_map_m)

    def as_dict(self) -> dict[str, object]:
        return {
            "lat_deg": self.lat_deg,
            "lon_deg": self.lon_deg,
            "alt_msl_m": self.alt_msl_m,
            "heading_deg": self.heading_deg,
            "anchor_m": list(self.anchor_m),
        }
