"""Foxglove's well-known schemas (JSON encoding) from SkelNav's Zenoh payloads: pure conversion, no I/O.

:class:`FoxgloveConverter` folds payloads (in receive order) into messages for Foxglove's panels:

=====================================  ========================  =========================================
topic                                  schema                    from
=====================================  ========================  =========================================
``/skelnav/<v>/map_grid``              ``foxglove.Grid``         ``skelnav.map`` (the PNG, in the map frame)
``/skelnav/<v>/plan_scene``            ``foxglove.SceneUpdate``  ``skelnav.plan`` ``path_m``, a red line
``/skelnav/<v>/trajectory_scene``      ``foxglove.SceneUpdate``  ``skelnav.pose`` while flying, a blue line
``/skelnav/<v>/pose_in_map``           ``foxglove.PoseInFrame``  ``skelnav.pose`` (frame ``map``)
``/skelnav/<v>/location_fix``          ``foxglove.LocationFix``  ``skelnav.pose`` latitude/longitude
``/tf``                                ``foxglove.FrameTransform``  ``world`` → ``map`` (identity) and
                                                                    ``map`` → ``<v>/base_link`` (each pose)
=====================================  ========================  =========================================

Frames: ``world`` is the root and equals ``map`` (the ROS map frame: x right, y up, z up, metres, origin at
the map's bottom-left corner). ``<v>/base_link`` is the vehicle's body, x forward, y left, z up (FLU); its
height is ``alt_rel_m``. Timestamps are the receive times given to :meth:`FoxgloveConverter.convert`.

"Flying" (:func:`is_flying`) is: armed (from the latest ``skelnav.status``) and ``alt_rel_m`` above
:data:`AIRBORNE_ALT_M`; the analysis uses the same rule.
"""

from __future__ import annotations

import base64
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.bridge.payloads import MAP_SCHEMA, PLAN_SCHEMA, POSE_SCHEMA, STATUS_SCHEMA, PayloadError

__all__ = [
    "AIRBORNE_ALT_M",
    "SCHEMAS",
    "TF_TOPIC",
    "body_orientation_in_map",
    "FgMessage",
    "FoxgloveConverter",
    "is_flying",
    "map_image",
    "topics_for",
]

#: Height above home (m) above which an armed vehicle counts as flying (take-off and landing excluded).
AIRBORNE_ALT_M = 0.5
TF_TOPIC = "/tf"
#: The trajectory line is republished at most this often (receive time), with its points at least
#: ``_TRAJ_MIN_STEP_M`` apart and at most ``_TRAJ_MAX_POINTS`` of them (thinned evenly beyond that).
_TRAJ_PERIOD_NS = 1_000_000_000
_TRAJ_MIN_STEP_M = 0.05
_TRAJ_MAX_POINTS = 1000
_PLAN_RGBA = (0.9, 0.1, 0.1, 1.0)
_TRAJ_RGBA = (0.1, 0.3, 0.95, 1.0)
_LINE_THICKNESS_M = 0.06


def is_flying(armed: bool | None, alt_rel_m: float | None) -> bool:
    """Armed and higher than :data:`AIRBORNE_ALT_M` above home (None counts as not)."""
    return bool(armed) and alt_rel_m is not None and float(alt_rel_m) > AIRBORNE_ALT_M


def topics_for(vehicle_id: str) -> dict[str, str]:
    """The Foxglove topic of each derived stream of one vehicle (``grid``, ``plan``, ``trajectory``,
    ``pose``, ``fix``)."""
    p = f"/skelnav/{vehicle_id}"
    return {
        "grid": f"{p}/map_grid",
        "plan": f"{p}/plan_scene",
        "trajectory": f"{p}/trajectory_scene",
        "pose": f"{p}/pose_in_map",
        "fix": f"{p}/location_fix",
    }


# -- JSON schemas of the well-known types used here (the fields Foxglove reads) ---------------------------
def _obj(title: str, **props: Any) -> dict[str, Any]:
    return {"title": title, "type": "object", "properties": props}


