"""Rigid-body dynamics: the paper's equations, motor lag, orthonormal attitude, ground contact."""

from __future__ import annotations

import dataclasses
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


def _free_flight(rng: np.random.Generator) -> RigidBodyState:
    """Airborne, tilted, rotating, with four unequal (constant) motor thrusts: every term of derivative()."""
    return airborne(
        vel_ned_m_s=tuple(rng.uniform(-3.0, 3.0, 3)),
        rot_body_to_ned=rot_from_euler(*rng.uniform(-0.6, 0.6, 3)),
        omega_body_rad_s=tuple(rng.uniform(-2.0, 2.0, 3)),
        motor_thrust_n=tuple(rng.uniform(0.8, 1.6, 4)),
    )


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def test_one_step_is_the_state_plus_dt_times_its_derivative() -> None:
    # step() inlines derivative(); with the motor commands equal to the thrusts (no lag) one step is
    # semi-implicit Euler: v and ω advance by exactly dt·derivative, p by dt·v_new (dt² away from
    # dt·dp/dt), and R by the exact rotation over ω_new (O(dt²) from R + dt·R[ω]×).
    rng = np.random.default_rng(11)
    dt = PH.physics_dt_s
    for _ in range(50):
        s0 = _free_flight(rng)
        dp, dv, dw = (np.array(d) for d in derivative(s0, PH))
        s1 = step(s0, s0.motor_thrust_n, PH, 1)
        assert s1.motor_thrust_n == s0.motor_thrust_n
        assert np.allclose(s1.vel_ned_m_s, np.array(s0.vel_ned_m_s) + dt * dv, rtol=0.0, atol=1e-13)
        assert np.allclose(s1.omega_body_rad_s, np.array(s0.omega_body_rad_s) + dt * dw, rtol=0.0, atol=1e-13)
        p_res = np.array(s1.pos_ned_m) - (np.array(s0.pos_ned_m) + dt * dp)
        assert np.allclose(p_res, dt * dt * dv, rtol=0.0, atol=1e-13)  # the semi-implicit O(dt²) term
        r0 = np.array(s0.rot_body_to_ned).reshape(3, 3)
        r_res = np.array(s1.rot_body_to_ned).reshape(3, 3) - (
            r0 + dt * r0 @ _skew(np.array(s0.omega_body_rad_s))
        )
        w = np.linalg.norm(s0.omega_body_rad_s)
        assert np.abs(r_res).max() <= dt * dt * (w * w + np.linalg.norm(dw))  # O(dt²), with its constant


def _rk4_reference(s0: RigidBodyState, t_s: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p, v, ω) after ``t_s`` by classical RK4 on derivative() plus dR/dt = R·[ω]×, ``n`` steps."""
    thrusts = s0.motor_thrust_n

    def f(y: np.ndarray) -> np.ndarray:
        r = y[6:15]
        s = RigidBodyState(tuple(y[0:3]), tuple(y[3:6]), tuple(r), tuple(y[15:18]), thrusts, False)  # type: ignore[arg-type]
        dp, dv, dw = derivative(s, PH)
        dr = r.reshape(3, 3) @ _skew(y[15:18])
        return np.concatenate([dp, dv, dr.ravel(), dw])

    y = np.concatenate([s0.pos_ned_m, s0.vel_ned_m_s, s0.rot_body_to_ned, s0.omega_body_rad_s])
    h = t_s / n
    for _ in range(n):
        k1 = f(y)
        k2 = f(y + 0.5 * h * k1)
        k3 = f(y + 0.5 * h * k2)
        k4 = f(y + h * k3)
        y = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return y[0:3], y[3:6], y[15:18]


def test_the_integrator_converges_to_the_derivative_at_first_order() -> None:
    # Over 0.2 s of tumbling flight, step()'s error against a fine RK4 solution of derivative() halves
    # when its step halves: the fixed-step integrator solves exactly the equations derivative() states.
    s0 = _free_flight(np.random.default_rng(3))
    t_s = 0.2
    p_ref, v_ref, w_ref = _rk4_reference(s0, t_s, 4000)
    errors = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        ph = dataclasses.replace(PH, physics_dt_s=dt, control_dt_s=dt)
        s = step(s0, s0.motor_thrust_n, ph, round(t_s / dt))
        errors.append(
            max(
                np.abs(np.array(s.pos_ned_m) - p_ref).max(),
                np.abs(np.array(s.vel_ned_m_s) - v_ref).max(),
                np.abs(np.array(s.omega_body_rad_s) - w_ref).max(),
            )
        )
    assert errors[0] < 1e-2
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert 0.4 < fine / coarse < 0.6, errors  # first order: half the step, half the error
