"""MAVLink telemetry → Zenoh: the vehicle's pose and status as ``skelnav.pose`` and ``skelnav.status``.

The bridge listens on the MAVLink link's receive thread and publishes at once (a Zenoh put is thread-safe
and takes microseconds), so a pose sample leaves as soon as its GLOBAL_POSITION_INT arrives. Attitude comes
from the latest ATTITUDE, local NED from the latest LOCAL_POSITION_NED (else from the geodetic position and
home), the map-frame position from the map's anchor once it is known (:meth:`TelemetryBridge.set_frame`).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pymap3d
from scipy.spatial.transform import Rotation

from companion.bridge.payloads import POSE_SCHEMA, STATUS_SCHEMA, Keys, encode
from companion.maps.grid import OccupancyGrid
from companion.mavlink.geodesy import MapAnchor
from companion.mavlink.link import MavLink, mavlink

__all__ = ["TelemetryBridge", "MapFrame", "COPTER_MODES", "mode_name", "MISSION_STATES"]

#: ArduCopter's custom modes, by number (the names MAVProxy and QGroundControl show).
COPTER_MODES = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 7: "CIRCLE",
    9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE",
    18: "THROW", 19: "AVOID_ADSB", 20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW",
    24: "ZIGZAG", 25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL",
}  # fmt: skip
#: MISSION_CURRENT.mission_state (MISSION_STATE enum) → name.
MISSION_STATES = {0: "unknown", 1: "no_mission", 2: "not_started", 3: "active", 4: "paused", 5: "complete"}


def mode_name(custom_mode: int) -> str:
    return COPTER_MODES.get(int(custom_mode), f"MODE_{int(custom_mode)}")


@dataclass(frozen=True)
class MapFrame:
    """The map on the globe: the grid (for image cells) and its anchor."""

    grid: OccupancyGrid
    anchor: MapAnchor


class TelemetryBridge:
    """Publishes pose and status for one vehicle (``keys``) from ``link`` on ``session``."""

    def __init__(self, link: MavLink, session: Any, keys: Keys) -> None:
        self.link = link
        self.keys = keys
        self._pose = session.declare_publisher(keys.pose)
        self._status = session.declare_publisher(keys.status)
        self._frame: MapFrame | None = None
        self._home: tuple[float, float, float] | None = None  # lat, lon, alt_msl_m
        self._lock = threading.Lock()
        # Puts and close() exclude each other: zenoh refuses a put on a publisher being undeclared
        # ("already mutably borrowed"), which a SIGTERM during a telemetry burst used to raise.
        self._pub_lock = threading.Lock()
        self._closed = False
        self.published = {"pose": 0, "status": 0}
        link.add_listener(self._on_message)

    def set_frame(self, frame: MapFrame | None, home_geo: tuple[float, float, float] | None) -> None:
        with self._lock:
            self._frame = frame
            self._home = home_geo

    # -- the link's receive thread -------------------------------------------------------------------------
    def _on_message(self, msg: Any) -> None:
        t = msg.get_type()
        if t == "GLOBAL_POSITION_INT":
            self._put(self._pose, self.pose_payload(msg), "pose")
        elif t == "HEARTBEAT" and msg.get_srcComponent() == self.link.target_component:
            self._put(self._status, self.status_payload(msg), "status")

    def _put(self, pub: Any, payload: bytes, what: str) -> None:
        with self._pub_lock:
            if self._closed:
                return
            pub.put(payload)
        self.published[what] += 1

    def pose_payload(self, gp: Any) -> bytes:
        lat, lon = gp.lat / 1e7, gp.lon / 1e7
        alt_msl, alt_rel = gp.alt / 1e3, gp.relative_alt / 1e3
        with self._lock:
            frame, home = self._frame, self._home
        local = self.link.latest("LOCAL_POSITION_NED")
        if local is not None:
            ned = [float(local.x), float(local.y), float(local.z)]
        elif home is not None:
            n, e, _ = pymap3d.geodetic2ned(lat, lon, home[2], *home)
            ned = [float(n), float(e), -alt_rel]
        else:
            ned = [math.nan, math.nan, -alt_rel]
        pos_map = pos_px = None
        if frame is not None:
            xy = frame.anchor.geodetic_to_map(np.array([[lat, lon]]))
            pos_map = [round(float(v), 4) for v in xy[0]]
            pos_px = [round(float(v), 3) for v in frame.grid.world_to_px(xy)[0]]
        att = self.link.latest("ATTITUDE")
        if att is not None:
            roll, pitch, yaw = float(att.roll), float(att.pitch), float(att.yaw)
        else:
            roll = pitch = 0.0
            yaw = math.radians(gp.hdg / 100.0) if gp.hdg != 65535 else math.nan
        quat = (
            Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat(scalar_first=True).tolist()
            if math.isfinite(yaw)
            else [math.nan] * 4
        )
        body = {
            "t_boot_s": gp.time_boot_ms / 1e3,
            "rx_wall_s": getattr(gp, "_rx_wall_s", time.time()),
            "lat_deg": lat,
            "lon_deg": lon,
            "alt_msl_m": alt_msl,
            "alt_rel_m": alt_rel,
            "pos_ned_m": ned,
            "pos_map_m": pos_map,
            "pos_px": pos_px,
            "vel_ned_m_s": [gp.vx / 100.0, gp.vy / 100.0, gp.vz / 100.0],
            "roll_rad": roll,
            "pitch_rad": pitch,
            "yaw_rad": yaw,
            "quat_wxyz": quat,
            "heading_deg": math.degrees(yaw) % 360.0 if math.isfinite(yaw) else math.nan,
        }
        return encode(POSE_SCHEMA, self.keys.vehicle_id, body)

    def status_payload(self, hb: Any) -> bytes:
        sys_status = self.link.latest("SYS_STATUS")
        current = self.link.latest("MISSION_CURRENT")
        health = self.link.health()
        mission: dict[str, Any] = {"seq": None, "total": None, "state": "unknown"}
        if current is not None:
            mission = {
                "seq": int(current.seq),
                "total": int(getattr(current, "total", 0)) or None,
                "state": MISSION_STATES.get(int(getattr(current, "mission_state", 0)), "unknown"),
            }
        body = {
            "t_wall_s": time.time(),
            "armed": bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
            "mode": mode_name(hb.custom_mode),
            "custom_mode": int(hb.custom_mode),
            "system_status": int(hb.system_status),
            "battery_v": None if sys_status is None else sys_status.voltage_battery / 1e3,
            "battery_remaining_pct": (
                None
                if sys_status is None or sys_status.battery_remaining < 0
                else int(sys_status.battery_remaining)
            ),
            "mission": mission,
            "link": {
                "connected": health.connected,
                "last_heartbeat_age_s": health.last_heartbeat_age_s,
                "packets_received": health.packets_received,
                "packets_lost": health.packets_lost,
                "packet_loss_pct": round(health.packet_loss_pct, 3),
                "reconnects": health.reconnects,
            },
        }
        return encode(STATUS_SCHEMA, self.keys.vehicle_id, body)

    def close(self) -> None:
        """Stop publishing (no put runs after this returns) and undeclare the publishers."""
        self.link.remove_listener(self._on_message)
        with self._pub_lock:
            self._closed = True
            for pub in (self._pose, self._status):
                try:
                    pub.undeclare()
                except Exception:  # the session may be closed already
                    pass