#: The SceneEntity primitive lists this module leaves empty (sent as [] so every reader finds them).
_EMPTY_PRIMITIVES = ("arrows", "cubes", "spheres", "cylinders", "triangles", "texts", "models")
_NUM = {"type": "number"}
_INT = {"type": "integer"}
_STR = {"type": "string"}
_TIME = _obj("time", sec={"type": "integer", "minimum": 0}, nsec={"type": "integer", "minimum": 0})
_DURATION = _obj("duration", sec=_INT, nsec={"type": "integer", "minimum": 0})
_VEC3 = _obj("foxglove.Vector3", x=_NUM, y=_NUM, z=_NUM)
_POINT3 = _obj("foxglove.Point3", x=_NUM, y=_NUM, z=_NUM)
_QUAT = _obj("foxglove.Quaternion", x=_NUM, y=_NUM, z=_NUM, w=_NUM)
_POSE = _obj("foxglove.Pose", position=_VEC3, orientation=_QUAT)
_COLOR = _obj("foxglove.Color", r=_NUM, g=_NUM, b=_NUM, a=_NUM)
_LINE = _obj(
    "foxglove.LinePrimitive",
    type={"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
    pose=_POSE,
    thickness=_NUM,
    scale_invariant={"type": "boolean"},
    points={"type": "array", "items": _POINT3},
    color=_COLOR,
    colors={"type": "array", "items": _COLOR},
    indices={"type": "array", "items": {"type": "integer", "minimum": 0}},
)
_ENTITY = _obj(
    "foxglove.SceneEntity",
    timestamp=_TIME,
    frame_id=_STR,
    id=_STR,
    lifetime=_DURATION,
    frame_locked={"type": "boolean"},
    metadata={"type": "array", "items": _obj("foxglove.KeyValuePair", key=_STR, value=_STR)},
    lines={"type": "array", "items": _LINE},
    **{k: {"type": "array", "items": {"type": "object"}} for k in _EMPTY_PRIMITIVES},
)
SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.Grid": _obj(
        "foxglove.Grid",
        timestamp=_TIME,
        frame_id=_STR,
        pose=_POSE,
        column_count={"type": "integer", "minimum": 0},
        cell_size=_obj("foxglove.Vector2", x=_NUM, y=_NUM),
        row_stride={"type": "integer", "minimum": 0},
        cell_stride={"type": "integer", "minimum": 0},
        fields={
            "type": "array",
            "items": _obj(
                "foxglove.PackedElementField",
                name=_STR,
                offset={"type": "integer", "minimum": 0},
                type={"type": "integer", "description": "foxglove.NumericType: 1 UINT8"},
            ),
        },
        data={"type": "string", "contentEncoding": "base64"},
    ),
    "foxglove.SceneUpdate": _obj(
        "foxglove.SceneUpdate",
        deletions={
            "type": "array",
            "items": _obj("foxglove.SceneEntityDeletion", timestamp=_TIME, type=_INT, id=_STR),
        },
        entities={"type": "array", "items": _ENTITY},
    ),
    "foxglove.PoseInFrame": _obj("foxglove.PoseInFrame", timestamp=_TIME, frame_id=_STR, pose=_POSE),
    "foxglove.FrameTransform": _obj(
        "foxglove.FrameTransform",
        timestamp=_TIME,
        parent_frame_id=_STR,
        child_frame_id=_STR,
        translation=_VEC3,
        rotation=_QUAT,
    ),
    "foxglove.LocationFix": _obj(
        "foxglove.LocationFix",
        timestamp=_TIME,
        frame_id=_STR,
        latitude=_NUM,
        longitude=_NUM,
        altitude=_NUM,
        position_covariance={"type": "array", "items": _NUM, "minItems": 9, "maxItems": 9},
        position_covariance_type={"type": "integer", "description": "0 UNKNOWN"},
        color=_COLOR,
    ),
}


@dataclass(frozen=True)
class FgMessage:
    """One message for Foxglove: ``topic``, the well-known ``schema_name`` (a key of :data:`SCHEMAS`)
    and the JSON ``message``."""

    topic: str
    schema_name: str
    message: dict[str, Any]


