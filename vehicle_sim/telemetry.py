"""The vehicle as the telemetry streams see it: one :class:`~vehicle_sim.mavlink_codec.Snapshot` per tick."""

from __future__ import annotations

from vehicle_sim.autopilot import Mode
from vehicle_sim.dynamics import euler_from_rot
from vehicle_sim.geo import ned_to_geodetic
from vehicle_sim.mavlink_codec import Snapshot
from vehicle_sim.vehicle import Vehicle

__all__ = ["take_snapshot"]


def take_snapshot(v: Vehicle, *, comm_errors: int, unsigned_rejected: int, badsig_rejected: int) -> Snapshot:
    """Position (WGS-84 via pymap3d), attitude, modes, battery and mission progress of ``v`` now."""
    ap = v.autopilot
    b = v.body
    lat, lon, alt = ned_to_geodetic(b.pos_ned_m, v.home)
    roll, pitch, yaw = euler_from_rot(b.rot_body_to_ned)
    bat = v.battery()
    mission = ap.mission
    phys = v.params.physical
    return Snapshot(
        time_boot_ms=int(v.t_s * 1000.0),
        lat_deg=lat,
        lon_deg=lon,
        alt_amsl_m=alt,
        pos_ned_m=b.pos_ned_m,
        vel_ned_m_s=b.vel_ned_m_s,
        roll_rad=roll,
        pitch_rad=pitch,
        yaw_rad=yaw,
        rates_rad_s=b.omega_body_rad_s,
        throttle_pct=int(round(100.0 * sum(b.motor_thrust_n) / (4.0 * phys.max_motor_thrust_n))),
        armed=ap.armed,
        custom_mode=int(ap.mode),
        guided_like=ap.mode in (Mode.GUIDED, Mode.AUTO, Mode.RTL),
        failsafe=ap.failsafe_active,
        landed_state=int(ap.landed_state),
        voltage_v=bat.voltage_v,
        current_a=bat.current_a,
        consumed_mah=bat.consumed_mah,
        remaining_pct=bat.remaining_pct,
        home_lat_deg=v.home.lat_deg,
        home_lon_deg=v.home.lon_deg,
        home_alt_m=v.home.alt_m,
        mission_seq=ap.runner.current_seq if not mission.empty else 0,
        mission_total=mission.flown_count if not mission.empty else 0,
        mission_state=int(ap.runner.state),
        mission_mode=1 if ap.mode == Mode.AUTO else 2,
        armable=True,  # no simulated sensor can fail its pre-arm check
        comm_errors=comm_errors,
        unsigned_rejected=unsigned_rejected,
        badsig_rejected=badsig_rejected,
    )
