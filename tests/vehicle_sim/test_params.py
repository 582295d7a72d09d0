"""Vehicle parameters: the shipped TOML, strict loading, validation, and PARAM_SET-style updates."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from vehicle_sim.errors import ConfigError, ParamError
from vehicle_sim.params import (
    PARAM_TABLE,
    default_config_path,
    load_vehicle_params,
    param_names,
    param_value,
    with_param,
)


def test_shipped_config_has_the_papers_numbers() -> None:
    p = load_vehicle_params()
    assert (p.physical.mass_kg, p.physical.arm_length_m) == (0.5, 0.17)
    assert p.physical.span_m == 0.47  # 2 × 0.17 m arms + a 5-inch (0.127 m) propeller, rounded
    assert (p.physical.ixx_kg_m2, p.physical.iyy_kg_m2, p.physical.izz_kg_m2) == (0.0023, 0.0023, 0.0046)
    g = p.gains
    assert (g.kp_pos_xy, g.kp_pos_z, g.ki_pos_z, g.kp_vel_xy, g.kp_vel_z) == (1.0, 2.5, 2.0, 1.5, 7.0)
    assert (g.kp_bank, g.kp_yaw, g.kp_p, g.kp_q, g.kp_r) == (13.5, 2.5, 55.0, 55.0, 10.0)
    lim = p.limits
    assert (lim.max_ascent_rate_m_s, lim.max_descent_rate_m_s, lim.max_speed_xy_m_s) == (5.0, 2.0, 5.0)
    assert (lim.max_horiz_accel_m_s2, lim.max_tilt_rad) == (12.0, 0.7)
    assert (p.physical.kappa_m, p.physical.min_motor_thrust_n, p.physical.max_motor_thrust_n) == (
        0.016,
        0.1,
        4.5,
    )
    assert (p.physical.motor_tau_up_s, p.physical.motor_tau_down_s, p.physical.physics_dt_s) == (
        0.01,
        0.02,
        0.001,
    )


def _write_variant(tmp_path: Path, old: str, new: str) -> Path:
    text = default_config_path().read_text()
    assert old in text
    f = tmp_path / "vehicle.toml"
    f.write_text(text.replace(old, new, 1))
    return f


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        ("mass_kg = 0.5", "mass_kg = -0.5", "mass_kg"),
        ("kp_bank = 13.5", "kp_bank = nan", "kp_bank"),
        ("kp_yaw = 2.5", "kp_yaw = 2.5\nkp_roll = 1.0", "unknown keys kp_roll"),
        ("max_tilt_rad = 0.7\n", "", "missing max_tilt_rad"),
        ("control_dt_s = 0.002", "control_dt_s = 0.0025", "multiple of physics_dt_s"),
        ("max_motor_thrust_n = 4.5", "max_motor_thrust_n = 1.0", "cannot lift"),
        ("mission_end_action = 0", "mission_end_action = 2", "mission_end_action"),
        ("mission_capacity = 700", "mission_capacity = 7.5", "mission_capacity"),
        ("span_m = 0.47", "span_m = 0.3", "span_m"),  # shorter than its two arms
        ("span_m = 0.47 ", "", "missing span_m"),
        ("mission_timeout_s = 1.5", "mission_timeout_s = 0", "mission_timeout_s"),
        ("mission_max_retries = 5", "mission_max_retries = 2.5", "mission_max_retries"),
    ],
)
def test_bad_values_are_refused_with_their_name(tmp_path: Path, old: str, new: str, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        load_vehicle_params(_write_variant(tmp_path, old, new))


def test_unreadable_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_vehicle_params(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[physical\nmass_kg = ")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_vehicle_params(bad)


def test_with_param_validates_and_leaves_the_original_alone() -> None:
    p = load_vehicle_params()
    q = with_param(p, "KP_BANK", 10.0)
    assert q.gains.kp_bank == 10.0 and p.gains.kp_bank == 13.5
    assert param_value(q, "KP_BANK") == 10.0
    for name, value in [("KP_BANK", -1.0), ("LIM_TILT", 3.0), ("KP_P", math.nan), ("MIS_END_ACT", 0.5)]:
        with pytest.raises(ParamError):
            with_param(p, name, value)
    with pytest.raises(ParamError, match="unknown parameter"):
        with_param(p, "NO_SUCH", 1.0)
    assert with_param(p, "MIS_END_ACT", 1.0).autopilot.mission_end_action == 1


def test_param_names_fit_mavlink() -> None:
    names = param_names()
    assert len(names) == len(set(names)) == len(PARAM_TABLE)
    assert all(len(n) <= 16 and n.isascii() for n in names)
