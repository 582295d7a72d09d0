"""Rigid-body dynamics: the paper's equations, motor lag, orthonormal attitude, ground contact."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehicle_sim.dynamics import (
    RigidBodyState,
    derivative,
    euler_from_rot,
    initial_state,
    quat_wxyz_from_rot,
    rot_from_euler,
    step,
    yaw_from_rot,
)
from vehicle_sim.motors import mix, moments_from_thrusts
from vehicle_sim.params import load_vehicle_params

P = load_vehicle_params()
PH = P.physical
HOVER_N = PH.mass_kg * PH.gravity_m_s2 / 4.0


def airborne(**kw: object) -> RigidBodyState:
    base = dict(
        pos_ned_m=(0.0, 0.0, -10.0),
        vel_ned_m_s=(0.0, 0.0, 0.0),
        rot_body_to_ned=rot_from_euler(0, 0, 0),
        omega_body_rad_s=(0.0, 0.0, 0.0),
        motor_thrust_n=(HOVER_N,) * 4,
        on_ground=False,
    )
    base.update(kw)
    return RigidBodyState(**base)  # type: ignore[arg-type]


def test_hover_thrust_is_an_equilibrium() -> None:
    s = step(airborne(), (HOVER_N,) * 4, PH, 2000)
    assert np.allclose(s.pos_ned_m, (0.0, 0.0, -10.0), atol=1e-9)
    assert np.allclose(s.omega_body_rad_s, 0.0, atol=1e-12)


def test_free_fall_accelerates_at_g() -> None:
    s0 = airborne(motor_thrust_n=(0.0,) * 4)
    s = step(s0, (0.0,) * 4, PH, 1000)  # 1 s
    assert s.vel_ned_m_s[2] == pytest.approx(PH.gravity_m_s2, rel=1e-9)
    # semi-implicit Euler: z(1 s) = g·dt²·n(n+1)/2, within 0.1 % of g/2
    assert s.pos_ned_m[2] - s0.pos_ned_m[2] == pytest.approx(PH.gravity_m_s2 / 2, rel=2e-3)


def test_translation_follows_r_times_thrust() -> None:
    r = rot_from_euler(0.2, -0.1, 0.5)
    s = airborne(rot_body_to_ned=r, motor_thrust_n=(1.0, 1.5, 1.2, 0.9))
    _, acc, _ = derivative(s, PH)
    c = sum(s.motor_thrust_n)
    rm = np.array(r).reshape(3, 3)
    expected = rm @ np.array([0.0, 0.0, -c]) / PH.mass_kg + np.array([0.0, 0.0, PH.gravity_m_s2])
    assert np.allclose(acc, expected, atol=1e-12)


def test_euler_equation_and_mixer_are_consistent() -> None:
    moment = (0.01, -0.02, 0.003)
    f = mix(4.0, moment, PH)
    c, m = moments_from_thrusts(f, PH)
    assert c == pytest.approx(4.0) and np.allclose(m, moment, atol=1e-12)
    s = airborne(motor_thrust_n=f, omega_body_rad_s=(0.3, -0.2, 0.5))
    _, _, dw = derivative(s, PH)
    inertia = np.array([PH.ixx_kg_m2, PH.iyy_kg_m2, PH.izz_kg_m2])
    w = np.array(s.omega_body_rad_s)
    assert np.allclose(inertia * dw, np.array(moment) - np.cross(w, inertia * w), atol=1e-12)


def test_motor_clamps() -> None:
    f = mix(100.0, (0.0, 0.0, 0.0), PH)
    assert f == (PH.max_motor_thrust_n,) * 4
    f = mix(0.0, (3.0, 0.0, 0.0), PH)  # ±6.2 N per motor before the clamp
    assert min(f) == PH.min_motor_thrust_n and max(f) == PH.max_motor_thrust_n


def test_motor_lag_time_constants() -> None:
    s = step(airborne(motor_thrust_n=(1.0,) * 4), (2.0,) * 4, PH, 10)  # one tau up
    assert s.motor_thrust_n[0] == pytest.approx(1.0 + (1.0 - math.exp(-1.0)), rel=1e-9)
    s = step(airborne(motor_thrust_n=(2.0,) * 4), (1.0,) * 4, PH, 20)  # one tau down
    assert s.motor_thrust_n[0] == pytest.approx(2.0 - (1.0 - math.exp(-1.0)), rel=1e-9)


def test_attitude_stays_orthonormal_while_tumbling() -> None:
    s = airborne(omega_body_rad_s=(7.0, -3.0, 11.0), motor_thrust_n=(2.0, 0.5, 1.0, 3.0))
    for _ in range(100):
        s = step(s, (2.0, 0.5, 1.0, 3.0), PH, 100)  # 10 s of violent rotation
    r = np.array(s.rot_body_to_ned).reshape(3, 3)
    assert np.abs(r.T @ r - np.eye(3)).max() < 1e-12
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)


def test_torque_free_rotation_conserves_angular_momentum() -> None:
    # Equal thrusts: zero moments. |I ω| must be conserved (the explicit Euler drift is small).
    s = airborne(omega_body_rad_s=(1.0, 2.0, 0.5), motor_thrust_n=(1.0,) * 4)
    inertia = np.array([PH.ixx_kg_m2, PH.iyy_kg_m2, PH.izz_kg_m2])
    h0 = np.linalg.norm(inertia * np.array(s.omega_body_rad_s))
    s = step(s, (1.0,) * 4, PH, 1000)
    h1 = np.linalg.norm(inertia * np.array(s.omega_body_rad_s))
    assert h1 == pytest.approx(h0, rel=1e-3)  # measured 1.0e-4 relative drift over 1 s


def test_resting_on_the_ground_never_sinks() -> None:
    s = initial_state(yaw_rad=0.7)
    s = step(s, (0.5,) * 4, PH, 3000)  # thrust below weight: stays put
    assert s.on_ground and s.pos_ned_m == (0.0, 0.0, 0.0) and s.vel_ned_m_s == (0.0, 0.0, 0.0)
    falling = airborne(
        pos_ned_m=(3.0, 4.0, -2.0),
        vel_ned_m_s=(1.0, 0.0, 3.0),
        motor_thrust_n=(0.0,) * 4,
        rot_body_to_ned=rot_from_euler(0.3, 0.1, 0.7),
    )
    s = step(falling, (0.0,) * 4, PH, 3000)
    assert s.on_ground and s.pos_ned_m[2] == 0.0 and s.vel_ned_m_s == (0.0, 0.0, 0.0)
    assert s.yaw_rad == pytest.approx(0.7)  # levelled, yaw kept
    assert s.rot_body_to_ned[8] == pytest.approx(1.0)


def test_lift_off_once_thrust_exceeds_weight() -> None:
    s = step(initial_state(), (HOVER_N * 1.2,) * 4, PH, 500)
    assert not s.on_ground and s.pos_ned_m[2] < -0.05


def _hand_quat_wxyz(r: tuple[float, ...]) -> np.ndarray:
    """The simulator's former hand-written R → quaternion (w, x, y, z), kept here as the reference."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = r
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = math.sqrt(1.0 + m00 - m11 - m22) * 2.0
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = math.sqrt(1.0 + m11 - m00 - m22) * 2.0
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = math.sqrt(1.0 + m22 - m00 - m11) * 2.0
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    return np.array(q)


def test_telemetry_angles_by_scipy_equal_the_former_hand_formulas() -> None:
    rng = np.random.default_rng(7)
    for _ in range(2000):
        roll, yaw = rng.uniform(-math.pi, math.pi, 2)
        pitch = rng.uniform(-1.5, 1.5)
        r = rot_from_euler(roll, pitch, yaw)
        hand = (math.atan2(r[7], r[8]), math.asin(max(-1.0, min(1.0, -r[6]))), math.atan2(r[3], r[0]))
        assert np.allclose(euler_from_rot(r), hand, rtol=0.0, atol=1e-12)
        assert euler_from_rot(r)[2] == pytest.approx(yaw_from_rot(r), abs=1e-12)
        q = np.array(quat_wxyz_from_rot(r))
        ref = _hand_quat_wxyz(r)
        ref = ref if ref[0] >= 0.0 else -ref  # the same rotation; scipy's canonical form has w ≥ 0
        assert q[0] >= 0.0 and np.allclose(q, ref, rtol=0.0, atol=1e-12)
