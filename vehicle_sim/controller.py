"""The FCND cascade controller with the paper's gains, as pure functions.

Loops (outer to inner): altitude → collective thrust; lateral position → velocity → acceleration;
roll-pitch (drives R[0,2], R[1,2] toward the commanded tilt) → p, q; yaw → r; body rates → moments;
X mixing with per-motor clamps. All frames NED / FRD, SI units.

Anti-windup of the altitude integral: it is bounded by ``limits.max_integral_z_m_s`` and frozen while the
collective thrust is saturated in the direction the error pushes, and while the vehicle is on the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vehicle_sim.dynamics import RigidBodyState, yaw_from_rot
from vehicle_sim.motors import mix
from vehicle_sim.params import VehicleParams

__all__ = [
    "Setpoint",
    "ControllerState",
    "altitude_control",
    "lateral_position_control",
    "roll_pitch_control",
    "yaw_control",
    "body_rate_control",
    "control_step",
    "wrap_pi",
]

Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class Setpoint:
    """What the autopilot asks of the controller: a position, a feed-forward velocity, a heading."""

    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    yaw_rad: float


@dataclass(frozen=True, slots=True)
class ControllerState:
    """The controller's memory: the integrated altitude error (m·s, NED z)."""

    integral_z_m_s: float = 0.0


