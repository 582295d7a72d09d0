"""ArduCopter-like autopilot: modes, arming, take-off, landing, RTL, missions and the GCS failsafe.

No I/O: the MAVLink server calls the command methods (each returns a :class:`CmdResult`, the MAV_RESULT
numbers) and :meth:`Autopilot.update` once per autopilot tick; events for the wire (items reached, status
texts) collect in :attr:`Autopilot.events`.

Modes (ArduCopter numbers): AUTO 3, GUIDED 4, LOITER 5, RTL 6, LAND 9. The vehicle boots in LOITER,
disarmed. Arming is allowed in GUIDED, LOITER and AUTO, on the ground.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum, IntEnum
from typing import Protocol

from vehicle_sim.controller import Setpoint
from vehicle_sim.dynamics import RigidBodyState
from vehicle_sim.geo import Home
from vehicle_sim.mission import MAX_SPEED_M_S, Mission
from vehicle_sim.mission_exec import MissionRunner, MissionState
from vehicle_sim.navigation import Descend, Hold, Leg, Nav
from vehicle_sim.params import VehicleParams

__all__ = [
    "Mode",
    "CmdResult",
    "MotorState",
    "LandedState",
    "ItemReached",
    "StatusText",
    "Severity",
    "VehicleView",
    "FACE_ALONG_LEG_MIN_M",
    "MAX_TAKEOFF_ALT_M",
    "Autopilot",
]

Vec3 = tuple[float, float, float]


class Mode(IntEnum):
    """ArduCopter custom modes."""

    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    LAND = 9


class CmdResult(IntEnum):
    """MAV_RESULT."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4


class MotorState(Enum):
    OFF = 0
    IDLE = 1
    FLY = 2


class LandedState(IntEnum):
    """MAV_LANDED_STATE."""

    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


@dataclass(frozen=True)
class ItemReached:
    seq: int


class Severity(IntEnum):
    """MAV_SEVERITY of a status text."""

    CRITICAL = 2
    WARNING = 4
    INFO = 6


@dataclass(frozen=True)
class StatusText:
    severity: Severity
    text: str


Event = ItemReached | StatusText

_ARMABLE_MODES = frozenset({Mode.GUIDED, Mode.LOITER, Mode.AUTO})

FACE_ALONG_LEG_MIN_M = 2.0
"""A leg (without a commanded yaw) at least this long horizontally turns the nose along it; a shorter one
keeps the current heading."""
MAX_TAKEOFF_ALT_M = 1000.0
"""The highest take-off altitude accepted, m above home."""


class VehicleView(Protocol):
    """What the autopilot reads of its vehicle, which owns these (the autopilot keeps no copy)."""

    @property
    def params(self) -> VehicleParams: ...
    @property
    def home(self) -> Home: ...
    @property
    def body(self) -> RigidBodyState: ...


