"""The FCND cascade with the paper's gains, closed around the real dynamics: measured responses.

Bounds are the measured values (in the comments) plus a small margin; they fail if a gain, a limit, the
mixer or the dynamics change the response.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from vehicle_sim.controller import ControllerState, Setpoint, altitude_control, control_step, wrap_pi
from vehicle_sim.dynamics import RigidBodyState, initial_state, rot_from_euler, step, yaw_from_rot
from vehicle_sim.params import load_vehicle_params, with_param

P = load_vehicle_params()
PH = P.physical
DT = PH.control_dt_s
HOVER_N = PH.mass_kg * PH.gravity_m_s2 / 4.0


def hovering(alt_m: float = 10.0) -> RigidBodyState:
    return RigidBodyState(
        (0.0, 0.0, -alt_m), (0.0, 0.0, 0.0), rot_from_euler(0, 0, 0), (0.0, 0.0, 0.0), (HOVER_N,) * 4, False
    )


def fly(
    state: RigidBodyState, setpoint: Callable[[float], Setpoint], duration_s: float, params=P
) -> tuple[np.ndarray, list[RigidBodyState], list[tuple[float, ...]]]:
    c = ControllerState()
    t = np.arange(int(round(duration_s / DT))) * DT
    states, cmds = [], []
    for tk in t:
        cmd, c = control_step(setpoint(float(tk)), state, c, params, DT)
        state = step(state, cmd, params.physical, params.physical.physics_steps_per_control)
        states.append(state)
        cmds.append(cmd)
    return t + DT, states, cmds


def settling_time(t: np.ndarray, y: np.ndarray, target: float, band: float) -> float:
    outside = np.nonzero(np.abs(y - target) > band)[0]
    return float(t[outside[-1]]) if len(outside) else 0.0


def test_hover_equilibrium_each_motor_carries_a_quarter_of_the_weight() -> None:
    _, states, cmds = fly(hovering(), lambda t: Setpoint((0.0, 0.0, -10.0), (0.0, 0.0, 0.0), 0.0), 5.0)
    assert np.allclose(cmds[-1], HOVER_N, rtol=1e-6)  # 1.22625 N = 0.5 kg · 9.81 / 4
    assert np.allclose(states[-1].motor_thrust_n, HOVER_N, rtol=1e-6)
    assert np.allclose(states[-1].pos_ned_m, (0.0, 0.0, -10.0), atol=1e-6)


def test_hover_from_a_wrong_integrator_converges_back() -> None:
    # 0.5 m·s of stale integral is a 1 m/s² bias. Measured: peak altitude error 0.055 m, then a slow mode
    # decaying with τ ≈ 8.3 s (theory: kpVelZ·kpPosZ / kiPosZ = 8.75 s): 0.0190 m at 10 s, 0.0057 m at 20 s.
    sp = Setpoint((0.0, 0.0, -10.0), (0.0, 0.0, 0.0), 0.0)
    state, c = hovering(), ControllerState(integral_z_m_s=0.5)
    errs = []
    for _ in range(10000):  # 20 s
        cmd, c = control_step(sp, state, c, P, DT)
        state = step(state, cmd, PH, PH.physics_steps_per_control)
        errs.append(abs(state.pos_ned_m[2] + 10.0))
    assert max(errs) < 0.06
    assert errs[4999] < 0.021 and errs[-1] < 0.0065
    assert 0.25 < errs[-1] / errs[4999] < 0.35  # e^(-10/8.3) = 0.30


def test_one_metre_position_step() -> None:
    t, states, _ = fly(hovering(), lambda t: Setpoint((1.0, 0.0, -10.0), (0.0, 0.0, 0.0), 0.0), 10.0)
    x = np.array([s.pos_ned_m[0] for s in states])
    z = np.array([s.pos_ned_m[2] for s in states])
    overshoot = x.max() - 1.0
    # Measured: overshoot 0.096 m (9.6 %); 5 % settling 4.10 s; 2 % settling 4.64 s; altitude within 1 mm.
    # The outer loops behave like s² + 1.5 s + 1.5 (kpVelXY 1.5, kpPosXY·kpVelXY 1.5): ζ 0.61, 8.8 %
    # overshoot predicted.
    assert 0.07 < overshoot < 0.12
    assert settling_time(t, x, 1.0, 0.05) < 4.5
    assert settling_time(t, x, 1.0, 0.02) < 5.0
    assert abs(x[-1] - 1.0) < 0.005
    assert np.abs(z + 10.0).max() < 0.01


def test_yaw_step() -> None:
    t, states, _ = fly(hovering(), lambda t: Setpoint((0.0, 0.0, -10.0), (0.0, 0.0, 0.0), 1.0), 5.0)
    yaw = np.array([yaw_from_rot(s.rot_body_to_ned) for s in states])
    # Measured: no overshoot (peak 1.000 rad), 5 % settling 0.96 s, 2 % settling 1.19 s: kpYaw 2.5 behind the
    # faster yaw-rate loop (kpR 10) acts like a first-order lag of 0.4 s.
    assert yaw.max() < 1.0 + 0.01
    assert settling_time(t, yaw, 1.0, 0.05) < 1.1
    assert settling_time(t, yaw, 1.0, 0.02) < 1.35
    assert abs(yaw[-1] - 1.0) < 1e-3


def test_yaw_error_wraps_the_short_way() -> None:
    assert wrap_pi(math.radians(350.0)) == pytest.approx(math.radians(-10.0))
    _, states, _ = fly(hovering(), lambda t: Setpoint((0.0, 0.0, -10.0), (0.0, 0.0, 0.0), -3.0), 0.2)
    yaw = [yaw_from_rot(s.rot_body_to_ned) for s in states]
    assert yaw[-1] < 0.0  # turns toward −3 rad, not through +π


def _square(side_m: float, speed_m_s: float) -> Callable[[float], Setpoint]:
    corners = [(0.0, 0.0), (side_m, 0.0), (side_m, side_m), (0.0, side_m), (0.0, 0.0)]

    def sp(t: float) -> Setpoint:
        s = (t * speed_m_s) % (4 * side_m)
        i = int(s // side_m)
        f = s - i * side_m
        (a, b), (c, d) = corners[i], corners[i + 1]
        ux, uy = (c - a) / side_m, (d - b) / side_m
        return Setpoint((a + ux * f, b + uy * f, -10.0), (ux * speed_m_s, uy * speed_m_s, 0.0), 0.0)

    return sp


def _distance_to_square(x: float, y: float, side_m: float) -> float:
    corners = [(0.0, 0.0), (side_m, 0.0), (side_m, side_m), (0.0, side_m), (0.0, 0.0)]
    best = math.inf
    for (a, b), (c, d) in zip(corners, corners[1:], strict=False):
        ux, uy = c - a, d - b
        u = max(0.0, min(1.0, ((x - a) * ux + (y - b) * uy) / (side_m * side_m)))
        best = min(best, math.hypot(x - a - ux * u, y - b - uy * u))
    return best


def test_square_path_at_one_metre_per_second() -> None:
    side, speed = 10.0, 1.0
    lap_s = 4 * side / speed
    t, states, _ = fly(hovering(), _square(side, speed), 2 * lap_s)
    second_lap = [s for tk, s in zip(t, states, strict=True) if tk > lap_s]
    xt = np.array([_distance_to_square(s.pos_ned_m[0], s.pos_ned_m[1], side) for s in second_lap])
    z = np.array([s.pos_ned_m[2] for s in second_lap])
    # Measured over the second lap: cross-track max 0.431 m (cutting each corner, where the reference
    # turns 90° at once), RMS 0.154 m; altitude held within 2 cm.
    assert xt.max() < 0.5
    assert math.sqrt(float(np.mean(xt**2))) < 0.18
    assert np.abs(z + 10.0).max() < 0.05


def test_altitude_integral_is_bounded_and_frozen_in_saturation() -> None:
    bound = P.limits.max_integral_z_m_s
    integral = 0.0
    for _ in range(10000):  # the target 100 m above: thrust saturates, the integral must not wind
        thrust, integral = altitude_control(-110.0, 0.0, -10.0, 0.0, 1.0, integral, P, DT, integrate=True)
    assert thrust == pytest.approx(4 * PH.max_motor_thrust_n)
    assert integral == 0.0
    for _ in range(10000):  # a small steady error: the integral grows but stops at its bound
        _, integral = altitude_control(-10.05, 0.0, -10.0, 0.0, 1.0, integral, P, DT, integrate=True)
    assert integral == pytest.approx(-bound)
    _, frozen = altitude_control(-12.0, 0.0, 0.0, 0.0, 1.0, 0.3, P, DT, integrate=False)
    assert frozen == 0.3


def test_on_the_ground_the_integral_does_not_move() -> None:
    c = ControllerState()
    state = initial_state()
    cmd, c = control_step(Setpoint((0.0, 0.0, 0.5), (0.0, 0.0, 0.0), 0.0), state, c, P, DT)
    assert c.integral_z_m_s == 0.0


def test_a_new_gain_changes_the_response_at_once() -> None:
    slow = with_param(P, "KP_POS_XY", 0.3)
    _, fast_states, _ = fly(hovering(), lambda t: Setpoint((1.0, 0.0, -10.0), (0.0, 0.0, 0.0), 0.0), 2.0)
    _, slow_states, _ = fly(
        hovering(), lambda t: Setpoint((1.0, 0.0, -10.0), (0.0, 0.0, 0.0), 0.0), 2.0, slow
    )
    assert slow_states[-1].pos_ned_m[0] < 0.6 * fast_states[-1].pos_ned_m[0]
