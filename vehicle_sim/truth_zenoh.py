"""Ground truth over Zenoh: the simulator's true state as JSON on ``skelnav/<vehicle_id>/truth/state``.

The session is a peer that listens / connects only on the endpoints given, with multicast scouting off.
Payload (schema ``skelnav.vehicle_sim.truth``, version 1)::

    {"schema": ..., "version": 1, "vehicle_id": str, "t_s": simulated s since boot,
     "home": {"lat_deg", "lon_deg", "alt_m"}, "pos_ned_m": [n, e, d], "vel_ned_m_s": [...],
     "quat_wxyz": [w, x, y, z] (body → NED, w ≥ 0), "omega_body_rad_s": [p, q, r],
     "motor_thrust_n": [4], "on_ground": bool, "armed": bool, "mode": int (ArduCopter custom mode)}
"""

from __future__ import annotations

import json

from vehicle_sim.dynamics import quat_wxyz_from_rot
from vehicle_sim.errors import LinkError
from vehicle_sim.vehicle import Vehicle

__all__ = ["TRUTH_SCHEMA", "truth_key", "truth_payload", "TruthPublisher", "zenoh_config"]

TRUTH_SCHEMA = "skelnav.vehicle_sim.truth"


def truth_key(vehicle_id: str) -> str:
    return f"skelnav/{vehicle_id}/truth/state"


def truth_payload(vehicle_id: str, v: Vehicle) -> str:
    b = v.body
    return json.dumps(
        {
            "schema": TRUTH_SCHEMA,
            "version": 1,
            "vehicle_id": vehicle_id,
            "t_s": round(v.t_s, 6),
            "home": {"lat_deg": v.home.lat_deg, "lon_deg": v.home.lon_deg, "alt_m": v.home.alt_m},
            "pos_ned_m": list(b.pos_ned_m),
            "vel_ned_m_s": list(b.vel_ned_m_s),
            "quat_wxyz": list(quat_wxyz_from_rot(b.rot_body_to_ned)),
            "omega_body_rad_s": list(b.omega_body_rad_s),
            "motor_thrust_n": list(b.motor_thrust_n),
            "on_ground": b.on_ground,
            "armed": v.autopilot.armed,
            "mode": int(v.autopilot.mode),
        }
    )


def zenoh_config(listen: tuple[str, ...], connect: tuple[str, ...]):  # -> zenoh.Config
    """A peer-mode config bound to exactly ``listen`` and ``connect``, multicast scouting disabled."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


class TruthPublisher:
    def __init__(self, vehicle_id: str, *, listen: tuple[str, ...], connect: tuple[str, ...]) -> None:
        import zenoh

        self.vehicle_id = vehicle_id
        try:
            self._session = zenoh.open(zenoh_config(listen, connect))
        except Exception as exc:  # zenoh raises its own ZError
            raise LinkError(
                f"cannot open Zenoh session (listen {list(listen)}, connect {list(connect)}): {exc}"
            ) from exc
        self._pub = self._session.declare_publisher(truth_key(vehicle_id))

    def publish(self, v: Vehicle) -> None:
        self._pub.put(truth_payload(self.vehicle_id, v))

    def close(self) -> None:
        self._pub.undeclare()
        self._session.close()
