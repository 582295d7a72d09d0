"""Vehicle parameters: frozen dataclasses loaded once from ``configs/vehicle.toml``.

The vehicle (dynamics), its controller and its autopilot read the same :class:`VehicleParams` object.
Changing a value over MAVLink builds a new, validated object with :func:`with_param`; nothing mutates.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from vehicle_sim.errors import ConfigError, ParamError

__all__ = [
    "PhysicalParams",
    "ControllerGains",
    "ControllerLimits",
    "AutopilotParams",
    "BatteryParams",
    "TelemetryRates",
    "VehicleParams",
    "load_vehicle_params",
    "default_config_path",
    "PARAM_TABLE",
    "param_names",
    "param_value",
    "with_param",
]


def _check(cls_name: str, name: str, value: float, *, lo: float, hi: float, lo_open: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{cls_name}.{name} must be a finite number, got {value!r}")
    if (value <= lo if lo_open else value < lo) or value > hi:
        bracket = "(" if lo_open else "["
        raise ConfigError(f"{cls_name}.{name} must be in {bracket}{lo}, {hi}], got {value!r}")


def _check_int(cls_name: str, name: str, value: int, *, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(f"{cls_name}.{name} must be an integer in [{lo}, {hi}], got {value!r}")


@dataclass(frozen=True)
class PhysicalParams:
    """Rigid body and motors (the paper's mass and inertias, FCND's motor model)."""

    mass_kg: float
    arm_length_m: float
    ixx_kg_m2: float
    iyy_kg_m2: float
    izz_kg_m2: float
    kappa_m: float
    """Ratio of a rotor's drag torque (N·m) to its thrust (N)."""
    min_motor_thrust_n: float
    max_motor_thrust_n: float
    motor_tau_up_s: float
    motor_tau_down_s: float
    gravity_m_s2: float
    physics_dt_s: float
    control_dt_s: float
    """Controller period; a whole multiple of the physics step."""
    span_m: float
    """Tip-to-tip span with propellers (m): 2 × arm + one propeller diameter; at least 2 × ``arm_length_m``.
    Not used by the physics: other programs read it (the planner's robot radius is half of it)."""

    def __post_init__(self) -> None:
        n = type(self).__name__
        _check(n, "mass_kg", self.mass_kg, lo=0.0, hi=100.0, lo_open=True)
        _check(n, "arm_length_m", self.arm_length_m, lo=0.0, hi=5.0, lo_open=True)
        for f in ("ixx_kg_m2", "iyy_kg_m2", "izz_kg_m2"):
            _check(n, f, getattr(self, f), lo=0.0, hi=10.0, lo_open=True)
        _check(n, "kappa_m", self.kappa_m, lo=0.0, hi=1.0, lo_open=True)
        _check(n, "min_motor_thrust_n", self.min_motor_thrust_n, lo=0.0, hi=100.0)
        _check(
            n,
            "max_motor_thrust_n",
            self.max_motor_thrust_n,
            lo=self.min_motor_thrust_n,
            hi=1000.0,
            lo_open=True,
        )
        _check(n, "motor_tau_up_s", self.motor_tau_up_s, lo=0.0, hi=1.0, lo_open=True)
        _check(n, "motor_tau_down_s", self.motor_tau_down_s, lo=0.0, hi=1.0, lo_open=True)
        _check(n, "gravity_m_s2", self.gravity_m_s2, lo=0.0, hi=30.0, lo_open=True)
        _check(n, "physics_dt_s", self.physics_dt_s, lo=0.0, hi=0.01, lo_open=True)
        _check(n, "control_dt_s", self.control_dt_s, lo=self.physics_dt_s, hi=0.05)
        _check(n, "span_m", self.span_m, lo=2.0 * self.arm_length_m, hi=20.0)
        ratio = self.control_dt_s / self.physics_dt_s
        if abs(ratio - round(ratio)) > 1e-9:
            raise ConfigError(
                f"{n}.control_dt_s must be a multiple of physics_dt_s, got {self.control_dt_s!r}"
            )
        if 4.0 * self.max_motor_thrust_n <= self.mass_kg * self.gravity_m_s2:
            raise ConfigError(
                f"{n}: four motors of {self.max_motor_thrust_n} N cannot lift {self.mass_kg} kg"
            )

    @property
    def physics_steps_per_control(self) -> int:
        return round(self.control_dt_s / self.physics_dt_s)


