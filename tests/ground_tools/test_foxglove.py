"""The Foxglove conversion: every JSON message builds foxglove-sdk's own typed message field by field (so no
field name is misspelt), the grid's row order, the frames and the body orientation, the trajectory rule."""

from __future__ import annotations

import base64
import json
import math

import numpy as np
import pytest

from companion.bridge.payloads import PayloadError, decode
from ground_tools.foxglove import (
    AIRBORNE_ALT_M,
    SCHEMAS,
    FoxgloveConverter,
    body_orientation_in_map,
    map_image,
    topics_for,
)
from tests.ground_tools.zenoh_support import (
    flight_samples,
    map_payload,
    pose_payload,
    status_payload,
    test_map,
)

fm = pytest.importorskip("foxglove.messages")

_NESTED = {
    "timestamp": "Timestamp",
    "lifetime": "Duration",
    "pose": "Pose",
    "position": "Vector3",
    "orientation": "Quaternion",
    "rotation": "Quaternion",
    "translation": "Vector3",
    "cell_size": "Vector2",
    "color": "Color",
    "colors": ["Color"],
    "points": ["Point3"],
    "fields": ["PackedElementField"],
    "entities": ["SceneEntity"],
    "deletions": ["SceneEntityDeletion"],
    "lines": ["LinePrimitive"],
    "metadata": ["KeyValuePair"],
}
_ENUMS = {
    ("LinePrimitive", "type"): "LinePrimitiveLineType",
    ("PackedElementField", "type"): "PackedElementFieldNumericType",
    ("LocationFix", "position_covariance_type"): "LocationFixPositionCovarianceType",
}


def _enum(name: str, value: int):
    enum = getattr(fm, name)
    (member,) = [
        getattr(enum, a)
        for a in dir(enum)
        if not a.startswith("_") and a not in ("name", "value")
        if getattr(enum, a).value == value
    ]
    return member


def build(cls_name: str, obj: dict):
    """foxglove-sdk's typed message from our JSON; TypeError on any field the SDK's schema lacks."""
    kwargs = {}
    for k, v in obj.items():
        if (cls_name, k) in _ENUMS:
            kwargs[k] = _enum(_ENUMS[(cls_name, k)], v)
        elif k == "data":
            kwargs[k] = base64.b64decode(v)
        elif k in ("sec", "nsec") or k not in _NESTED:
            kwargs[k] = v
        elif isinstance(_NESTED[k], list):
            kwargs[k] = [build(_NESTED[k][0], x) for x in v]
        else:
            kwargs[k] = build(_NESTED[k], v)
    if cls_name in ("Timestamp", "Duration"):
        return getattr(fm, cls_name)(obj["sec"], obj["nsec"])
    return getattr(fm, cls_name)(**kwargs)


def convert_flight(**kw) -> list:
    conv = FoxgloveConverter()
    out = []
    for i, (_key, data) in enumerate(flight_samples(**kw)):
        out += conv.convert(decode(data), 1_700_000_000_000_000_000 + i * 300_000_000)
    return out + conv.finish(1_800_000_000_000_000_000)


def test_every_message_is_a_valid_foxglove_message() -> None:
    msgs = convert_flight(n_air=30)
    assert {m.schema_name for m in msgs} == set(SCHEMAS)
    for m in msgs:
        typed = build(m.schema_name.removeprefix("foxglove."), m.message)
        assert len(typed.encode()) > 0
        assert SCHEMAS[m.schema_name]["title"] == m.schema_name
        # every top-level field we send is declared in the JSON schema we record with it
        assert set(m.message) <= set(SCHEMAS[m.schema_name]["properties"]), m.schema_name
    json.dumps([m.message for m in msgs], allow_nan=False)


