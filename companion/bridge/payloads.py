"""The Zenoh key expressions and JSON payloads the companion publishes: one home for the wire format.

Every key starts with ``skelnav/<vehicle_id>/``. Every payload is a JSON object with ``schema`` (a name
below), ``version`` (an int, bumped on any incompatible change) and ``vehicle_id``. Units are in the names:
``_m`` metres, ``_deg`` degrees, ``_rad`` radians, ``_s`` seconds, ``_m_s`` metres per second, ``_px``
image cells (X = column, Y = row, row 0 at the top).

Frames:

* map frame: the ROS map frame of the occupancy grid, metres, x right (east when the map is anchored with
  heading 0), y up (north), origin at the bottom-left corner of the bottom-left cell;
* NED: north-east-down metres from the vehicle's home;
* geodetic: WGS-84 latitude/longitude degrees, altitude in metres above home (``alt_rel_m``) or above mean
  sea level (``alt_msl_m``).

Keys (``<v>`` is the vehicle id):

=================================  ======================  ==================================================
key                                schema                  content
=================================  ======================  ==================================================
``skelnav/<v>/telemetry/pose``     ``skelnav.pose``        position (map, NED, geodetic), velocity, attitude
``skelnav/<v>/telemetry/status``   ``skelnav.status``      armed, mode, battery, mission progress, link health
``skelnav/<v>/plan``               ``skelnav.plan``        the path (cells, metres, geodetic) and waypoints
``skelnav/<v>/map``                ``skelnav.map``         the map's metadata, anchor and PNG image
``skelnav/<v>/events``             ``skelnav.event``       goal accepted/refused, upload done, faults, ...
``skelnav/<v>/goal``               ``skelnav.goal``        input: a new goal for the daemon
=================================  ======================  ==================================================

``map`` and ``plan`` are also answered by a queryable, so a ground tool that joins late gets the current ones
with a Zenoh ``get``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

__all__ = [
    "VERSION",
    "EVENT_KINDS",
    "POSE_SCHEMA",
    "STATUS_SCHEMA",
    "PLAN_SCHEMA",
    "MAP_SCHEMA",
    "EVENT_SCHEMA",
    "GOAL_SCHEMA",
    "Keys",
    "keys",
    "ALL_VEHICLES",
    "vehicle_id_of",
    "encode",
    "decode",
    "PayloadError",
    "goal_payload",
    "parse_goal",
    "Goal",
    "check_vehicle_id",
]

VERSION = 1
POSE_SCHEMA = "skelnav.pose"
STATUS_SCHEMA = "skelnav.status"
PLAN_SCHEMA = "skelnav.plan"
MAP_SCHEMA = "skelnav.map"
EVENT_SCHEMA = "skelnav.event"
GOAL_SCHEMA = "skelnav.goal"

#: What ``skelnav/<v>/events`` says. ``goal_*`` carry ``goal``; ``upload_done`` ``items``; ``mission_done``
#: ``flight_time_s`` and ``distance_m``; ``fault`` and ``goal_refused`` a ``message``.
EVENT_KINDS = (
    "started",
    "connected",
    "link_lost",
    "link_restored",
    "goal_accepted",
    "goal_refused",
    "upload_done",
    "upload_failed",
    "mission_resumed",
    "takeoff",
    "waypoint_reached",
    "mission_done",
    "fault",
    "stopped",
)

#: A key expression that matches every vehicle's every key.
ALL_VEHICLES = "skelnav/**"


class PayloadError(ValueError):
    """A payload that is not valid JSON of the expected schema and version; the message says why."""


def check_vehicle_id(vehicle_id: str) -> str:
    """A vehicle id is one non-empty Zenoh key chunk: no ``/ * $ ? #`` and no spaces."""
    if not isinstance(vehicle_id, str) or not vehicle_id or any(c in vehicle_id for c in "/*$?# "):
        raise ValueError(f"a vehicle id must be non-empty without / * $ ? # or spaces, got {vehicle_id!r}")
    return vehicle_id


@dataclass(frozen=True)
class Keys:
    """The key expressions of one vehicle."""

    vehicle_id: str

    def __post_init__(self) -> None:
        check_vehicle_id(self.vehicle_id)

    @property
    def prefix(self) -> str:
        return f"skelnav/{self.vehicle_id}"

    @property
    def pose(self) -> str:
        return f"{self.prefix}/telemetry/pose"

    @property
    def status(self) -> str:
        return f"{self.prefix}/telemetry/status"

    @property
    def plan(self) -> str:
        return f"{self.prefix}/plan"

    @property
    def map(self) -> str:
        return f"{self.prefix}/map"

    @property
    def events(self) -> str:
        return f"{self.prefix}/events"

    @property
    def goal(self) -> str:
        return f"{self.prefix}/goal"

    @property
    def all(self) -> str:
        return f"{self.prefix}/**"