@dataclass(frozen=True)
class ControllerGains:
    """The paper's cascade gains (1/s except kp_vel_z, kp_bank, kp_p/q/r which are also 1/s; ki in 1/s²)."""

    kp_pos_xy: float
    kp_pos_z: float
    ki_pos_z: float
    kp_vel_xy: float
    kp_vel_z: float
    kp_bank: float
    kp_yaw: float
    kp_p: float
    kp_q: float
    kp_r: float

    def __post_init__(self) -> None:
        for f in fields(self):
            _check(type(self).__name__, f.name, getattr(self, f.name), lo=0.0, hi=1000.0)


@dataclass(frozen=True)
class ControllerLimits:
    """FCND's limits plus the integrator bound used for anti-windup."""

    max_ascent_rate_m_s: float
    max_descent_rate_m_s: float
    max_speed_xy_m_s: float
    max_horiz_accel_m_s2: float
    max_tilt_rad: float
    max_integral_z_m_s: float
    """Bound on the integrated altitude error (m·s); with ki_pos_z it caps the integral's acceleration."""

    def __post_init__(self) -> None:
        n = type(self).__name__
        _check(n, "max_ascent_rate_m_s", self.max_ascent_rate_m_s, lo=0.0, hi=50.0, lo_open=True)
        _check(n, "max_descent_rate_m_s", self.max_descent_rate_m_s, lo=0.0, hi=50.0, lo_open=True)
        _check(n, "max_speed_xy_m_s", self.max_speed_xy_m_s, lo=0.0, hi=100.0, lo_open=True)
        _check(n, "max_horiz_accel_m_s2", self.max_horiz_accel_m_s2, lo=0.0, hi=100.0, lo_open=True)
        _check(n, "max_tilt_rad", self.max_tilt_rad, lo=0.0, hi=1.4, lo_open=True)
        _check(n, "max_integral_z_m_s", self.max_integral_z_m_s, lo=0.0, hi=100.0)


@dataclass(frozen=True)
class AutopilotParams:
    """Navigation speeds, radii, mission-end action, failsafe and arming timings."""

    takeoff_speed_m_s: float
    land_speed_m_s: float
    wp_speed_m_s: float
    wp_accel_m_s2: float
    wp_radius_m: float
    """Acceptance radius for a waypoint whose own radius (param2) is 0."""
    rtl_alt_m: float
    mission_end_action: int
    """0: hold at the last item; 1: land there."""
    gcs_timeout_s: float
    """Wall-clock seconds of ground-link silence before the failsafe holds; 0 disables it."""
    failsafe_hold_s: float
    """Simulated seconds the failsafe holds before it returns to launch."""
    disarm_delay_s: float
    """Simulated seconds armed on the ground without a take-off before auto-disarm; 0 disables it."""
    mission_capacity: int
    mission_timeout_s: float
    """Mission upload: wall-clock seconds without the requested item before it is requested again (MAVLink
    recommends 1.5 s)."""
    mission_max_retries: int
    """Mission upload: re-requests of one item before the upload is abandoned."""

    def __post_init__(self) -> None:
        n = type(self).__name__
        _check(n, "takeoff_speed_m_s", self.takeoff_speed_m_s, lo=0.0, hi=10.0, lo_open=True)
        _check(n, "land_speed_m_s", self.land_speed_m_s, lo=0.0, hi=5.0, lo_open=True)
        _check(n, "wp_speed_m_s", self.wp_speed_m_s, lo=0.0, hi=50.0, lo_open=True)
        _check(n, "wp_accel_m_s2", self.wp_accel_m_s2, lo=0.0, hi=20.0, lo_open=True)
        _check(n, "wp_radius_m", self.wp_radius_m, lo=0.0, hi=100.0, lo_open=True)
        _check(n, "rtl_alt_m", self.rtl_alt_m, lo=0.0, hi=500.0, lo_open=True)
        if self.mission_end_action not in (0, 1):
            raise ConfigError(
                f"{n}.mission_end_action must be 0 (hold) or 1 (land), got {self.mission_end_action!r}"
            )
        _check(n, "gcs_timeout_s", self.gcs_timeout_s, lo=0.0, hi=3600.0)
        _check(n, "failsafe_hold_s", self.failsafe_hold_s, lo=0.0, hi=3600.0)
        _check(n, "disarm_delay_s", self.disarm_delay_s, lo=0.0, hi=3600.0)
        _check_int(n, "mission_capacity", self.mission_capacity, lo=1, hi=65535)
        _check(n, "mission_timeout_s", self.mission_timeout_s, lo=0.0, hi=60.0, lo_open=True)
        _check_int(n, "mission_max_retries", self.mission_max_retries, lo=0, hi=100)


