"""The companion daemon's configuration (``configs/companion.toml``): one frozen dataclass per table.

Every key is validated and unknown keys are refused (:mod:`companion.config_toml`). Relative paths are
taken from the config file's folder. See ``configs/companion.toml`` for a commented example.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from companion.bridge.payloads import Goal, check_vehicle_id
from companion.config_toml import load_toml_dataclass
from companion.errors import InputError
from companion.mavlink.link import check_url
from companion.mavlink.mission_client import MissionProtocolTiming
from companion.mavlink.mission_items import END_ACTIONS
from companion.roadmap.cspace import DEFAULT_VEHICLE_CONFIG, vehicle_half_span_m
from companion.roadmap.planners import METHODS
from companion.skeleton.inference import DEFAULT_DEVICE, DEVICES

__all__ = [
    "CompanionConfig",
    "MapConfig",
    "PlannerConfig",
    "MissionConfig",
    "PlacementConfig",
    "MavlinkConfig",
    "ZenohConfig",
    "load_config",
    "DEFAULT_CONFIG",
]

DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "companion.toml"


def _pair(value: tuple[float, ...] | None, what: str) -> None:
    if value is not None and (len(value) != 2 or not all(math.isfinite(v) for v in value)):
        raise ValueError(f"{what} must be two finite numbers, got {value!r}")


@dataclass(frozen=True)
class MapConfig:
    """``[map]``: the occupancy map and an optional saved roadmap."""

    file: Path = Path("map.png")
    invert: bool = False  # image maps: dark = obstacle
    resolution_m: float | None = None  # image maps: metres per cell (default 0.125)
    roadmap_file: Path | None = None  # a saved roadmap (.npz): reused when it fits the map and method

    def __post_init__(self) -> None:
        if self.resolution_m is not None and not (math.isfinite(self.resolution_m) and self.resolution_m > 0):
            raise ValueError(f"resolution_m must be > 0, got {self.resolution_m!r}")


@dataclass(frozen=True)
class PlannerConfig:
    """``[planner]``: the method (``skelunet`` by default) and its options."""

    method: str = "skelunet"
    model: Path | None = None  # skelunet: another exported SkelUnet .onnx
    device: str = "auto"  # skelunet: where the network runs (auto: CUDA if onnxruntime has it, else the CPU)
    threads: int = 1  # skelunet: onnxruntime's CPU threads for the network
    k: int = 6
    repair: bool = True
    seed: int = 0
    # The disc every method plans for (metres). Unset: half the vehicle's span with propellers (``span_m``
    # of ``vehicle_file``'s [physical]) plus ``tracking_margin_m``; set, it is the whole radius.
    robot_radius_m: float | None = None
    tracking_margin_m: float = 0.05  # how far the flown track may stray from the plan
    vehicle_file: Path = DEFAULT_VEHICLE_CONFIG
    # Roadmap methods: minimise length x (1 + W / least clearance in cells); 0: the shortest path.
    clearance_weight: float = 0.0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.model is not None and self.method != "skelunet":
            raise ValueError(f"model is for method skelunet, not {self.method!r}")
        if self.k < 1:
            raise ValueError(f"k must be at least 1, got {self.k}")
        if self.device not in DEVICES:
            raise ValueError(f"device must be one of {', '.join(DEVICES)}, got {self.device!r}")
        if self.device != DEFAULT_DEVICE and self.method != "skelunet":
            raise ValueError(f"device is for method skelunet, not {self.method!r}")
        if isinstance(self.threads, bool) or not isinstance(self.threads, int) or self.threads < 1:
            raise ValueError(f"threads must be a whole number >= 1, got {self.threads!r}")
        if not (math.isfinite(self.clearance_weight) and self.clearance_weight >= 0.0):
            raise ValueError(f"clearance_weight must be finite and >= 0, got {self.clearance_weight!r}")
        for name in ("robot_radius_m", "tracking_margin_m"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and 0.0 <= v <= 100.0):
                raise ValueError(f"{name} must be in [0, 100] m, got {v!r}")

    def radius_m(self) -> float:
        """The robot radius to plan with (see the fields); InputError when the vehicle file has no size."""
        if self.robot_radius_m is not None:
            return self.robot_radius_m
        return vehicle_half_span_m(self.vehicle_file) + self.tracking_margin_m


@dataclass(frozen=True)
class MissionConfig:
    """``[mission]``: the goal (optional: goals can come at run time), altitude, speed, end action."""

    goal_px: tuple[float, float] | None = None  # X,Y image cell
    goal_m: tuple[float, float] | None = None  # map-frame metres
    goal_geo: tuple[float, float] | None = None  # lat, lon degrees
    alt_rel_m: float = 2.0  # flight altitude above home
    speed_m_s: float = 1.0  # cruise ground speed
    end: str = "land"  # land | rtl | none (hold at the goal)
    acceptance_radius_m: float = 0.0  # waypoints' param2; 0: the autopilot's default
    takeoff_timeout_s: float = 60.0  # wall-clock seconds to reach the flight altitude
    mission_timeout_s: float = 1800.0  # wall-clock seconds for the whole flight

    def __post_init__(self) -> None:
        for name in ("goal_px", "goal_m", "goal_geo"):
            _pair(getattr(self, name), name)
        if sum(v is not None for v in (self.goal_px, self.goal_m, self.goal_geo)) > 1:
            raise ValueError("give at most one of goal_px, goal_m, goal_geo")
        if not (math.isfinite(self.alt_rel_m) and 0.0 < self.alt_rel_m <= 1000.0):
            raise ValueError(f"alt_rel_m must be in (0, 1000], got {self.alt_rel_m!r}")
        if not (math.isfinite(self.speed_m_s) and 0.0 < self.speed_m_s <= 50.0):
            raise ValueError(f"speed_m_s must be in (0, 50], got {self.speed_m_s!r}")
        if self.end not in END_ACTIONS:
            raise ValueError(f"end must be one of {', '.join(END_ACTIONS)}, got {self.end!r}")
        if not (math.isfinite(self.acceptance_radius_m) and self.acceptance_radius_m >= 0.0):
            raise ValueError(f"acceptance_radius_m must be >= 0, got {self.acceptance_radius_m!r}")
        for name in ("takeoff_timeout_s", "mission_timeout_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be > 0, got {v!r}")

    @property
    def goal(self) -> Goal | None:
        if self.goal_px is None and self.goal_m is None and self.goal_geo is None:
            return None
        return Goal(px=self.goal_px, m=self.goal_m, geo=self.goal_geo)


@dataclass(frozen=True)
class PlacementConfig:
    """``[placement]``: where the map lies on the globe. Either ``home_px`` (the map cell where the vehicle
    stands at its home: home gives the geodetic point) or ``anchor_geo`` (the geodetic point of the map-frame
    point ``anchor_m``, default the map's bottom-left corner). ``heading_deg``: the compass bearing of the
    map's +y axis (0: x east, y north)."""

    home_px: tuple[float, float] | None = None
    anchor_geo: tuple[float, float] | None = None  # lat, lon degrees
    anchor_alt_msl_m: float = 0.0
    anchor_m: tuple[float, float] = (0.0, 0.0)
    heading_deg: float = 0.0

    def __post_init__(self) -> None:
        _pair(self.home_px, "home_px")
        _pair(self.anchor_geo, "anchor_geo")
        _pair(self.anchor_m, "anchor_m")
        if (self.home_px is None) == (self.anchor_geo is None):
            raise ValueError("give exactly one of home_px and anchor_geo")
        if self.anchor_geo is not None and not (
            abs(self.anchor_geo[0]) < 90.0 and abs(self.anchor_geo[1]) <= 180.0
        ):
            raise ValueError(f"anchor_geo out of range: {self.anchor_geo!r}")
        if not math.isfinite(self.heading_deg):
            raise ValueError(f"heading_deg must be finite, got {self.heading_deg!r}")


@dataclass(frozen=True)
class MavlinkConfig:
    """``[mavlink]``: the link to the autopilot."""

    url: str = "udpin:127.0.0.1:14550"
    baud: int = 57600  # serial devices only
    source_system: int = 255  # the companion's MAVLink ids (255: a ground station's, which the GCS failsafe
    source_component: int = 191  # of ArduPilot-style autopilots watches; 191: MAV_COMP_ID_ONBOARD_COMPUTER)
    signing_key_file: Path | None = None  # MAVLink 2 signing: 64 hex digits, or a passphrase
    connect_timeout_s: float = 30.0  # wall-clock wait for the first heartbeat
    home_timeout_s: float = 30.0  # ... and for the home position
    mission_timeout_s: float = MissionProtocolTiming.timeout_s  # mission protocol: wait per step
    mission_retries: int = MissionProtocolTiming.retries  # ... and tries again in a row
    telemetry_rate_hz: float = 10.0  # position and attitude streams asked of the vehicle

    def __post_init__(self) -> None:
        check_url(self.url)
        if self.baud < 1:
            raise ValueError(f"baud must be > 0, got {self.baud}")
        for name in ("source_system", "source_component"):
            v = getattr(self, name)
            if not 1 <= v <= 255:
                raise ValueError(f"{name} must be in 1..255, got {v}")
        for name in ("connect_timeout_s", "home_timeout_s", "mission_timeout_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
        MissionProtocolTiming(self.mission_timeout_s, self.mission_retries)  # its own range checks
        if not (math.isfinite(self.telemetry_rate_hz) and 0.1 <= self.telemetry_rate_hz <= 100.0):
            raise ValueError(f"telemetry_rate_hz must be in [0.1, 100], got {self.telemetry_rate_hz!r}")


@dataclass(frozen=True)
class ZenohConfig:
    """``[zenoh]``: the session that publishes telemetry. ``config_file`` (a Zenoh JSON5 file) replaces the
    rest; otherwise a ``peer`` or ``client`` session on exactly these endpoints, multicast scouting off."""

    mode: str = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: Path | None = None
    enabled: bool = True

    def __post_init__(self) -> None:
        if self.mode not in ("peer", "client", "router"):
            raise ValueError(f"zenoh mode must be peer, client or router, got {self.mode!r}")
        for ep in (*self.connect, *self.listen):
            if "/" not in ep:
                raise ValueError(f"a Zenoh endpoint looks like tcp/127.0.0.1:7447, got {ep!r}")
        if self.mode == "client" and not self.connect and self.config_file is None:
            raise ValueError("a Zenoh client needs at least one connect endpoint (a router)")


@dataclass(frozen=True)
class CompanionConfig:
    """The whole ``companion.toml``."""

    vehicle_id: str = "sim1"
    map: MapConfig = field(default_factory=MapConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    mission: MissionConfig = field(default_factory=MissionConfig)
    placement: PlacementConfig = field(default_factory=lambda: PlacementConfig(home_px=(0.0, 0.0)))
    mavlink: MavlinkConfig = field(default_factory=MavlinkConfig)
    zenoh: ZenohConfig = field(default_factory=ZenohConfig)

    def __post_init__(self) -> None:
        check_vehicle_id(self.vehicle_id)

    def with_goal(self, goal: Goal) -> CompanionConfig:
        m = replace(self.mission, goal_px=goal.px, goal_m=goal.m, goal_geo=goal.geo)
        return replace(self, mission=m)


def load_config(path: str | Path) -> CompanionConfig:
    """Read and validate a companion config; InputError naming the file and key otherwise."""
    cfg = load_toml_dataclass(CompanionConfig, path)
    files = {
        "map file": cfg.map.file,
        "model": cfg.planner.model,
        "vehicle file": cfg.planner.vehicle_file if cfg.planner.robot_radius_m is None else None,
        "signing key": cfg.mavlink.signing_key_file,
        "Zenoh config": cfg.zenoh.config_file,
    }
    for what, p in files.items():
        if p is not None and not p.is_file():
            raise InputError(f"{path}: {what} not found: {p}")
    cfg.planner.radius_m()  # the vehicle file states a size (else InputError naming it)
    return cfg