class Autopilot:
    """Modes and navigation of one vehicle. Its parameters, home and body state are the vehicle's, read
    through ``vehicle`` (so a PARAM_SET swap or a new body state is seen at once); the stored mission is
    its runner's (:attr:`mission`)."""

    def __init__(self, vehicle: VehicleView) -> None:
        self._vehicle = vehicle
        body = vehicle.body
        params = vehicle.params
        self.mode = Mode.LOITER
        self.armed = False
        self.events: list[Event] = []
        self.cruise_speed_m_s = params.autopilot.wp_speed_m_s
        self.runner = MissionRunner(Mission())
        self.failsafe_active = False
        self._nav: Nav | None = None
        self._phases: list[Callable[[], Nav]] = []  # RTL: built from where the vehicle is when each starts
        self._want_flight = False
        self._idle_s = 0.0
        self._fs_hold_left_s = 0.0
        self._last_gcs_wall_s: float | None = None
        self._last_sp = Setpoint(body.pos_ned_m, (0.0, 0.0, 0.0), body.yaw_rad)

    # -- NavContext for the mission runner ------------------------------------------------------------------
    @property
    def params(self) -> VehicleParams:
        return self._vehicle.params

    @property
    def home(self) -> Home:
        return self._vehicle.home

    @property
    def body(self) -> RigidBodyState:
        return self._vehicle.body

    @property
    def mission(self) -> Mission:
        """The stored mission (its one owner is the runner); see :meth:`set_mission`."""
        return self.runner.mission

    def leg_to(self, end_ned_m: Vec3, *, yaw_rad: float | None = None) -> Nav:
        b = self.body
        start = b.pos_ned_m
        dn, de = end_ned_m[0] - start[0], end_ned_m[1] - start[1]
        if yaw_rad is None:
            far = math.hypot(dn, de) > FACE_ALONG_LEG_MIN_M
            yaw_rad = math.atan2(de, dn) if far else self._last_sp.yaw_rad
        d = math.dist(start, end_ned_m)
        v0 = 0.0
        if d > 1e-6:
            v = b.vel_ned_m_s
            v0 = (
                v[0] * (end_ned_m[0] - start[0])
                + v[1] * (end_ned_m[1] - start[1])
                + v[2] * (end_ned_m[2] - start[2])
            ) / d
        speed = min(self.cruise_speed_m_s, self.params.limits.max_speed_xy_m_s)
        return Leg(
            start,
            end_ned_m,
            speed_m_s=speed,
            accel_m_s2=self.params.autopilot.wp_accel_m_s2,
            climb_m_s=self.params.autopilot.takeoff_speed_m_s,
            sink_m_s=self.params.limits.max_descent_rate_m_s,
            yaw_rad=yaw_rad,
            initial_speed_m_s=v0,
        )

    def climb_to(self, alt_m: float) -> Nav:
        self._want_flight = True
        p = self.body.pos_ned_m
        ap = self.params.autopilot
        return Leg(
            p,
            (p[0], p[1], -alt_m),
            speed_m_s=ap.takeoff_speed_m_s,
            accel_m_s2=ap.wp_accel_m_s2,
            climb_m_s=ap.takeoff_speed_m_s,
            sink_m_s=self.params.limits.max_descent_rate_m_s,
            yaw_rad=self._last_sp.yaw_rad,
            takeoff=self.body.on_ground,
        )

    def descend_here(self) -> Nav:
        """Land below the current target (where the last leg was taking the vehicle), from its altitude."""
        n, e, _ = self._last_sp.pos_ned_m if not self.body.on_ground else self.body.pos_ned_m
        speed = self.params.autopilot.land_speed_m_s
        return Descend(n, e, self.body.pos_ned_m[2], speed_m_s=speed, yaw_rad=self._last_sp.yaw_rad)

    def item_reached(self, seq: int) -> None:
        self.events.append(ItemReached(seq))

    def landed_and_disarm(self) -> None:
        if self.armed:
            self.armed = False
            self._want_flight = False
            self.events.append(StatusText(Severity.INFO, "Landed, disarmed"))

    # -- commands -------------------------------------------------------------------------------------------
    def arm(self, *, force: bool = False) -> CmdResult:
        if self.armed:
            return CmdResult.ACCEPTED
        if not force:
            if self.mode not in _ARMABLE_MODES:
                self.events.append(StatusText(Severity.CRITICAL, f"Arm: mode {self.mode.name} not armable"))
                return CmdResult.DENIED
            if not self.body.on_ground:
                return CmdResult.DENIED
        self.armed = True
        self._idle_s = 0.0
        self._want_flight = False
        self.events.append(StatusText(Severity.INFO, "Arming motors"))
        return CmdResult.ACCEPTED

    def disarm(self, *, force: bool = False) -> CmdResult:
        if not self.armed:
            return CmdResult.ACCEPTED
        if not self.body.on_ground and not force:
            self.events.append(StatusText(Severity.CRITICAL, "Disarm: vehicle is flying"))
            return CmdResult.DENIED
        self.armed = False
        self._want_flight = False
        self.runner.pause()
        self.events.append(StatusText(Severity.INFO, "Disarming motors"))
        return CmdResult.ACCEPTED

    def set_mode(self, mode: Mode) -> CmdResult:
        flying = self.armed and not self.body.on_ground
        if mode == Mode.AUTO and self.runner.mission.empty:
            self.events.append(StatusText(Severity.CRITICAL, "AUTO: no mission"))
            return CmdResult.DENIED
        if mode == Mode.RTL and not flying:
            return CmdResult.DENIED
        if mode == self.mode:
            return CmdResult.ACCEPTED
        if self.mode == Mode.AUTO:
            self.runner.pause()
        self.mode = mode
        self._phases = []
        self.failsafe_active = False if mode != Mode.LOITER else self.failsafe_active
        hold = Hold(self._last_sp.pos_ned_m if flying else self.body.pos_ned_m, self._last_sp.yaw_rad)
        self._nav = hold if flying else None
        if mode == Mode.AUTO:
            if flying:
                self.runner.resume(self)
        elif mode == Mode.RTL:
            self._start_rtl()
        elif mode == Mode.LAND:
            if flying:
                self._nav = self.descend_here()
            elif self.armed:
                self.landed_and_disarm()
        return CmdResult.ACCEPTED

    def takeoff(self, alt_m: float) -> CmdResult:
        if not (math.isfinite(alt_m) and 0.0 < alt_m <= MAX_TAKEOFF_ALT_M):
            return CmdResult.DENIED
        if self.mode != Mode.GUIDED or not self.armed:
            self.events.append(StatusText(Severity.CRITICAL, "Takeoff needs GUIDED and armed"))
            return CmdResult.DENIED
        if not self.body.on_ground and -self.body.pos_ned_m[2] >= alt_m:
            return CmdResult.DENIED
        self._nav = self.climb_to(alt_m)
        return CmdResult.ACCEPTED

    def mission_start(self, first_seq: int | None = None) -> CmdResult:
        if self.runner.mission.empty:
            self.events.append(StatusText(Severity.CRITICAL, "Mission start: no mission"))
            return CmdResult.DENIED
        if not self.armed:
            self.events.append(StatusText(Severity.CRITICAL, "Mission start: arm first"))
            return CmdResult.DENIED
        if self.mode != Mode.AUTO and self.set_mode(Mode.AUTO) != CmdResult.ACCEPTED:
            return CmdResult.DENIED
        if first_seq is not None or self.runner.state in (MissionState.NOT_STARTED, MissionState.COMPLETE):
            self.runner.start(self, first_seq)
        else:
            self.runner.resume(self)
        self._want_flight = True
        return CmdResult.ACCEPTED

    def goto(self, target_ned_m: Vec3, *, yaw_rad: float | None = None) -> CmdResult:
        """Fly to a point (GUIDED, airborne)."""
        if not all(math.isfinite(v) for v in target_ned_m) or self.mode != Mode.GUIDED:
            return CmdResult.DENIED
        if not self.armed or self.body.on_ground:
            return CmdResult.DENIED
        self._nav = self.leg_to(target_ned_m, yaw_rad=yaw_rad)
        return CmdResult.ACCEPTED

    def set_speed(self, speed_m_s: float) -> CmdResult:
        if not (math.isfinite(speed_m_s) and 0.0 < speed_m_s <= MAX_SPEED_M_S):
            return CmdResult.DENIED
        self.cruise_speed_m_s = min(speed_m_s, self.params.limits.max_speed_xy_m_s)
        return CmdResult.ACCEPTED

    def set_mission(self, mission: Mission) -> None:
        """Replace the stored mission (after a complete upload or a clear); AUTO then holds position."""
        was_running = self.mode == Mode.AUTO and self.runner.state == MissionState.ACTIVE
        self.runner = MissionRunner(mission)
        if was_running:
            self._nav = Hold(self._last_sp.pos_ned_m, self._last_sp.yaw_rad)

    def set_current(self, seq: int) -> bool:
        running = self.mode == Mode.AUTO and self.armed and not self.body.on_ground
        return self.runner.set_current(self, seq, running=running)

    def gcs_seen(self, wall_s: float) -> None:
        """A packet from a ground station arrived at wall-clock time ``wall_s``."""
        self._last_gcs_wall_s = wall_s
        if self.failsafe_active:
            self.failsafe_active = False
            self.events.append(StatusText(Severity.INFO, "GCS link regained"))

    # -- the tick -------------------------------------------------------------------------------------------
    @property
    def landed_state(self) -> LandedState:
        if self.body.on_ground:
            return LandedState.ON_GROUND
        nav = self._active_nav()
        if isinstance(nav, Descend):
            return LandedState.LANDING
        if isinstance(nav, Leg) and nav.takeoff and not nav.done:
            return LandedState.TAKEOFF
        return LandedState.IN_AIR

    def _active_nav(self) -> Nav | None:
        if self.mode == Mode.AUTO:
            return self.runner.active_nav
        return self._nav

    def motor_state(self) -> MotorState:
        if not self.armed:
            return MotorState.OFF
        if self.body.on_ground and not self._want_flight:
            return MotorState.IDLE
        return MotorState.FLY

    def update(self, dt_s: float, wall_s: float) -> Setpoint:
        """Advance the autopilot by ``dt_s`` simulated seconds from the vehicle's body state now; the setpoint
        for the controller."""
        body = self.body
        self._check_failsafe(dt_s, wall_s)
        sp: Setpoint | None = None
        if self.mode == Mode.AUTO:
            before = self.runner.state
            sp = self.runner.update(self, dt_s) if self.armed else None
            if before == MissionState.ACTIVE and self.runner.state == MissionState.COMPLETE:
                self.events.append(StatusText(Severity.INFO, "Mission complete"))
                if self.params.autopilot.mission_end_action == 1 and self.armed and not body.on_ground:
                    self.set_mode(Mode.LAND)
                    sp = None
        if sp is None:
            sp = self._update_nav(dt_s, body)
        self._check_auto_disarm(dt_s, body)
        self._last_sp = sp
        return sp

    def _update_nav(self, dt_s: float, body: RigidBodyState) -> Setpoint:
        if self._nav is None and self._phases:
            self._nav = self._phases.pop(0)()
        if self._nav is None:
            if self.armed and not body.on_ground:
                self._nav = Hold(self._last_sp.pos_ned_m, self._last_sp.yaw_rad)
            else:
                return Setpoint(body.pos_ned_m, (0.0, 0.0, 0.0), body.yaw_rad)
        sp = self._nav.update(dt_s, body)
        if self._nav.done:
            if isinstance(self._nav, Descend):
                self._nav = None
                self._phases = []
                self.landed_and_disarm()
            elif self._phases:
                self._nav = None
        return sp

    def _start_rtl(self) -> None:
        alt = max(self.params.autopilot.rtl_alt_m, -self.body.pos_ned_m[2])
        self._nav = self.climb_to(alt)
        self._phases = [lambda: self.leg_to((0.0, 0.0, -alt)), self.descend_here]

    def _check_failsafe(self, dt_s: float, wall_s: float) -> None:
        ap = self.params.autopilot
        flying = self.armed and not self.body.on_ground
        if self.failsafe_active and self.mode == Mode.LOITER:
            self._fs_hold_left_s -= dt_s
            if self._fs_hold_left_s <= 0.0:
                self.events.append(StatusText(Severity.CRITICAL, "GCS failsafe: returning to launch"))
                self.set_mode(Mode.RTL)
                self.failsafe_active = True
            return
        if (
            ap.gcs_timeout_s <= 0.0
            or self._last_gcs_wall_s is None
            or not flying
            or self.failsafe_active
            or self.mode in (Mode.RTL, Mode.LAND)
        ):
            return
        if wall_s - self._last_gcs_wall_s > ap.gcs_timeout_s:
            self.events.append(StatusText(Severity.CRITICAL, "GCS failsafe: link lost, holding"))
            self.set_mode(Mode.LOITER)
            self.failsafe_active = True
            self._fs_hold_left_s = ap.failsafe_hold_s

    def _check_auto_disarm(self, dt_s: float, body: RigidBodyState) -> None:
        delay = self.params.autopilot.disarm_delay_s
        if self.motor_state() != MotorState.IDLE or delay <= 0.0:
            self._idle_s = 0.0
            return
        self._idle_s += dt_s
        if self._idle_s >= delay:
            self.disarm()
            self.events.append(StatusText(Severity.WARNING, "Auto-disarmed: idle on the ground"))
