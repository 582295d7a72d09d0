"""Flying an ArduPilot-style copter over a :class:`~companion.mavlink.link.MavLink`: modes, arming, take-off,
mission start, and the vehicle state the daemon supervises (from HEARTBEAT, GLOBAL_POSITION_INT,
MISSION_CURRENT, MISSION_ITEM_REACHED).

Modes are ArduCopter's custom modes, set with MAV_CMD_DO_SET_MODE (MAVSDK and MAVProxy do the same).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any

from companion.mavlink.link import LinkError, MavLink, mavlink

__all__ = ["Vehicle", "VehicleState", "GUIDED", "AUTO", "LOITER", "RTL", "LAND", "HomePosition"]

AUTO, GUIDED, LOITER, RTL, LAND = 3, 4, 5, 6, 9
_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


@dataclass(frozen=True)
class HomePosition:
    lat_deg: float
    lon_deg: float
    alt_msl_m: float

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.lat_deg, self.lon_deg, self.alt_msl_m)


@dataclass
class VehicleState:
    """What the daemon knows of the vehicle, updated on the link's receive thread."""

    armed: bool = False
    custom_mode: int = -1
    lat_deg: float = math.nan
    lon_deg: float = math.nan
    alt_rel_m: float = math.nan
    mission_seq: int = -1
    mission_state: int = 0
    mission_total: int = 0
    last_reached: int = -1
    distance_m: float = 0.0  # horizontal distance flown while armed, from GLOBAL_POSITION_INT
    position_updates: int = 0
    t_boot_s: float = math.nan  # the vehicle's clock (time since boot) of the last position


class Vehicle:
    """The vehicle behind ``link``; :attr:`state` follows its telemetry."""

    def __init__(self, link: MavLink) -> None:
        self.link = link
        self.state = VehicleState()
        self.reached: list[int] = []
        self._lock = threading.Lock()
        link.add_listener(self._on_message)

    def _on_message(self, msg: Any) -> None:
        t = msg.get_type()
        s = self.state
        if t == "HEARTBEAT" and msg.get_srcComponent() == self.link.target_component:
            s.armed = bool(msg.base_mode & _ARMED)
            s.custom_mode = int(msg.custom_mode)
        elif t == "GLOBAL_POSITION_INT":
            lat, lon = msg.lat / 1e7, msg.lon / 1e7
            if s.armed and math.isfinite(s.lat_deg):
                s.distance_m += _ground_distance_m(s.lat_deg, s.lon_deg, lat, lon)
            s.lat_deg, s.lon_deg, s.alt_rel_m = lat, lon, msg.relative_alt / 1e3
            s.t_boot_s = msg.time_boot_ms / 1e3
            s.position_updates += 1
        elif t == "MISSION_CURRENT":
            s.mission_seq = int(msg.seq)
            s.mission_state = int(getattr(msg, "mission_state", 0))
            s.mission_total = int(getattr(msg, "total", 0))
        elif t == "MISSION_ITEM_REACHED":
            s.last_reached = int(msg.seq)
            with self._lock:
                self.reached.append(int(msg.seq))

    def reached_since(self, index: int) -> list[int]:
        """The MISSION_ITEM_REACHED seqs from the ``index``-th on (in arrival order)."""
        with self._lock:
            return self.reached[index:]

    # -- set-up --------------------------------------------------------------------------------------------
    def home(self, timeout_s: float) -> HomePosition:
        """The vehicle's home (HOME_POSITION, asked for with REQUEST_MESSAGE); LinkError after timeout_s."""
        hp = self.link.latest("HOME_POSITION")
        if hp is None:
            hp = self.link.wait_message(
                "HOME_POSITION", timeout_s, request_id=mavlink.MAVLINK_MSG_ID_HOME_POSITION
            )
        return HomePosition(hp.latitude / 1e7, hp.longitude / 1e7, hp.altitude / 1e3)

    def request_streams(self, rate_hz: float) -> None:
        """Ask for position, attitude and mission streams at ``rate_hz`` (status ones at 2 Hz)."""
        for msg_id, hz in (
            (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, rate_hz),
            (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, rate_hz),
            (mavlink.MAVLINK_MSG_ID_ATTITUDE, rate_hz),
            (mavlink.MAVLINK_MSG_ID_SYS_STATUS, 2.0),
            (mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, 2.0),
        ):
            self.link.set_message_interval(msg_id, hz)

    # -- commands ------------------------------------------------------------------------------------------
    def set_mode(self, custom_mode: int) -> None:
        self.link.command(
            mavlink.MAV_CMD_DO_SET_MODE, float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(custom_mode)
        )

    def arm(self) -> None:
        self.link.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)

    def takeoff(self, alt_rel_m: float, *, timeout_s: float) -> None:
        """Take off in GUIDED to ``alt_rel_m`` above home and wait (wall clock) until 90 % of it."""
        self.link.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, float(alt_rel_m))
        self.wait_until(lambda s: s.alt_rel_m >= 0.9 * alt_rel_m, timeout_s, f"take-off to {alt_rel_m:g} m")

    def start_mission(self, first_seq: int = 0) -> None:
        """AUTO, then MISSION_START at ``first_seq`` (0: the autopilot's first flown item)."""
        if first_seq > 0:
            self.link.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, float(first_seq))
        self.set_mode(AUTO)
        self.link.command(mavlink.MAV_CMD_MISSION_START, float(first_seq), 0.0)

    def wait_until(self, cond, timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not cond(self.state):
            self.link.check_cancel()
            if time.monotonic() > deadline:
                raise LinkError(f"{what}: not done within {timeout_s:g} s")
            time.sleep(0.02)

    @property
    def airborne(self) -> bool:
        return self.state.armed and math.isfinite(self.state.alt_rel_m) and self.state.alt_rel_m > 0.3


def _ground_distance_m(lat0: float, lon0: float, lat1: float, lon1: float) -> float:
    """Horizontal distance between two nearby points (equirectangular, exact to mm over a few metres)."""
    r = 6378137.0
    dlat = math.radians(lat1 - lat0)
    dlon = math.radians(lon1 - lon0) * math.cos(math.radians(0.5 * (lat0 + lat1)))
    return r * math.hypot(dlat, dlon)
