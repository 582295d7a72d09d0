"""Rigid-body quadrotor dynamics (the paper's equations) with FCND's motor lag and ground contact.

Frames: world NED (metres, origin at home on the ground, z down), body FRD. ``rot_body_to_ned`` is the
rotation matrix R (body → world), stored row-major as 9 floats. With c the collective thrust (N)
along −z_body:

    m · dv/dt = m·[0, 0, g] + R · [0, 0, −c]           (the paper's R·[0,0,c] − g, written in NED)
    dR/dt     = R · [ω]×
    I · dω/dt = M − ω × (I ω)                          (Euler's equation, I diagonal)

Integration: semi-implicit Euler for velocity and position, the exact exponential map for R over one step
(so R stays a rotation), a Gram–Schmidt pass after each call, and the exact first-order motor lag.
The ground is the plane z = 0: the vehicle never sinks below it; touching it kills velocity and rates and
levels the attitude (yaw kept); it lifts off once the thrust's vertical part exceeds its weight.

The inner loop works on plain floats: it is the simulator's hot path.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from vehicle_sim.motors import moments_from_thrusts, motor_lag_alphas
from vehicle_sim.params import PhysicalParams

__all__ = [
    "RigidBodyState",
    "initial_state",
    "step",
    "yaw_from_rot",
    "euler_from_rot",
    "quat_wxyz_from_rot",
    "rot_from_euler",
    "derivative",
]

Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]
Mat9 = tuple[float, float, float, float, float, float, float, float, float]


@dataclass(frozen=True, slots=True)
class RigidBodyState:
    """The vehicle's true state.

    pos_ned_m: position of the centre of mass, world NED, m. vel_ned_m_s: its velocity, m/s.
    rot_body_to_ned: R, row-major 3×3. omega_body_rad_s: body rates p, q, r (FRD), rad/s.
    motor_thrust_n: the four motors' actual thrusts (N), order as in :mod:`vehicle_sim.motors`.
    on_ground: resting on the ground plane (the landed state).
    """

    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    rot_body_to_ned: Mat9
    omega_body_rad_s: Vec3
    motor_thrust_n: Vec4
    on_ground: bool

    @property
    def yaw_rad(self) -> float:
        """Heading (rad, −π..π, from north), :func:`yaw_from_rot` of the attitude."""
        return yaw_from_rot(self.rot_body_to_ned)


def rot_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Mat9:
    """R (body → NED) for ZYX Euler angles (yaw, then pitch, then roll), row-major."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return (
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )


def yaw_from_rot(r: Sequence[float]) -> float:
    """Yaw (rad, −π..π, clockwise from north seen from above) of R: the one place it is taken from R."""
    return math.atan2(r[3], r[0])


def _rotation(r: Mat9) -> Rotation:
    return Rotation.from_matrix(np.asarray(r, dtype=float).reshape(3, 3))


def euler_from_rot(r: Mat9) -> Vec3:
    """(roll, pitch, yaw) in rad, ZYX convention (yaw, then pitch, then roll; the inverse of
    :func:`rot_from_euler`), of R, by scipy's ``Rotation.as_euler("ZYX")``. At gimbal lock (pitch ±π/2)
    roll is 0."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # scipy warns at gimbal lock; the convention above holds
        yaw, pitch, roll = _rotation(r).as_euler("ZYX")
    return float(roll), float(pitch), float(yaw)


def quat_wxyz_from_rot(r: Mat9) -> Vec4:
    """Unit quaternion (w, x, y, z), scalar first, Hamilton convention, body → NED, of R, with w ≥ 0
    (scipy's canonical form; q and −q are the same rotation)."""
    w, x, y, z = _rotation(r).as_quat(canonical=True, scalar_first=True)
    return float(w), float(x), float(y), float(z)


def initial_state(*, yaw_rad: float = 0.0) -> RigidBodyState:
    """At rest on the ground at the origin, level, facing ``yaw_rad``, motors stopped."""
    return RigidBodyState(
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        rot_from_euler(0.0, 0.0, yaw_rad),
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0, 0.0),
        True,
    )


def derivative(state: RigidBodyState, phys: PhysicalParams) -> tuple[Vec3, Vec3, Vec3]:
    """(dp/dt, dv/dt, dω/dt) in free flight for the state's actual motor thrusts (no ground, no lag).

    A reference for tests; :func:`step` inlines the same equations.
    """
    c, (mx, my, mz) = moments_from_thrusts(state.motor_thrust_n, phys)
    r = state.rot_body_to_ned
    m = phys.mass_kg
    acc = (-r[2] * c / m, -r[5] * c / m, phys.gravity_m_s2 - r[8] * c / m)
    p, q, rr = state.omega_body_rad_s
    ix, iy, iz = phys.ixx_kg_m2, phys.iyy_kg_m2, phys.izz_kg_m2
    domega = (
        (mx - (q * iz * rr - rr * iy * q)) / ix,
        (my - (rr * ix * p - p * iz * rr)) / iy,
        (mz - (p * iy * q - q * ix * p)) / iz,
    )
    return state.vel_ned_m_s, acc, domega


