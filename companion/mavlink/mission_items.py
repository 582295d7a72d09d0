"""Mission items as domain values, and the mission of a planned path.

A :class:`MissionItem` is one MISSION_ITEM_INT, in degrees and metres rather than ×1e7 integers. Missions
follow the convention of QGroundControl and MAVProxy files, which real ArduPilot expects: item 0 is the home
position (a NAV_WAYPOINT in the absolute-altitude global frame, never flown), and the flight starts at item 1.
``vehicle_sim`` treats such an item 0 the same way (docs/vehicle_sim.md).

The mission of a path (:func:`path_mission`)::

    0  NAV_WAYPOINT      home (MAV_FRAME_GLOBAL, altitude above mean sea level)
    1  NAV_TAKEOFF       to alt_rel_m above home, at the first waypoint
    2  DO_CHANGE_SPEED   ground speed speed_m_s (or the first leg's speed)
    3… NAV_WAYPOINT      each waypoint at alt_rel_m (MAV_FRAME_GLOBAL_RELATIVE_ALT), with a DO_CHANGE_SPEED
                         before it where its leg's speed changes (per-leg speeds)
    n  NAV_LAND at the last waypoint, NAV_RETURN_TO_LAUNCH, or nothing (the vehicle holds there)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymap3d
from pymavlink.dialects.v20 import common as _mav

__all__ = [
    "MissionItem",
    "path_mission",
    "ned_mission_item",
    "first_waypoint_seq",
    "END_ACTIONS",
    "MAV_CMD_NAV_WAYPOINT",
    "MAV_CMD_NAV_TAKEOFF",
    "MAV_CMD_NAV_LAND",
    "MAV_CMD_NAV_RETURN_TO_LAUNCH",
    "MAV_CMD_DO_CHANGE_SPEED",
    "MAV_FRAME_GLOBAL",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    "MAV_FRAME_MISSION",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT",
]

MAV_CMD_NAV_WAYPOINT = _mav.MAV_CMD_NAV_WAYPOINT  # 16
MAV_CMD_NAV_TAKEOFF = _mav.MAV_CMD_NAV_TAKEOFF  # 22
MAV_CMD_NAV_LAND = _mav.MAV_CMD_NAV_LAND  # 21
MAV_CMD_NAV_RETURN_TO_LAUNCH = _mav.MAV_CMD_NAV_RETURN_TO_LAUNCH  # 20
MAV_CMD_DO_CHANGE_SPEED = _mav.MAV_CMD_DO_CHANGE_SPEED  # 178
MAV_FRAME_GLOBAL = _mav.MAV_FRAME_GLOBAL  # 0: altitude above mean sea level
MAV_FRAME_GLOBAL_RELATIVE_ALT = _mav.MAV_FRAME_GLOBAL_RELATIVE_ALT  # 3: altitude above home
MAV_FRAME_MISSION = _mav.MAV_FRAME_MISSION  # 2: no position
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = _mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT  # 6: frame 3's (deprecated) twin
_SPEED_TYPE_GROUND = 1  # DO_CHANGE_SPEED param1

#: What ends a path's mission: land at the last waypoint, return to launch, or hold at the last waypoint.
END_ACTIONS = ("land", "rtl", "none")


@dataclass(frozen=True)
class MissionItem:
    """One mission item. ``lat_deg``/``lon_deg`` WGS-84 degrees (sent as ×1e7 integers), ``alt_m`` metres
    in ``frame``'s reference (above home for frame 3, above mean sea level for frame 0)."""

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_m: float = 0.0
    current: int = 0
    autocontinue: int = 1

    @property
    def x_int(self) -> int:
        return int(round(self.lat_deg * 1e7))

    @property
    def y_int(self) -> int:
        return int(round(self.lon_deg * 1e7))

    def same_as(self, other: MissionItem, *, tol_alt_m: float = 1e-3, tol_param: float = 1e-5) -> bool:
        """Equal on the wire: the same integers and (within float32 precision) the same floats. ``current``
        is not compared (a vehicle reports its own)."""

        def close(a: float, b: float, tol: float) -> bool:
            return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= tol * max(1.0, abs(a))

        return (
            self.seq == other.seq
            and self.frame == other.frame
            and self.command == other.command
            and self.autocontinue == other.autocontinue
            and self.x_int == other.x_int
            and self.y_int == other.y_int
            and close(self.alt_m, other.alt_m, tol_alt_m)
            and all(
                close(a, b, tol_param)
                for a, b in zip(
                    (self.param1, self.param2, self.param3, self.param4),
                    (other.param1, other.param2, other.param3, other.param4),
                    strict=True,
                )
            )
        )


def ned_mission_item(
    seq: int,
    north_m: float,
    east_m: float,
    alt_m: float,
    *,
    home_geo: tuple[float, float, float],
    command: int = MAV_CMD_NAV_WAYPOINT,
    frame: int = MAV_FRAME_GLOBAL_RELATIVE_ALT,
    hold_s: float = 0.0,
    radius_m: float = 0.0,
    yaw_deg: float = math.nan,
) -> MissionItem:
    """One item at ``north_m``, ``east_m`` from ``home_geo`` (lat_deg, lon_deg, alt_msl_m), ``alt_m`` in
    ``frame``'s reference; ``current`` is 1 for seq 0 (as ground stations send it)."""
    lat, lon, _ = pymap3d.ned2geodetic(north_m, east_m, 0.0, *home_geo)
    return MissionItem(
        seq, frame, command, param1=hold_s, param2=radius_m, param4=yaw_deg, lat_deg=float(lat),
        lon_deg=float(lon), alt_m=alt_m, current=1 if seq == 0 else 0,
    )  # fmt: skip