def test_grid_rows_start_at_the_origin_and_colour_the_cells() -> None:
    (grid,) = [
        m.message
        for m in FoxgloveConverter().convert(decode(map_payload()), 5)
        if m.topic.endswith("map_grid")
    ]
    assert grid["frame_id"] == "map" and grid["pose"]["position"] == {"x": 1.0, "y": -2.0, "z": 0.0}
    assert grid["column_count"] == 40 and grid["cell_size"] == {"x": 0.125, "y": 0.125}
    cells = np.frombuffer(base64.b64decode(grid["data"]), np.uint8).reshape(24, 40, 5)
    img = test_map()
    assert np.array_equal(cells[:, :, 4], img[::-1])  # first grid row = the image's bottom row
    assert cells[0, 0, 0] == 40 and cells[5, 5, 0] == 235 and cells[-2, 37, 0] == 150  # wall, free, unknown
    assert [f["name"] for f in grid["fields"]] == ["red", "green", "blue", "alpha", "value"]


def test_map_image_refuses_a_broken_png() -> None:
    good = decode(map_payload())
    for bad, needle in [
        ({**good, "image_png_b64": None}, "no image_png_b64"),
        ({**good, "image_png_b64": "@@@"}, "not base64"),
        ({**good, "image_png_b64": base64.b64encode(b"hello").decode()}, "not a PNG"),
        ({**good, "width_px": 41}, "payload says 41x24"),
    ]:
        with pytest.raises(PayloadError, match=needle):
            map_image(bad)


def test_body_orientation_in_the_map_frame() -> None:
    east = {"quat_wxyz": [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)]}  # yaw 90 deg: nose east
    q = body_orientation_in_map(east, 0.0)  # map x = east: the body's FLU axes are the map's
    assert [q[k] for k in "xyzw"] == pytest.approx([0, 0, 0, 1], abs=1e-12)
    north = body_orientation_in_map(
        {"quat_wxyz": [1, 0, 0, 0]}, 0.0
    )  # nose north = map +y: yaw +90 about z up
    assert [north[k] for k in "xyzw"] == pytest.approx([0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)])
    assert body_orientation_in_map({"yaw_rad": 0.0, "quat_wxyz": None}, 0.0) == pytest.approx(north)
    # a map whose +y points east (heading 90): a nose-east vehicle looks along the map's +y
    rotated = body_orientation_in_map(east, 90.0)
    assert [rotated[k] for k in "xyzw"] == pytest.approx([0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)])


def test_frames_and_the_trajectory_only_while_flying() -> None:
    conv = FoxgloveConverter()
    t = 10**18
    out = conv.convert(decode(map_payload("v")), t)
    assert [(m.topic, m.message["parent_frame_id"]) for m in out if m.topic == "/tf"][0] == ("/tf", "world")
    conv.convert(decode(status_payload("v", armed=True)), t)
    low = conv.convert(decode(pose_payload("v", (5.0, 5.0), AIRBORNE_ALT_M, 0.0)), t + 1)
    assert not [m for m in low if m.topic == topics_for("v")["trajectory"]]
    tf = [m.message for m in low if m.topic == "/tf"]
    assert tf[0]["child_frame_id"] == "v/base_link" and tf[0]["translation"]["z"] == AIRBORNE_ALT_M
    high = conv.convert(decode(pose_payload("v", (6.0, 5.0), 2.0, 0.1)), t + 2)
    (traj,) = [m.message for m in high if m.topic == topics_for("v")["trajectory"]]
    assert [p["z"] for p in traj["entities"][0]["lines"][0]["points"]] == [2.0]
    again = conv.convert(decode(pose_payload("v", (7.0, 5.0), 2.0, 0.2)), t + 3)  # < 1 s later: not resent
    assert not [m for m in again if m.topic == topics_for("v")["trajectory"]]
    (final,) = conv.finish(t + 4)
    assert len(final.message["entities"][0]["lines"][0]["points"]) == 2
    conv.convert(decode(status_payload("v", armed=False)), t + 5)
    disarmed = conv.convert(decode(pose_payload("v", (9.0, 5.0), 2.0, 0.3)), t + 2 * 10**9)
    assert not [m for m in disarmed if m.topic == topics_for("v")["trajectory"]] and conv.finish(t) == []