def _orthonormalize(r: list[float]) -> Mat9:
    # Gram–Schmidt on the columns of R.
    x0, x1, x2 = r[0], r[3], r[6]
    n = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    x0, x1, x2 = x0 / n, x1 / n, x2 / n
    y0, y1, y2 = r[1], r[4], r[7]
    d = x0 * y0 + x1 * y1 + x2 * y2
    y0, y1, y2 = y0 - d * x0, y1 - d * x1, y2 - d * x2
    n = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    y0, y1, y2 = y0 / n, y1 / n, y2 / n
    z0, z1, z2 = x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0
    return (x0, y0, z0, x1, y1, z1, x2, y2, z2)


def _level(yaw: float) -> list[float]:
    cy, sy = math.cos(yaw), math.sin(yaw)
    return [cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0]


def step(state: RigidBodyState, motor_cmd_n: Vec4, phys: PhysicalParams, n_steps: int = 1) -> RigidBodyState:
    """Advance ``n_steps`` physics steps of ``phys.physics_dt_s`` with the motor commands held constant.

    motor_cmd_n: commanded thrust per motor (N), already clamped by the mixer (0 for stopped motors).
    """
    dt = phys.physics_dt_s
    m = phys.mass_kg
    g = phys.gravity_m_s2
    ix, iy, iz = phys.ixx_kg_m2, phys.iyy_kg_m2, phys.izz_kg_m2
    l_m = phys.arm_length_m / math.sqrt(2.0)
    kappa = phys.kappa_m
    a_up, a_down = motor_lag_alphas(phys)
    c0, c1, c2, c3 = motor_cmd_n
    px, py, pz = state.pos_ned_m
    vx, vy, vz = state.vel_ned_m_s
    wp, wq, wr = state.omega_body_rad_s
    f0, f1, f2, f3 = state.motor_thrust_n
    r = list(state.rot_body_to_ned)
    grounded = state.on_ground
    for _ in range(n_steps):
        f0 += (c0 - f0) * (a_up if c0 > f0 else a_down)
        f1 += (c1 - f1) * (a_up if c1 > f1 else a_down)
        f2 += (c2 - f2) * (a_up if c2 > f2 else a_down)
        f3 += (c3 - f3) * (a_up if c3 > f3 else a_down)
        c = f0 + f1 + f2 + f3
        az = g - r[8] * c / m
        if grounded:
            if az >= 0.0:
                continue  # resting: the ground carries the rest of the weight
            grounded = False
        ax = -r[2] * c / m
        ay = -r[5] * c / m
        vx += ax * dt
        vy += ay * dt
        vz += az * dt
        px += vx * dt
        py += vy * dt
        pz += vz * dt
        mx = l_m * (f0 - f1 + f2 - f3)
        my = l_m * (f0 + f1 - f2 - f3)
        mz = -kappa * (f0 - f1 - f2 + f3)
        dwp = (mx - (iz - iy) * wq * wr) / ix
        dwq = (my - (ix - iz) * wr * wp) / iy
        dwr = (mz - (iy - ix) * wp * wq) / iz
        wp += dwp * dt
        wq += dwq * dt
        wr += dwr * dt
        # R <- R · exp([ω]× dt), Rodrigues with unit axis k and angle θ.
        w2 = wp * wp + wq * wq + wr * wr
        if w2 > 1e-24:
            wn = math.sqrt(w2)
            th = wn * dt
            s = math.sin(th)
            oc = 1.0 - math.cos(th)
            kx, ky, kz = wp / wn, wq / wn, wr / wn
            e00 = 1.0 - oc * (ky * ky + kz * kz)
            e11 = 1.0 - oc * (kx * kx + kz * kz)
            e22 = 1.0 - oc * (kx * kx + ky * ky)
            e01 = oc * kx * ky - s * kz
            e10 = oc * kx * ky + s * kz
            e02 = oc * kx * kz + s * ky
            e20 = oc * kx * kz - s * ky
            e12 = oc * ky * kz - s * kx
            e21 = oc * ky * kz + s * kx
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
            r = [
                r00 * e00 + r01 * e10 + r02 * e20,
                r00 * e01 + r01 * e11 + r02 * e21,
                r00 * e02 + r01 * e12 + r02 * e22,
                r10 * e00 + r11 * e10 + r12 * e20,
                r10 * e01 + r11 * e11 + r12 * e21,
                r10 * e02 + r11 * e12 + r12 * e22,
                r20 * e00 + r21 * e10 + r22 * e20,
                r20 * e01 + r21 * e11 + r22 * e21,
                r20 * e02 + r21 * e12 + r22 * e22,
            ]
        if pz >= 0.0 and vz >= 0.0:
            # Touch-down: no sinking, no bounce, no sliding; the legs level the frame.
            pz = 0.0
            vx = vy = vz = 0.0
            wp = wq = wr = 0.0
            r = _level(yaw_from_rot(r))
            grounded = True
    if grounded:
        pz = 0.0
    return RigidBodyState(
        (px, py, pz), (vx, vy, vz), _orthonormalize(r), (wp, wq, wr), (f0, f1, f2, f3), grounded
    )
