"""X-configuration mixing: a collective thrust and body moments into four clamped motor thrusts.

Motor order (FCND): 0 front-left, 1 front-right, 2 rear-left, 3 rear-right; body frame FRD.
Front-left and rear-right spin the same way, so that with the drag ratio κ (m)::

    Mx = l (F0 - F1 + F2 - F3)      l = L / √2
    My = l (F0 + F1 - F2 - F3)
    Mz = -κ (F0 - F1 - F2 + F3)
"""

from __future__ import annotations

import math

from vehicle_sim.params import PhysicalParams

__all__ = ["mix", "moments_from_thrusts", "motor_lag_alphas"]

Vec4 = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]


def mix(collective_n: float, moment_body_nm: Vec3, phys: PhysicalParams) -> Vec4:
    """Motor thrusts (N) that produce ``collective_n`` and ``moment_body_nm`` (FRD, N·m), each clamped.

    The clamp is per motor to [min_motor_thrust_n, max_motor_thrust_n]; when one saturates the moments are
    no longer exact (as in FCND).
    """
    l_m = phys.arm_length_m / math.sqrt(2.0)
    p_bar = moment_body_nm[0] / l_m
    q_bar = moment_body_nm[1] / l_m
    r_bar = -moment_body_nm[2] / phys.kappa_m
    c = collective_n
    lo = phys.min_motor_thrust_n
    hi = phys.max_motor_thrust_n
    f0 = (c + p_bar + q_bar + r_bar) * 0.25
    f1 = (c - p_bar + q_bar - r_bar) * 0.25
    f2 = (c + p_bar - q_bar - r_bar) * 0.25
    f3 = (c - p_bar - q_bar + r_bar) * 0.25
    return (
        lo if f0 < lo else hi if f0 > hi else f0,
        lo if f1 < lo else hi if f1 > hi else f1,
        lo if f2 < lo else hi if f2 > hi else f2,
        lo if f3 < lo else hi if f3 > hi else f3,
    )


def moments_from_thrusts(thrust_n: Vec4, phys: PhysicalParams) -> tuple[float, Vec3]:
    """(collective N, body moments N·m) produced by four motor thrusts; the inverse of :func:`mix`."""
    f0, f1, f2, f3 = thrust_n
    l_m = phys.arm_length_m / math.sqrt(2.0)
    return (
        f0 + f1 + f2 + f3,
        (l_m * (f0 - f1 + f2 - f3), l_m * (f0 + f1 - f2 - f3), -phys.kappa_m * (f0 - f1 - f2 + f3)),
    )


def motor_lag_alphas(phys: PhysicalParams) -> tuple[float, float]:
    """Exact per-step gains of the first-order motor lag, spinning up and spinning down.

    Over one physics step a motor moves ``alpha`` of the way from its thrust to its command:
    ``alpha = 1 - exp(-dt / tau)``.
    """
    dt = phys.physics_dt_s
    return 1.0 - math.exp(-dt / phys.motor_tau_up_s), 1.0 - math.exp(-dt / phys.motor_tau_down_s)
