"""Mission items as domain values, their validation, and the home-item rule.

Home-item rule (see docs/vehicle_sim.md): item 0 is a *home placeholder* — stored and returned on download,
but never flown — exactly when it is a NAV_WAYPOINT in an absolute-altitude frame (MAV_FRAME_GLOBAL 0 or
MAV_FRAME_GLOBAL_INT 5). That is what QGroundControl and MAVProxy write at seq 0. MAVSDK's first item is a
waypoint in frame 6 (relative altitude), so it is flown. Every other item is flown in order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from vehicle_sim.geo import Home, geodetic_to_ned

__all__ = [
    "Cmd",
    "Frame",
    "MissionResult",
    "MissionItem",
    "Mission",
    "validate_item",
    "is_home_placeholder",
    "item_target_ned",
    "NAV_COMMANDS",
    "MAX_ALT_M",
    "MAX_HOLD_S",
    "MAX_ACCEPT_RADIUS_M",
    "MAX_SPEED_M_S",
]


class Cmd(IntEnum):
    """MAV_CMD values the mission executor understands."""

    NAV_WAYPOINT = 16
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    DO_CHANGE_SPEED = 178


class Frame(IntEnum):
    GLOBAL = 0
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6


class MissionResult(IntEnum):
    """MAV_MISSION_RESULT values (the protocol's own numbers)."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


NAV_COMMANDS = frozenset({Cmd.NAV_WAYPOINT, Cmd.NAV_RETURN_TO_LAUNCH, Cmd.NAV_LAND, Cmd.NAV_TAKEOFF})
_GLOBAL_FRAMES = frozenset(
    {Frame.GLOBAL, Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_INT, Frame.GLOBAL_RELATIVE_ALT_INT}
)
_ABSOLUTE_FRAMES = frozenset({Frame.GLOBAL, Frame.GLOBAL_INT})

MAX_ALT_M = 10000.0
"""The largest |altitude| accepted in a mission item or a fly-to, m."""
MAX_HOLD_S = 3600.0
"""The longest waypoint hold (param1) accepted, s."""
MAX_ACCEPT_RADIUS_M = 1000.0
"""The largest waypoint acceptance radius (param2) accepted, m."""
MAX_SPEED_M_S = 50.0
"""The largest speed a DO_CHANGE_SPEED (item or command) may ask for, m/s."""


@dataclass(frozen=True)
class MissionItem:
    """One mission item, transport-independent.

    lat_deg, lon_deg: WGS-84 degrees (MISSION_ITEM_INT's x, y divided by 1e7). alt_m: metres above home for
    frames 3 and 6, above mean sea level for frames 0 and 5. lat = lon = 0 means "where the vehicle is".
    """

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    mission_type: int = 0


def is_home_placeholder(item: MissionItem) -> bool:
    """True for a seq-0 NAV_WAYPOINT in an absolute frame (QGroundControl's and MAVProxy's home item)."""
    return item.seq == 0 and item.command == Cmd.NAV_WAYPOINT and item.frame in _ABSOLUTE_FRAMES


def _finite(x: float) -> bool:
    return isinstance(x, int | float) and math.isfinite(x)


def validate_item(item: MissionItem) -> MissionResult:
    """ACCEPTED, or the MAV_MISSION_RESULT naming what is wrong with ``item``.

    Checks: a supported command; a supported frame; finite, in-range coordinates for commands that have a
    position; hold time, acceptance radius and speed within range. NaN where the protocol means "unused"
    (a waypoint's yaw, DO_CHANGE_SPEED's x/y/z) is accepted.
    """
    if item.mission_type != 0:
        return MissionResult.UNSUPPORTED
    try:
        cmd = Cmd(item.command)
    except ValueError:
        return MissionResult.UNSUPPORTED
    if cmd == Cmd.DO_CHANGE_SPEED:
        if item.frame not in _GLOBAL_FRAMES and item.frame != Frame.MISSION:
            return MissionResult.UNSUPPORTED_FRAME
        speed = item.param2
        if not _finite(speed) or not (speed in (-1.0, -2.0) or 0.0 < speed <= MAX_SPEED_M_S):
            return MissionResult.INVALID_PARAM2
        return MissionResult.ACCEPTED
    if cmd == Cmd.NAV_RETURN_TO_LAUNCH:
        if item.frame not in _GLOBAL_FRAMES and item.frame != Frame.MISSION:
            return MissionResult.UNSUPPORTED_FRAME
        return MissionResult.ACCEPTED
    if item.frame not in _GLOBAL_FRAMES:
        return MissionResult.UNSUPPORTED_FRAME
    if not _finite(item.lat_deg) or abs(item.lat_deg) > 90.0:
        return MissionResult.INVALID_PARAM5_X
    if not _finite(item.lon_deg) or abs(item.lon_deg) > 180.0:
        return MissionResult.INVALID_PARAM6_Y
    if not _finite(item.alt_m) or abs(item.alt_m) > MAX_ALT_M:
        return MissionResult.INVALID_PARAM7
    if cmd == Cmd.NAV_WAYPOINT:
        if not _finite(item.param1) or not 0.0 <= item.param1 <= MAX_HOLD_S:
            return MissionResult.INVALID_PARAM1
        if not _finite(item.param2) or not 0.0 <= item.param2 <= MAX_ACCEPT_RADIUS_M:
            return MissionResult.INVALID_PARAM2
        if not (math.isnan(item.param4) or abs(item.param4) <= 360.0):
            return MissionResult.INVALID_PARAM4
    if cmd == Cmd.NAV_TAKEOFF and item.frame not in _ABSOLUTE_FRAMES and item.alt_m <= 0.0:
        return MissionResult.INVALID_PARAM7
    return MissionResult.ACCEPTED


def item_target_ned(
    item: MissionItem, home: Home, here_ned_m: tuple[float, float, float]
) -> tuple[float, float, float]:
    """The item's position in the home NED frame (m); lat = lon = 0 means ``here_ned_m``'s north, east."""
    if item.frame in _ABSOLUTE_FRAMES:
        down = home.alt_m - item.alt_m
    else:
        down = -item.alt_m
    if item.lat_deg == 0.0 and item.lon_deg == 0.0:
        return here_ned_m[0], here_ned_m[1], down
    n, e, _ = geodetic_to_ned(item.lat_deg, item.lon_deg, home.alt_m, home)
    return n, e, down


@dataclass(frozen=True)
class Mission:
    """A stored mission: the items exactly as uploaded (seq 0..n-1) and the first one that is flown."""

    items: tuple[MissionItem, ...] = ()

    @property
    def has_home_placeholder(self) -> bool:
        return bool(self.items) and is_home_placeholder(self.items[0])

    @property
    def first_flown_seq(self) -> int:
        return 1 if self.has_home_placeholder else 0

    @property
    def flown_count(self) -> int:
        """Items that are flown: the MISSION_CURRENT "total"."""
        return len(self.items) - self.first_flown_seq

    @property
    def empty(self) -> bool:
        return self.flown_count == 0
