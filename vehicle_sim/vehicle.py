"""One simulated vehicle: autopilot → cascade controller → motors → rigid body, stepped in fixed frames.

A frame is one autopilot tick (:data:`AUTOPILOT_DT_S`); inside it the controller runs every
``physical.control_dt_s`` and the physics every ``physical.physics_dt_s``. Between autopilot ticks the
controller's target slides along the autopilot's feed-forward velocity, so the moving target stays smooth.
No I/O here; the MAVLink server and the benchmarks drive :meth:`Vehicle.advance_frame`.
"""

from __future__ import annotations

from dataclasses import dataclass

from vehicle_sim.autopilot import Autopilot, MotorState
from vehicle_sim.controller import ControllerState, Setpoint, control_step
from vehicle_sim.dynamics import RigidBodyState, initial_state, step
from vehicle_sim.geo import Home
from vehicle_sim.params import VehicleParams

__all__ = ["AUTOPILOT_DT_S", "DISARMED_CURRENT_A", "Vehicle", "BatteryState"]

AUTOPILOT_DT_S = 0.02
"""Autopilot period (50 Hz), a whole multiple of the controller period: the simulation's frame."""
DISARMED_CURRENT_A = 0.1
"""Battery current while disarmed (the electronics alone), A."""
_AMPERE_SECONDS_PER_MAH = 3.6


@dataclass(frozen=True)
class BatteryState:
    voltage_v: float
    current_a: float
    consumed_mah: float
    remaining_pct: int


class Vehicle:
    """The simulated vehicle; ``t_s`` is simulated time since boot."""

    def __init__(self, params: VehicleParams, home: Home, *, yaw_rad: float = 0.0) -> None:
        self.params = params
        self.home = home
        self.body: RigidBodyState = initial_state(yaw_rad=yaw_rad)
        self.cstate = ControllerState()
        self.autopilot = Autopilot(self)  # reads params, home and body from here: one owner each
        self.t_s = 0.0
        self.consumed_mah = 0.0
        self.current_a = params.battery.idle_current_a
        self.motor_cmd_n: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        ctrl_per_frame = AUTOPILOT_DT_S / params.physical.control_dt_s
        if abs(ctrl_per_frame - round(ctrl_per_frame)) > 1e-9:
            raise ValueError(
                f"control_dt_s must divide {AUTOPILOT_DT_S} s, got {params.physical.control_dt_s}"
            )

    def set_params(self, params: VehicleParams) -> None:
        """Use ``params`` from the next control tick on (controller and autopilot read this one object)."""
        self.params = params

    def advance_frame(self, wall_s: float) -> None:
        """Simulate one autopilot period; ``wall_s`` is the wall clock, for the ground-link failsafe."""
        params = self.params
        phys = params.physical
        ctrl_dt = phys.control_dt_s
        n_phys = phys.physics_steps_per_control
        n_ctrl = round(AUTOPILOT_DT_S / ctrl_dt)
        sp = self.autopilot.update(AUTOPILOT_DT_S, wall_s)
        motors = self.autopilot.motor_state()
        body = self.body
        cstate = self.cstate
        cmd = self.motor_cmd_n
        if motors == MotorState.FLY:
            (px, py, pz), (vx, vy, vz) = sp.pos_ned_m, sp.vel_ned_m_s
            for k in range(n_ctrl):
                lead = (k + 1) * ctrl_dt - AUTOPILOT_DT_S  # ≤ 0: the target at this tick's time
                spk = Setpoint((px + vx * lead, py + vy * lead, pz + vz * lead), sp.vel_ned_m_s, sp.yaw_rad)
                cmd, cstate = control_step(spk, body, cstate, params, ctrl_dt)
                body = step(body, cmd, phys, n_phys)
        else:
            idle = phys.min_motor_thrust_n if motors == MotorState.IDLE else 0.0
            cmd = (idle, idle, idle, idle)
            cstate = ControllerState()
            body = step(body, cmd, phys, n_phys * n_ctrl)
        self.body = body
        self.cstate = cstate
        self.motor_cmd_n = cmd
        self.t_s += AUTOPILOT_DT_S
        bat = params.battery
        thrust = sum(body.motor_thrust_n)
        self.current_a = (
            (bat.idle_current_a + bat.current_per_thrust_a_n * thrust)
            if self.autopilot.armed
            else DISARMED_CURRENT_A
        )
        self.consumed_mah += self.current_a * AUTOPILOT_DT_S / _AMPERE_SECONDS_PER_MAH

    def battery(self) -> BatteryState:
        bat = self.params.battery
        frac = max(0.0, 1.0 - self.consumed_mah / bat.capacity_mah)
        volts = bat.voltage_empty_v + (bat.voltage_full_v - bat.voltage_empty_v) * frac
        return BatteryState(volts, self.current_a, self.consumed_mah, int(round(100.0 * frac)))
