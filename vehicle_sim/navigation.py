"""Motion primitives the autopilot composes: hold a point, fly a straight leg, descend to land.

Each primitive turns (time step, vehicle state) into a :class:`~vehicle_sim.controller.Setpoint`: a moving
target ("carrot") with a feed-forward velocity, as ArduCopter's waypoint navigation does. World frame NED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vehicle_sim.controller import Setpoint
from vehicle_sim.dynamics import RigidBodyState

__all__ = ["Hold", "Leg", "Descend", "Nav", "LANDED_CONFIRM_S", "DESCEND_MAX_LEAD_M"]

Vec3 = tuple[float, float, float]

LANDED_CONFIRM_S = 0.5
"""Seconds on the ground before a descent counts as landed."""
DESCEND_MAX_LEAD_M = 1.0
"""A descent's target leads the vehicle down by at most this much, so it cannot run far below the ground."""


@dataclass
class Hold:
    """Hold a fixed point and heading."""

    pos_ned_m: Vec3
    yaw_rad: float

    def update(self, dt_s: float, body: RigidBodyState) -> Setpoint:
        return Setpoint(self.pos_ned_m, (0.0, 0.0, 0.0), self.yaw_rad)

    @property
    def done(self) -> bool:
        return True


class Leg:
    """A straight line from ``start`` to ``end`` flown by a target that ramps up to ``speed_m_s``.

    The target accelerates at ``accel_m_s2`` and slows so that it stops exactly at ``end``; its speed is also
    capped so that its vertical part stays within ``climb_m_s`` (up) and ``sink_m_s`` (down).
    ``done`` once the target has reached ``end`` (the vehicle may still be closing in).
    """

    def __init__(
        self,
        start: Vec3,
        end: Vec3,
        *,
        speed_m_s: float,
        accel_m_s2: float,
        climb_m_s: float,
        sink_m_s: float,
        yaw_rad: float,
        initial_speed_m_s: float = 0.0,
        takeoff: bool = False,
    ) -> None:
        self.takeoff = takeoff  # a climb that began on the ground (reported as MAV_LANDED_STATE_TAKEOFF)
        self.start = start
        self.end = end
        d = (end[0] - start[0], end[1] - start[1], end[2] - start[2])
        self.length_m = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        self.unit = (
            (d[0] / self.length_m, d[1] / self.length_m, d[2] / self.length_m)
            if self.length_m > 1e-9
            else (0.0, 0.0, 0.0)
        )
        self.accel_m_s2 = accel_m_s2
        self.yaw_rad = yaw_rad
        self.s_m = 0.0
        self.set_speed(speed_m_s, climb_m_s=climb_m_s, sink_m_s=sink_m_s)
        self.v_m_s = min(max(initial_speed_m_s, 0.0), self.speed_m_s)

    def set_speed(self, speed_m_s: float, *, climb_m_s: float, sink_m_s: float) -> None:
        uz = self.unit[2]
        cap = speed_m_s
        if uz < -1e-9:
            cap = min(cap, climb_m_s / -uz)
        elif uz > 1e-9:
            cap = min(cap, sink_m_s / uz)
        self.speed_m_s = cap

    def update(self, dt_s: float, body: RigidBodyState) -> Setpoint:
        remaining = self.length_m - self.s_m
        v_stop = math.sqrt(2.0 * self.accel_m_s2 * max(remaining, 0.0))
        v_target = min(self.speed_m_s, v_stop)
        if self.v_m_s < v_target:
            self.v_m_s = min(v_target, self.v_m_s + self.accel_m_s2 * dt_s)
        else:
            self.v_m_s = v_target
        self.s_m = min(self.length_m, self.s_m + self.v_m_s * dt_s)
        if self.s_m >= self.length_m:
            self.v_m_s = 0.0
        u = self.unit
        pos = (
            self.start[0] + u[0] * self.s_m,
            self.start[1] + u[1] * self.s_m,
            self.start[2] + u[2] * self.s_m,
        )
        v = self.v_m_s
        return Setpoint(pos, (u[0] * v, u[1] * v, u[2] * v), self.yaw_rad)

    @property
    def done(self) -> bool:
        return self.s_m >= self.length_m


class Descend:
    """Sink at ``speed_m_s`` above a fixed point until the vehicle has rested on the ground for a while."""

    def __init__(
        self, north_m: float, east_m: float, z_start_m: float, *, speed_m_s: float, yaw_rad: float
    ) -> None:
        self.north_m = north_m
        self.east_m = east_m
        self.z_m = z_start_m
        self.speed_m_s = speed_m_s
        self.yaw_rad = yaw_rad
        self.ground_s = 0.0

    def update(self, dt_s: float, body: RigidBodyState) -> Setpoint:
        self.z_m = min(self.z_m + self.speed_m_s * dt_s, body.pos_ned_m[2] + DESCEND_MAX_LEAD_M)
        self.ground_s = self.ground_s + dt_s if body.on_ground else 0.0
        return Setpoint((self.north_m, self.east_m, self.z_m), (0.0, 0.0, self.speed_m_s), self.yaw_rad)

    @property
    def done(self) -> bool:
        return self.ground_s >= LANDED_CONFIRM_S


Nav = Hold | Leg | Descend
