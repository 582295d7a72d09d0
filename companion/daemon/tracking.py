"""Tracking-aware speeds: slow each leg so that the vehicle's overshoot at the waypoint keeps the margin.

A copter flying a mission's polyline does not turn on the spot: at each waypoint it runs past the corner
along the incoming leg before it settles on the next one. ``benchmarks/study_tracking.py`` measures it in
``vehicle_sim`` over MAVLink (take-off, a leg, a turn, a leg; the largest distance from the polyline):

=======================  =========  =====  =====  =====  =====
acceptance radius (m)    speed m/s  30°    60°    90°    135°
=======================  =========  =====  =====  =====  =====
0.1                      0.5        0.113  0.194  0.216  0.141
0.1                      1.0        0.214  0.370  0.427  0.427
0.1                      2.0        0.408  0.706  0.816  0.816
1.0                      0.5        0.113  0.194  0.216  0.141
1.0                      1.0        0.230  0.394  0.427  0.318
1.0                      2.0        0.452  0.774  0.860  0.728
=======================  =========  =====  =====  =====  =====

so the deviation at a turn of angle θ flown at speed v is close to ``k · v · s(θ)`` with k =
0.45 s (the largest ratio in the table), ``s(θ)`` = sin θ up to 90° and 1 beyond (past 90° the overshoot
points away from both legs), nearly whatever the acceptance radius (the autopilot's target stops at each
waypoint; the vehicle runs on past it). The limits use :data:`OVERSHOOT_S`, that figure with a safety
factor found by flying whole missions. A stop at the
last waypoint overshoots like a 180° turn.

:func:`leg_speeds` inverts it: the leg into waypoint i is flown at most at
``(clearance_i − R) / (OVERSHOOT_S · s(θ_i))``, where ``clearance_i`` is the distance (m) from waypoint i to
the nearest obstacle and R the robot's radius, so the overshoot stays inside the disc of free space around the
waypoint that the robot's footprint may use. Speeds are clamped to [``min_speed_m_s``, cruise].
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["OVERSHOOT_S", "BRAKE_M_S2", "turn_factor", "leg_speeds"]

#: Overshoot per metre per second of approach speed used for the limits: the corner study's 0.45 s (module
#: docstring) times a safety factor of 5/3, chosen by flying: at the vehicle's radius (0.285 m) over 250
#: fresh maps (`ground_tools benchmark --methods skelunet --fly --robot-radius-m vehicle --sample-radius-m
#: vehicle`), 0.45 left 5 flights with colliding footprints (48 samples), 0.6 one (5), 0.75 none (81 near),
#: the median flight 8.5 → 10.3 s. Successive corners and short legs overshoot more than one clean turn.
OVERSHOOT_S = 0.75
#: The deceleration the backward pass allows over a leg (m/s²): a fifth of vehicle_sim's 2.5 m/s² waypoint
#: ramps, since the vehicle lags its target (flown corners after 0.28 m legs came in 25 % over their limit).
BRAKE_M_S2 = 0.5


def turn_factor(turn_rad: float) -> float:
    """s(θ): the share of the overshoot that leaves the polyline at a turn of ``turn_rad`` (0 = straight)."""
    turn = abs(float(turn_rad))
    return math.sin(turn) if turn <= math.pi / 2 else 1.0


def _turns(points_m: np.ndarray) -> np.ndarray:
    """The turn angle (rad, 0..π) at each interior point of a polyline (N, 2); π at the last point."""
    p = np.asarray(points_m, dtype=float)
    turns = np.full(len(p), math.pi)
    for i in range(1, len(p) - 1):
        a, b = p[i] - p[i - 1], p[i + 1] - p[i]
        na, nb = np.hypot(*a), np.hypot(*b)
        if na < 1e-9 or nb < 1e-9:
            turns[i] = 0.0
            continue
        turns[i] = math.acos(max(-1.0, min(1.0, float(a @ b) / (na * nb))))
    turns[0] = 0.0
    return turns


def leg_speeds(
    points_m: np.ndarray,
    clearance_m: np.ndarray,
    *,
    robot_radius_m: float,
    cruise_m_s: float,
    min_speed_m_s: float = 0.1,
    leg_clearance_m: np.ndarray | None = None,
) -> np.ndarray:
    """The speed (m/s) of the leg into each waypoint (entry 0, the start, gets the first leg's).

    Parameters
    ----------
    points_m : (N, 2) float, metres
        The waypoints in flying order.
    clearance_m : (N,) float, metres
        Each waypoint's distance to the nearest obstacle.
    robot_radius_m, cruise_m_s, min_speed_m_s : float
    leg_clearance_m : (N-1,) float, metres, optional
        The least distance to an obstacle along each leg k → k+1: a waypoint's margin is also capped by its
        two legs' (the overshoot runs on beside the next leg).

    After the per-corner limits, a backward pass lets no leg be faster than the next one plus what can be
    braked over the next leg (:data:`BRAKE_M_S2`): a short leg before a slow corner is entered slowly.
    """
    p = np.asarray(points_m, dtype=float).reshape(-1, 2)
    c = np.asarray(clearance_m, dtype=float).reshape(-1)
    if len(c) != len(p):
        raise ValueError(f"clearance_m needs one value per waypoint: {len(c)} for {len(p)} points")
    if not (math.isfinite(cruise_m_s) and cruise_m_s > 0 and 0 < min_speed_m_s <= cruise_m_s):
        raise ValueError(f"need 0 < min_speed_m_s <= cruise_m_s, got {min_speed_m_s!r}, {cruise_m_s!r}")
    if not (math.isfinite(robot_radius_m) and robot_radius_m >= 0):
        raise ValueError(f"robot_radius_m must be >= 0, got {robot_radius_m!r}")
    if leg_clearance_m is not None:
        legs = np.asarray(leg_clearance_m, dtype=float).reshape(-1)
        if len(legs) != max(len(p) - 1, 0):
            raise ValueError(f"leg_clearance_m needs one value per leg: {len(legs)} for {len(p)} points")
        c = c.copy()
        c[1:] = np.minimum(c[1:], legs)  # the leg into the waypoint
        c[:-1] = np.minimum(c[:-1], legs)  # the leg out of it
    speeds = np.full(len(p), float(cruise_m_s))
    turns = _turns(p)
    for i in range(1, len(p)):
        s = turn_factor(turns[i])
        if s <= 1e-9:
            continue
        margin = c[i] - robot_radius_m
        speeds[i] = min(cruise_m_s, max(min_speed_m_s, margin / (OVERSHOOT_S * s)))
    lengths = np.hypot(*np.diff(p, axis=0).T) if len(p) > 1 else np.zeros(0)
    for i in range(len(p) - 2, 0, -1):  # leg i+1 (into waypoint i+1) is lengths[i] long
        speeds[i] = min(speeds[i], math.sqrt(speeds[i + 1] ** 2 + 2.0 * BRAKE_M_S2 * lengths[i]))
    if len(p) > 1:
        speeds[0] = speeds[1]
    return speeds