def keys(vehicle_id: str) -> Keys:
    return Keys(vehicle_id)


def vehicle_id_of(key: str) -> str | None:
    """``skelnav/<v>/...`` → ``<v>``; None for a key outside ``skelnav/``."""
    parts = str(key).split("/")
    return parts[1] if len(parts) >= 3 and parts[0] == "skelnav" and parts[1] else None


def _clean(value: Any) -> Any:
    """JSON has no NaN or infinity: they become null (a missing reading)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def encode(schema: str, vehicle_id: str, body: dict[str, Any]) -> bytes:
    """A payload: ``{"schema", "version", "vehicle_id", **body}`` as compact UTF-8 JSON."""
    head = {"schema": schema, "version": VERSION, "vehicle_id": vehicle_id}
    return json.dumps(_clean({**head, **body}), separators=(",", ":"), allow_nan=False).encode()


def decode(data: bytes | bytearray | memoryview | str, schema: str | None = None) -> dict[str, Any]:
    """Parse a payload and check its ``schema`` (when given) and ``version``; PayloadError otherwise."""
    try:
        text = data if isinstance(data, str) else bytes(data).decode("utf-8")
        obj = json.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PayloadError(f"not JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise PayloadError(f"a payload must be a JSON object, got {type(obj).__name__}")
    if schema is not None and obj.get("schema") != schema:
        raise PayloadError(f"expected schema {schema!r}, got {obj.get('schema')!r}")
    if obj.get("version") != VERSION:
        raise PayloadError(f"unsupported version {obj.get('version')!r} (this reader knows {VERSION})")
    return obj


# -- goals (the one payload the companion reads) -----------------------------------------------------------
@dataclass(frozen=True)
class Goal:
    """A goal in exactly one of three forms: image cell ``px`` (X, Y), map metres ``m`` (x, y), or
    geodetic ``geo`` (lat_deg, lon_deg)."""

    px: tuple[float, float] | None = None
    m: tuple[float, float] | None = None
    geo: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        given = [v for v in (self.px, self.m, self.geo) if v is not None]
        if len(given) != 1:
            raise ValueError("a goal needs exactly one of goal_px, goal_m, goal_geo")
        pair = given[0]
        if len(pair) != 2 or not all(isinstance(v, int | float) and math.isfinite(v) for v in pair):
            raise ValueError(f"a goal must be two finite numbers, got {pair!r}")
        if self.geo is not None and not (abs(self.geo[0]) <= 90.0 and abs(self.geo[1]) <= 180.0):
            raise ValueError(f"goal latitude/longitude out of range: {self.geo!r}")

    def describe(self) -> str:
        if self.px is not None:
            return f"X,Y = {self.px[0]:g},{self.px[1]:g}"
        if self.m is not None:
            return f"{self.m[0]:g},{self.m[1]:g} m"
        assert self.geo is not None
        return f"lat,lon = {self.geo[0]:.7f},{self.geo[1]:.7f}"

    def as_dict(self) -> dict[str, list[float]]:
        for name, v in (("goal_px", self.px), ("goal_m", self.m), ("goal_geo", self.geo)):
            if v is not None:
                return {name: [float(v[0]), float(v[1])]}
        raise AssertionError("unreachable: __post_init__ checked one form is set")


def goal_payload(vehicle_id: str, goal: Goal) -> bytes:
    """What a ground tool puts on ``skelnav/<v>/goal``."""
    return encode(GOAL_SCHEMA, vehicle_id, goal.as_dict())


def parse_goal(data: bytes | str) -> Goal:
    """A goal payload → :class:`Goal`; PayloadError naming what is wrong."""
    obj = decode(data, GOAL_SCHEMA)
    forms = {k: obj[k] for k in ("goal_px", "goal_m", "goal_geo") if k in obj}
    if len(forms) != 1:
        raise PayloadError(f"a goal needs exactly one of goal_px, goal_m, goal_geo, got {sorted(forms)}")
    ((name, value),) = forms.items()
    if not isinstance(value, list) or len(value) != 2:
        raise PayloadError(f"{name} must be a list of two numbers, got {value!r}")
    try:
        return Goal(**{name[5:]: (value[0], value[1])})
    except ValueError as exc:
        raise PayloadError(str(exc)) from None