def first_waypoint_seq() -> int:
    """The seq of the DO_CHANGE_SPEED that starts a path mission's waypoints (skipping home and take-off):
    where a mission uploaded in flight starts."""
    return 2


def path_mission(
    waypoints_geo: list[tuple[float, float]],
    *,
    home_geo: tuple[float, float, float],
    alt_rel_m: float,
    speed_m_s: float,
    end: str = "land",
    acceptance_radius_m: float = 0.0,
    leg_speeds_m_s: list[float] | None = None,
) -> list[MissionItem]:
    """The mission that flies ``waypoints_geo`` ([(lat_deg, lon_deg)], the path's first point first) at
    ``alt_rel_m`` above home and ``speed_m_s`` ground speed (module docstring for the layout).

    ``home_geo`` is (lat_deg, lon_deg, alt_msl_m); ``acceptance_radius_m`` > 0 sets each waypoint's param2
    (0: the autopilot's default). ``leg_speeds_m_s`` (one per waypoint: the speed of the leg into it, entry 0
    for the first leg) puts a DO_CHANGE_SPEED before each waypoint whose leg speed differs from the one in
    force; without it every leg flies at ``speed_m_s``. Raises ValueError on an empty path or an out-of-range
    value.
    """
    if not waypoints_geo:
        raise ValueError("a mission needs at least one waypoint")
    if not (math.isfinite(alt_rel_m) and 0.0 < alt_rel_m <= 1000.0):
        raise ValueError(f"altitude above home must be in (0, 1000] m, got {alt_rel_m!r}")
    if not (math.isfinite(speed_m_s) and 0.0 < speed_m_s <= 50.0):
        raise ValueError(f"speed must be in (0, 50] m/s, got {speed_m_s!r}")
    if end not in END_ACTIONS:
        raise ValueError(f"end must be one of {', '.join(END_ACTIONS)}, got {end!r}")
    if not (math.isfinite(acceptance_radius_m) and acceptance_radius_m >= 0.0):
        raise ValueError(f"acceptance radius must be >= 0 m, got {acceptance_radius_m!r}")
    speeds = (
        [float(speed_m_s)] * len(waypoints_geo)
        if leg_speeds_m_s is None
        else [float(v) for v in leg_speeds_m_s]
    )
    if len(speeds) != len(waypoints_geo):
        raise ValueError(
            f"leg_speeds_m_s needs one speed per waypoint: {len(speeds)} for {len(waypoints_geo)}"
        )
    for v in speeds:
        if not (math.isfinite(v) and 0.0 < v <= 50.0):
            raise ValueError(f"leg speeds must be in (0, 50] m/s, got {v!r}")
    lat0, lon0 = waypoints_geo[0]
    items = [
        MissionItem(
            0,
            MAV_FRAME_GLOBAL,
            MAV_CMD_NAV_WAYPOINT,
            lat_deg=home_geo[0],
            lon_deg=home_geo[1],
            alt_m=home_geo[2],
            current=1,
        ),
        MissionItem(
            1,
            MAV_FRAME_GLOBAL_RELATIVE_ALT,
            MAV_CMD_NAV_TAKEOFF,
            param4=math.nan,
            lat_deg=lat0,
            lon_deg=lon0,
            alt_m=alt_rel_m,
        ),
        MissionItem(
            2,
            MAV_FRAME_MISSION,
            MAV_CMD_DO_CHANGE_SPEED,
            param1=_SPEED_TYPE_GROUND,
            param2=speeds[0],
            param3=-1.0,
        ),
    ]
    in_force = speeds[0]
    for (lat, lon), v in zip(waypoints_geo, speeds, strict=True):
        if v != in_force:
            items.append(
                MissionItem(len(items), MAV_FRAME_MISSION, MAV_CMD_DO_CHANGE_SPEED, param1=_SPEED_TYPE_GROUND,
                            param2=v, param3=-1.0)
            )  # fmt: skip
            in_force = v
        items.append(
            MissionItem(
                len(items),
                MAV_FRAME_GLOBAL_RELATIVE_ALT,
                MAV_CMD_NAV_WAYPOINT,
                param2=acceptance_radius_m,
                param4=math.nan,
                lat_deg=lat,
                lon_deg=lon,
                alt_m=alt_rel_m,
            )
        )
    lat_n, lon_n = waypoints_geo[-1]
    if end == "land":
        items.append(
            MissionItem(
                len(items),
                MAV_FRAME_GLOBAL_RELATIVE_ALT,
                MAV_CMD_NAV_LAND,
                param4=math.nan,
                lat_deg=lat_n,
                lon_deg=lon_n,
                alt_m=0.0,
            )
        )
    elif end == "rtl":
        items.append(MissionItem(len(items), MAV_FRAME_MISSION, MAV_CMD_NAV_RETURN_TO_LAUNCH))
    return items