@dataclass(frozen=True)
class BatteryParams:
    """A plain battery: current grows with total thrust, voltage falls linearly with charge used."""

    capacity_mah: float
    voltage_full_v: float
    voltage_empty_v: float
    idle_current_a: float
    current_per_thrust_a_n: float

    def __post_init__(self) -> None:
        n = type(self).__name__
        _check(n, "capacity_mah", self.capacity_mah, lo=0.0, hi=1e6, lo_open=True)
        _check(n, "voltage_full_v", self.voltage_full_v, lo=0.0, hi=100.0, lo_open=True)
        _check(n, "voltage_empty_v", self.voltage_empty_v, lo=0.0, hi=self.voltage_full_v)
        _check(n, "idle_current_a", self.idle_current_a, lo=0.0, hi=500.0)
        _check(n, "current_per_thrust_a_n", self.current_per_thrust_a_n, lo=0.0, hi=100.0)


@dataclass(frozen=True)
class TelemetryRates:
    """Default stream rates in simulated hertz (a client changes them per link with SET_MESSAGE_INTERVAL)."""

    heartbeat_hz: float
    sys_status_hz: float
    gps_raw_int_hz: float
    global_position_int_hz: float
    local_position_ned_hz: float
    attitude_hz: float
    vfr_hud_hz: float
    extended_sys_state_hz: float
    home_position_hz: float
    battery_status_hz: float
    mission_current_hz: float

    def __post_init__(self) -> None:
        for f in fields(self):
            _check(type(self).__name__, f.name, getattr(self, f.name), lo=0.0, hi=1000.0)


@dataclass(frozen=True)
class VehicleParams:
    physical: PhysicalParams
    gains: ControllerGains
    limits: ControllerLimits
    autopilot: AutopilotParams
    battery: BatteryParams
    telemetry: TelemetryRates


_SECTIONS: dict[str, type] = {
    "physical": PhysicalParams,
    "gains": ControllerGains,
    "limits": ControllerLimits,
    "autopilot": AutopilotParams,
    "battery": BatteryParams,
    "telemetry": TelemetryRates,
}


def default_config_path() -> Path:
    """``configs/vehicle.toml`` at the repository root."""
    return Path(__file__).resolve().parent.parent / "configs" / "vehicle.toml"


def _build_section(name: str, cls: type, table: Any) -> Any:
    if not isinstance(table, dict):
        raise ConfigError(f"[{name}] must be a table, got {type(table).__name__}")
    wanted = {f.name for f in fields(cls)}
    missing = sorted(wanted - table.keys())
    extra = sorted(table.keys() - wanted)
    if missing:
        raise ConfigError(f"[{name}] is missing {', '.join(missing)}")
    if extra:
        raise ConfigError(f"[{name}] has unknown keys {', '.join(extra)}")
    return cls(**table)