def wrap_pi(angle_rad: float) -> float:
    """``angle_rad`` wrapped to [−π, π)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def altitude_control(
    pos_z_cmd_m: float,
    vel_z_ff_m_s: float,
    pos_z_m: float,
    vel_z_m_s: float,
    r22: float,
    integral_z_m_s: float,
    params: VehicleParams,
    dt_s: float,
    *,
    integrate: bool,
) -> tuple[float, float]:
    """(collective thrust N, new integral) for the NED altitude loop.

    Climb-rate command kp_pos_z · z error + feed-forward, clamped to [−max_ascent, +max_descent];
    acceleration kp_vel_z · rate error + ki_pos_z · ∫ z error; thrust m (g − a) / R[2,2], clamped to the
    four motors' range.
    """
    g = params.gains
    lim = params.limits
    phys = params.physical
    z_err = pos_z_cmd_m - pos_z_m
    vel_cmd = vel_z_ff_m_s + g.kp_pos_z * z_err
    vel_cmd = min(max(vel_cmd, -lim.max_ascent_rate_m_s), lim.max_descent_rate_m_s)
    accel = g.kp_vel_z * (vel_cmd - vel_z_m_s) + g.ki_pos_z * integral_z_m_s
    r22_safe = r22 if r22 > 0.1 else 0.1
    thrust = phys.mass_kg * (phys.gravity_m_s2 - accel) / r22_safe
    lo = 4.0 * phys.min_motor_thrust_n
    hi = 4.0 * phys.max_motor_thrust_n
    saturated_up = thrust >= hi  # cannot push up harder: do not integrate further "up" (negative z) error
    saturated_down = thrust <= lo
    thrust = min(max(thrust, lo), hi)
    if integrate and not ((saturated_up and z_err < 0.0) or (saturated_down and z_err > 0.0)):
        integral_z_m_s += z_err * dt_s
        bound = lim.max_integral_z_m_s
        integral_z_m_s = min(max(integral_z_m_s, -bound), bound)
    return thrust, integral_z_m_s


def lateral_position_control(
    pos_cmd_ne_m: tuple[float, float],
    vel_ff_ne_m_s: tuple[float, float],
    pos_ne_m: tuple[float, float],
    vel_ne_m_s: tuple[float, float],
    params: VehicleParams,
) -> tuple[float, float]:
    """Commanded horizontal acceleration (m/s², north, east): P on position → clamped velocity → P → clamp."""
    g = params.gains
    lim = params.limits
    vn = vel_ff_ne_m_s[0] + g.kp_pos_xy * (pos_cmd_ne_m[0] - pos_ne_m[0])
    ve = vel_ff_ne_m_s[1] + g.kp_pos_xy * (pos_cmd_ne_m[1] - pos_ne_m[1])
    speed = math.hypot(vn, ve)
    if speed > lim.max_speed_xy_m_s:
        k = lim.max_speed_xy_m_s / speed
        vn, ve = vn * k, ve * k
    an = g.kp_vel_xy * (vn - vel_ne_m_s[0])
    ae = g.kp_vel_xy * (ve - vel_ne_m_s[1])
    acc = math.hypot(an, ae)
    if acc > lim.max_horiz_accel_m_s2:
        k = lim.max_horiz_accel_m_s2 / acc
        an, ae = an * k, ae * k
    return an, ae


def roll_pitch_control(
    accel_ne_m_s2: tuple[float, float],
    rot: tuple[float, ...],
    collective_n: float,
    params: VehicleParams,
) -> tuple[float, float]:
    """Commanded body rates (p, q) in rad/s that tilt the thrust toward the commanded acceleration.

    The target R[0,2], R[1,2] are a / c with c = −collective/m, each clamped to ±max_tilt_rad; kp_bank
    turns their error into rates of change, mapped to p, q through R.
    """
    if collective_n <= 0.0:
        return 0.0, 0.0
    c = -collective_n / params.physical.mass_kg
    tilt = params.limits.max_tilt_rad
    bx_cmd = min(max(accel_ne_m_s2[0] / c, -tilt), tilt)
    by_cmd = min(max(accel_ne_m_s2[1] / c, -tilt), tilt)
    kb = params.gains.kp_bank
    bx_dot = kb * (bx_cmd - rot[2])
    by_dot = kb * (by_cmd - rot[5])
    r22 = rot[8] if abs(rot[8]) > 1e-3 else 1e-3
    p_cmd = (rot[3] * bx_dot - rot[0] * by_dot) / r22
    q_cmd = (rot[4] * bx_dot - rot[1] * by_dot) / r22
    return p_cmd, q_cmd


def yaw_control(yaw_cmd_rad: float, yaw_rad: float, params: VehicleParams) -> float:
    """Commanded yaw rate r (rad/s): kp_yaw on the wrapped heading error."""
    return params.gains.kp_yaw * wrap_pi(yaw_cmd_rad - yaw_rad)


def body_rate_control(pqr_cmd: Vec3, pqr: Vec3, params: VehicleParams) -> Vec3:
    """Body moments (N·m): M = I · kp_pqr · (rate command − rate)."""
    g = params.gains
    ph = params.physical
    return (
        ph.ixx_kg_m2 * g.kp_p * (pqr_cmd[0] - pqr[0]),
        ph.iyy_kg_m2 * g.kp_q * (pqr_cmd[1] - pqr[1]),
        ph.izz_kg_m2 * g.kp_r * (pqr_cmd[2] - pqr[2]),
    )


def control_step(
    sp: Setpoint,
    state: RigidBodyState,
    cstate: ControllerState,
    params: VehicleParams,
    dt_s: float,
) -> tuple[Vec4, ControllerState]:
    """One tick of the whole cascade: four clamped motor thrust commands (N) and the new controller state."""
    rot = state.rot_body_to_ned
    pos = state.pos_ned_m
    vel = state.vel_ned_m_s
    thrust, integral = altitude_control(
        sp.pos_ned_m[2],
        sp.vel_ned_m_s[2],
        pos[2],
        vel[2],
        rot[8],
        cstate.integral_z_m_s,
        params,
        dt_s,
        integrate=not state.on_ground,
    )
    acc = lateral_position_control(
        (sp.pos_ned_m[0], sp.pos_ned_m[1]),
        (sp.vel_ned_m_s[0], sp.vel_ned_m_s[1]),
        (pos[0], pos[1]),
        (vel[0], vel[1]),
        params,
    )
    p_cmd, q_cmd = roll_pitch_control(acc, rot, thrust, params)
    r_cmd = yaw_control(sp.yaw_rad, yaw_from_rot(rot), params)
    moment = body_rate_control((p_cmd, q_cmd, r_cmd), state.omega_body_rad_s, params)
    return mix(thrust, moment, params.physical), ControllerState(integral)
