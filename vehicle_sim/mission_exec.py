"""Mission execution in AUTO: turns the stored items into motion primitives, one item at a time.

Per item: NAV_TAKEOFF climbs to its altitude; NAV_WAYPOINT flies a straight leg (climbing first when it starts
on the ground), counts as reached inside its acceptance radius (param2, else WPNAV_RADIUS) and then holds for
param1 seconds; NAV_LAND flies to its point (lat = lon = 0: here) and lands; NAV_RETURN_TO_LAUNCH climbs to
RTL_ALT, flies home and lands; DO_CHANGE_SPEED sets the cruise speed at once. Each finished item is reported
through ``ctx.item_reached`` (MISSION_ITEM_REACHED). Progress states follow MAVLink's MISSION_STATE.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from enum import IntEnum
from typing import Protocol

from vehicle_sim.controller import Setpoint
from vehicle_sim.dynamics import RigidBodyState
from vehicle_sim.geo import Home
from vehicle_sim.mission import Cmd, Mission, MissionItem, item_target_ned
from vehicle_sim.navigation import Hold, Nav
from vehicle_sim.params import VehicleParams

__all__ = ["MissionState", "MissionRunner", "NavContext", "TAKEOFF_ACCEPT_M", "MIN_CLIMB_ALT_M"]

Vec3 = tuple[float, float, float]

TAKEOFF_ACCEPT_M = 0.5
"""A take-off is complete within this many metres of its altitude."""
MIN_CLIMB_ALT_M = 1.0
"""A waypoint started on the ground climbs first to its altitude, but at least this high (m above home)."""


class MissionState(IntEnum):
    """MAVLink MISSION_STATE."""

    NO_MISSION = 1
    NOT_STARTED = 2
    ACTIVE = 3
    PAUSED = 4
    COMPLETE = 5


class NavContext(Protocol):
    """What the runner needs from the autopilot."""

    @property
    def body(self) -> RigidBodyState: ...
    @property
    def home(self) -> Home: ...
    @property
    def params(self) -> VehicleParams: ...

    cruise_speed_m_s: float

    def leg_to(self, end_ned_m: Vec3, *, yaw_rad: float | None = None) -> Nav: ...
    def climb_to(self, alt_m: float) -> Nav: ...
    def descend_here(self) -> Nav: ...
    def item_reached(self, seq: int) -> None: ...
    def landed_and_disarm(self) -> None: ...


Phase = Callable[[], Nav]


class MissionRunner:
    """Executes ``mission``; ``update`` gives the setpoint while ACTIVE."""

    def __init__(self, mission: Mission) -> None:
        self.mission = mission
        self.state = MissionState.NO_MISSION if mission.empty else MissionState.NOT_STARTED
        self.current_seq = mission.first_flown_seq
        self._phases: list[Phase] = []
        self._nav: Nav | None = None
        self._arrival: Callable[[], bool] = lambda: True
        self._hold_left_s = 0.0
        self._reached_sent = False
        self._final: Nav | None = None
        self._last_sp: Setpoint | None = None

    @property
    def active_nav(self) -> Nav | None:
        """The primitive being flown now (None between items or when not running)."""
        return self._nav

    # -- control from the autopilot -------------------------------------------------------------------------
    def start(self, ctx: NavContext, first_seq: int | None = None) -> None:
        """Start (or restart) at ``first_seq`` (default: the first flown item)."""
        if self.mission.empty:
            self.state = MissionState.NO_MISSION
            return
        seq = self.mission.first_flown_seq if first_seq is None else first_seq
        seq = min(max(seq, self.mission.first_flown_seq), len(self.mission.items) - 1)
        ctx.cruise_speed_m_s = ctx.params.autopilot.wp_speed_m_s
        self.state = MissionState.ACTIVE
        self._begin(ctx, seq)

    def resume(self, ctx: NavContext) -> None:
        """Continue the current item from where the vehicle is (after a pause)."""
        if self.state in (MissionState.PAUSED, MissionState.ACTIVE):
            self.state = MissionState.ACTIVE
            self._begin(ctx, self.current_seq)
        elif self.state == MissionState.NOT_STARTED:
            self.start(ctx)

    def pause(self) -> None:
        if self.state == MissionState.ACTIVE:
            self.state = MissionState.PAUSED

    def set_current(self, ctx: NavContext, seq: int, *, running: bool) -> bool:
        """Jump to item ``seq``; False (nothing changes) if it is not a flown item."""
        if not self.mission.first_flown_seq <= seq < len(self.mission.items):
            return False
        self.current_seq = seq
        if running and self.state in (MissionState.ACTIVE, MissionState.COMPLETE):
            self.state = MissionState.ACTIVE
            self._begin(ctx, seq)
        elif self.state == MissionState.COMPLETE:
            self.state = MissionState.NOT_STARTED
        return True

    # -- execution ------------------------------------------------------------------------------------------
    def update(self, ctx: NavContext, dt_s: float) -> Setpoint | None:
        """The setpoint for this tick, or None when there is nothing to fly (not ACTIVE and no final hold)."""
        if self.state != MissionState.ACTIVE:
            return self._final.update(dt_s, ctx.body) if self._final is not None else None
        sp: Setpoint | None = None
        for _ in range(len(self.mission.items) + 1):  # instantaneous items chain within one tick
            if self._nav is None:
                self._nav = self._phases.pop(0)()
            sp = self._nav.update(dt_s, ctx.body)
            if not self._nav.done:
                return sp
            if self._phases:  # next phase of the same item from the next tick on
                self._nav = None
                return sp
            if not self._arrival():
                return sp
            if not self._reached_sent:
                self._reached_sent = True
                ctx.item_reached(self.current_seq)
            if self._hold_left_s > 0.0:
                self._hold_left_s -= dt_s
                return sp
            self._last_sp = sp
            if not self._next(ctx):
                return self._final.update(dt_s, ctx.body) if self._final is not None else sp
        return sp

    def _next(self, ctx: NavContext) -> bool:
        if self.current_seq + 1 >= len(self.mission.items):
            self.state = MissionState.COMPLETE
            b = ctx.body
            # Hold where the last item put its target (the vehicle is already inside its radius).
            pos = self._last_sp.pos_ned_m if self._last_sp is not None and not b.on_ground else b.pos_ned_m
            self._final = Hold(pos, b.yaw_rad)
            self._nav = None
            return False
        self._begin(ctx, self.current_seq + 1)
        return True

    def _begin(self, ctx: NavContext, seq: int) -> None:
        self.current_seq = seq
        self._final = None
        self._reached_sent = False
        self._hold_left_s = 0.0
        self._nav = None
        item = self.mission.items[seq]
        self._phases, self._arrival = self._plan(ctx, item)
        if not self._phases:  # instantaneous item (DO_*): reached at once
            self._phases = [lambda: Hold(ctx.body.pos_ned_m, ctx.body.yaw_rad)]

    def _plan(self, ctx: NavContext, item: MissionItem) -> tuple[list[Phase], Callable[[], bool]]:
        body = ctx.body
        ap = ctx.params.autopilot
        cmd = item.command
        if cmd == Cmd.DO_CHANGE_SPEED:
            if item.param2 > 0.0:
                ctx.cruise_speed_m_s = min(item.param2, ctx.params.limits.max_speed_xy_m_s)
            return [], lambda: True
        if cmd == Cmd.NAV_TAKEOFF:
            target = item_target_ned(item, ctx.home, body.pos_ned_m)
            alt = -target[2]

            def took_off() -> bool:
                return abs(-ctx.body.pos_ned_m[2] - alt) <= TAKEOFF_ACCEPT_M or -ctx.body.pos_ned_m[2] > alt

            if -body.pos_ned_m[2] >= alt:
                return [lambda: Hold(ctx.body.pos_ned_m, ctx.body.yaw_rad)], lambda: True
            return [lambda: ctx.climb_to(alt)], took_off
        if cmd == Cmd.NAV_WAYPOINT:
            target = item_target_ned(item, ctx.home, body.pos_ned_m)
            radius = item.param2 if item.param2 > 0.0 else ap.wp_radius_m
            yaw = None if math.isnan(item.param4) else math.radians(item.param4)
            phases: list[Phase] = []
            if body.on_ground:
                phases.append(lambda: ctx.climb_to(max(-target[2], MIN_CLIMB_ALT_M)))
            phases.append(lambda: ctx.leg_to(target, yaw_rad=yaw))

            def arrived() -> bool:
                p = ctx.body.pos_ned_m
                return math.dist(p, target) <= radius

            self._hold_left_s = item.param1
            return phases, arrived
        if cmd == Cmd.NAV_LAND:
            target = item_target_ned(item, ctx.home, body.pos_ned_m)
            here_z = body.pos_ned_m[2]
            return self._landing(ctx, [lambda: ctx.leg_to((target[0], target[1], here_z))])
        if cmd == Cmd.NAV_RETURN_TO_LAUNCH:
            alt = max(ctx.params.autopilot.rtl_alt_m, -body.pos_ned_m[2])
            return self._landing(ctx, [lambda: ctx.climb_to(alt), lambda: ctx.leg_to((0.0, 0.0, -alt))])
        return [lambda: Hold(ctx.body.pos_ned_m, ctx.body.yaw_rad)], lambda: True

    def _landing(self, ctx: NavContext, before: list[Phase]) -> tuple[list[Phase], Callable[[], bool]]:
        def landed() -> bool:
            ctx.landed_and_disarm()
            return True

        if ctx.body.on_ground:
            return [lambda: Hold(ctx.body.pos_ned_m, ctx.body.yaw_rad)], landed
        return [*before, ctx.descend_here], landed