def load_vehicle_params(path: Path | str | None = None) -> VehicleParams:
    """Read and validate a vehicle TOML file (default :func:`default_config_path`).

    Raises :class:`ConfigError` naming the file and the bad key or value.
    """
    p = default_config_path() if path is None else Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"cannot read vehicle config {str(p)!r}: {exc.strerror}") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"vehicle config {str(p)!r} is not valid TOML: {exc}") from exc
    missing = sorted(_SECTIONS.keys() - data.keys())
    extra = sorted(data.keys() - _SECTIONS.keys())
    if missing or extra:
        raise ConfigError(f"vehicle config {str(p)!r}: missing sections {missing}, unknown sections {extra}")
    try:
        built = {name: _build_section(name, cls, data[name]) for name, cls in _SECTIONS.items()}
    except TypeError as exc:
        raise ConfigError(f"vehicle config {str(p)!r}: {exc}") from exc
    except ConfigError as exc:
        raise ConfigError(f"vehicle config {str(p)!r}: {exc}") from exc
    return VehicleParams(**built)


# MAVLink parameter name (≤ 16 characters) → (section, field). All are sent as MAV_PARAM_TYPE_REAL32.
PARAM_TABLE: dict[str, tuple[str, str]] = {
    "KP_POS_XY": ("gains", "kp_pos_xy"),
    "KP_POS_Z": ("gains", "kp_pos_z"),
    "KI_POS_Z": ("gains", "ki_pos_z"),
    "KP_VEL_XY": ("gains", "kp_vel_xy"),
    "KP_VEL_Z": ("gains", "kp_vel_z"),
    "KP_BANK": ("gains", "kp_bank"),
    "KP_YAW": ("gains", "kp_yaw"),
    "KP_P": ("gains", "kp_p"),
    "KP_Q": ("gains", "kp_q"),
    "KP_R": ("gains", "kp_r"),
    "LIM_ASC_RATE": ("limits", "max_ascent_rate_m_s"),
    "LIM_DESC_RATE": ("limits", "max_descent_rate_m_s"),
    "LIM_SPEED_XY": ("limits", "max_speed_xy_m_s"),
    "LIM_ACCEL_XY": ("limits", "max_horiz_accel_m_s2"),
    "LIM_TILT": ("limits", "max_tilt_rad"),
    "LIM_INTEG_Z": ("limits", "max_integral_z_m_s"),
    "WPNAV_SPEED": ("autopilot", "wp_speed_m_s"),
    "WPNAV_ACCEL": ("autopilot", "wp_accel_m_s2"),
    "WPNAV_RADIUS": ("autopilot", "wp_radius_m"),
    "WPNAV_SPEED_UP": ("autopilot", "takeoff_speed_m_s"),
    "LAND_SPEED": ("autopilot", "land_speed_m_s"),
    "RTL_ALT": ("autopilot", "rtl_alt_m"),
    "MIS_END_ACT": ("autopilot", "mission_end_action"),
    "FS_GCS_TIMEOUT": ("autopilot", "gcs_timeout_s"),
    "FS_HOLD_TIME": ("autopilot", "failsafe_hold_s"),
    "DISARM_DELAY": ("autopilot", "disarm_delay_s"),
}


def param_names() -> list[str]:
    """The parameter names in index order (PARAM_VALUE.param_index)."""
    return list(PARAM_TABLE)


def param_value(params: VehicleParams, name: str) -> float:
    """The current value of parameter ``name`` as a float; :class:`ParamError` for an unknown name."""
    if name not in PARAM_TABLE:
        raise ParamError(f"unknown parameter {name!r}")
    section, field = PARAM_TABLE[name]
    return float(getattr(getattr(params, section), field))


def with_param(params: VehicleParams, name: str, value: float) -> VehicleParams:
    """A copy of ``params`` with parameter ``name`` set to ``value``, validated like a config file.

    Integer fields take only whole values. Raises :class:`ParamError` and leaves ``params`` untouched.
    """
    if name not in PARAM_TABLE:
        raise ParamError(f"unknown parameter {name!r}")
    section, field = PARAM_TABLE[name]
    old_section = getattr(params, section)
    v: float | int = float(value)
    if not math.isfinite(v):
        raise ParamError(f"{name} must be finite, got {value!r}")
    if isinstance(getattr(old_section, field), int):
        if v != round(v):
            raise ParamError(f"{name} takes whole numbers, got {value!r}")
        v = int(round(v))
    try:
        new_section = dataclasses.replace(old_section, **{field: v})
    except ConfigError as exc:
        raise ParamError(f"{name}: {exc}") from exc
    return dataclasses.replace(params, **{section: new_section})