# -- small pieces ----------------------------------------------------------------------------------------
def _time(t_ns: int) -> dict[str, int]:
    return {"sec": int(t_ns // 1_000_000_000), "nsec": int(t_ns % 1_000_000_000)}


def _quat_xyzw(rot: np.ndarray) -> dict[str, float]:
    """A rotation matrix (3, 3) → unit quaternion as Foxglove's {x, y, z, w}."""
    m = rot
    tr = float(m[0, 0] + m[1, 1] + m[2, 2])
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return {"x": float(x / n), "y": float(y / n), "z": float(z / n), "w": float(w / n)}


def _rot_from_wxyz(q: list[float]) -> np.ndarray:
    w, x, y, z = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _map_from_ned(heading_deg: float) -> np.ndarray:
    """(3, 3) rotation taking NED vectors to the map frame (x right, y up, z up) whose +y axis has compass
    bearing ``heading_deg``."""
    h = math.radians(heading_deg)
    return np.array([[-math.sin(h), math.cos(h), 0.0], [math.cos(h), math.sin(h), 0.0], [0.0, 0.0, -1.0]])


_FRD_TO_FLU = np.diag([1.0, -1.0, -1.0])


def body_orientation_in_map(pose: dict[str, Any], heading_deg: float) -> dict[str, float]:
    """The body (FLU) orientation in the map frame as {x, y, z, w}, from ``quat_wxyz`` (body FRD → NED)
    or, without it, from ``yaw_rad`` (clockwise from north)."""
    q = pose.get("quat_wxyz")
    if q is not None and len(q) == 4 and all(v is not None for v in q):
        r_ned_frd = _rot_from_wxyz(q)
    else:
        yaw = float(pose.get("yaw_rad") or 0.0)
        c, s = math.cos(yaw), math.sin(yaw)
        r_ned_frd = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return _quat_xyzw(_map_from_ned(heading_deg) @ r_ned_frd @ _FRD_TO_FLU)


def map_image(payload: dict[str, Any]) -> np.ndarray:
    """The ``skelnav.map`` PNG as a uint8 (H, W) array, row 0 at the top (255 free, 0 occupied, 127
    unknown); PayloadError when it is missing, not a PNG, or not ``width_px`` × ``height_px``."""
    import cv2

    b64 = payload.get("image_png_b64")
    if not isinstance(b64, str) or not b64:
        raise PayloadError("skelnav.map has no image_png_b64")
    try:
        raw = np.frombuffer(base64.b64decode(b64, validate=True), dtype=np.uint8)
    except ValueError as exc:
        raise PayloadError(f"skelnav.map image_png_b64 is not base64: {exc}") from None
    img = cv2.imdecode(raw, cv2.IMREAD_GRAYSCALE) if raw.size else None
    if img is None:
        raise PayloadError("skelnav.map image_png_b64 is not a PNG image")
    want = (payload.get("height_px"), payload.get("width_px"))
    if want != (None, None) and tuple(img.shape) != want:
        raise PayloadError(
            f"skelnav.map image is {img.shape[1]}x{img.shape[0]}, payload says {want[1]}x{want[0]}"
        )
    return np.asarray(img, dtype=np.uint8)


def _grid(payload: dict[str, Any], t_ns: int) -> dict[str, Any]:
    img = map_image(payload)
    h, w = img.shape
    # RGBA per cell (free white, occupied dark, unknown grey) so the 3D panel colours it with no settings,
    # plus the raw value; Grid rows run from the origin (the bottom row of the image) upwards.
    value = np.flipud(img)
    grey = np.where(value >= 192, 235, np.where(value < 64, 40, 150)).astype(np.uint8)
    cells = np.stack([grey, grey, grey, np.full_like(grey, 255), value], axis=-1)
    res = float(payload["resolution_m"])
    ox, oy = (float(v) for v in payload.get("origin_m") or (0.0, 0.0))
    return {
        "timestamp": _time(t_ns),
        "frame_id": "map",
        "pose": {"position": {"x": ox, "y": oy, "z": 0.0}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
        "column_count": int(w),
        "cell_size": {"x": res, "y": res},
        "row_stride": int(w) * 5,
        "cell_stride": 5,
        "fields": [
            {"name": name, "offset": i, "type": 1}
            for i, name in enumerate(("red", "green", "blue", "alpha", "value"))
        ],
        "data": base64.b64encode(np.ascontiguousarray(cells).tobytes()).decode("ascii"),
    }


def _line_scene(
    entity_id: str, pts: list[tuple[float, float, float]], rgba: tuple, t_ns: int
) -> dict[str, Any]:
    r, g, b, a = rgba
    line = {
        "type": 0,
        "pose": {"position": {"x": 0, "y": 0, "z": 0}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
        "thickness": _LINE_THICKNESS_M,
        "scale_invariant": False,
        "points": [{"x": round(x, 3), "y": round(y, 3), "z": round(z, 3)} for x, y, z in pts],
        "color": {"r": r, "g": g, "b": b, "a": a},
        "colors": [],
        "indices": [],
    }
    entity: dict[str, Any] = {
        "timestamp": _time(t_ns),
        "frame_id": "map",
        "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [],
        "lines": [line],
    }
    entity.update({k: [] for k in _EMPTY_PRIMITIVES})
    return {"deletions": [], "entities": [entity]}


def _transform(
    parent: str, child: str, xyz: tuple[float, float, float], q: dict, t_ns: int
) -> dict[str, Any]:
    return {
        "timestamp": _time(t_ns),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": {"x": xyz[0], "y": xyz[1], "z": xyz[2]},
        "rotation": q,
    }


_IDENTITY_Q = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


@dataclass
class _Vehicle:
    heading_deg: float = 0.0
    armed: bool | None = None
    traj: list[tuple[float, float, float]] = field(default_factory=list)
    traj_dirty: bool = False
    traj_sent_ns: int | None = None


class FoxgloveConverter:
    """Folds decoded payloads, in receive order, into :class:`FgMessage` lists (see the module docstring).

    Payloads of other schemas give nothing. The converter keeps per vehicle the map's heading, the armed
    flag and the flown trajectory.
    """

    def __init__(self) -> None:
        self._vehicles: dict[str, _Vehicle] = {}
        self._root_sent = False

    def _vehicle(self, vehicle_id: str) -> _Vehicle:
        return self._vehicles.setdefault(vehicle_id, _Vehicle())

    def convert(self, payload: dict[str, Any], t_ns: int) -> list[FgMessage]:
        """Messages for one payload received at ``t_ns`` (UNIX ns); PayloadError on a malformed map."""
        vid = str(payload.get("vehicle_id"))
        schema = payload.get("schema")
        v = self._vehicle(vid)
        topics = topics_for(vid)
        out: list[FgMessage] = []
        if not self._root_sent:
            out.append(self._root(t_ns))
            self._root_sent = True
        if schema == MAP_SCHEMA:
            anchor = payload.get("anchor") or {}
            v.heading_deg = float(anchor.get("heading_deg") or 0.0)
            out.append(FgMessage(topics["grid"], "foxglove.Grid", _grid(payload, t_ns)))
            out.append(self._root(t_ns))
        elif schema == PLAN_SCHEMA:
            z = float(payload.get("alt_rel_m") or 0.0)
            pts = [(float(x), float(y), z) for x, y in payload.get("path_m") or []]
            out.append(
                FgMessage(
                    topics["plan"], "foxglove.SceneUpdate", _line_scene(f"{vid}/plan", pts, _PLAN_RGBA, t_ns)
                )
            )
        elif schema == STATUS_SCHEMA:
            v.armed = payload.get("armed")
        elif schema == POSE_SCHEMA:
            out.extend(self._pose(vid, v, payload, t_ns))
        return out

    def _root(self, t_ns: int) -> FgMessage:
        return FgMessage(
            TF_TOPIC,
            "foxglove.FrameTransform",
            _transform("world", "map", (0.0, 0.0, 0.0), _IDENTITY_Q, t_ns),
        )

    def _pose(self, vid: str, v: _Vehicle, p: dict[str, Any], t_ns: int) -> list[FgMessage]:
        topics = topics_for(vid)
        out: list[FgMessage] = []
        alt = p.get("alt_rel_m")
        z = float(alt) if alt is not None else 0.0
        xy = p.get("pos_map_m")
        if xy is not None and None not in xy:
            x, y = float(xy[0]), float(xy[1])
            q = body_orientation_in_map(p, v.heading_deg)
            pose = {"position": {"x": x, "y": y, "z": z}, "orientation": q}
            out.append(
                FgMessage(
                    topics["pose"],
                    "foxglove.PoseInFrame",
                    {"timestamp": _time(t_ns), "frame_id": "map", "pose": pose},
                )
            )
            out.append(
                FgMessage(
                    TF_TOPIC,
                    "foxglove.FrameTransform",
                    _transform("map", f"{vid}/base_link", (x, y, z), q, t_ns),
                )
            )
            if is_flying(v.armed, alt):
                last = v.traj[-1] if v.traj else None
                if last is None or math.hypot(x - last[0], y - last[1], z - last[2]) >= _TRAJ_MIN_STEP_M:
                    v.traj.append((x, y, z))
                    v.traj_dirty = True
                    if len(v.traj) > _TRAJ_MAX_POINTS:
                        v.traj = v.traj[::2]
            if v.traj_dirty and (v.traj_sent_ns is None or t_ns - v.traj_sent_ns >= _TRAJ_PERIOD_NS):
                out.append(self._trajectory(vid, v, t_ns))
        lat, lon = p.get("lat_deg"), p.get("lon_deg")
        if lat is not None and lon is not None:
            fix = {
                "timestamp": _time(t_ns),
                "frame_id": f"{vid}/base_link",
                "latitude": float(lat),
                "longitude": float(lon),
                "altitude": float(p.get("alt_msl_m") or 0.0),
                "position_covariance": [0.0] * 9,
                "position_covariance_type": 0,
            }
            out.append(FgMessage(topics["fix"], "foxglove.LocationFix", fix))
        return out

    def _trajectory(self, vid: str, v: _Vehicle, t_ns: int) -> FgMessage:
        v.traj_dirty = False
        v.traj_sent_ns = t_ns
        scene = _line_scene(f"{vid}/trajectory", v.traj, _TRAJ_RGBA, t_ns)
        return FgMessage(topics_for(vid)["trajectory"], "foxglove.SceneUpdate", scene)

    def finish(self, t_ns: int) -> list[FgMessage]:
        """The trajectories not yet republished since their last points (call once at the end)."""
        return [self._trajectory(vid, v, t_ns) for vid, v in self._vehicles.items() if v.traj_dirty]
