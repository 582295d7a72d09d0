"""``analyze``: a recording written as ``record`` writes it (the same writer, without Zenoh) of a flight whose
numbers are known by construction (the test map, a plan around its block, a flight offset by a set cross-track
distance), read back with the ``mcap`` reader."""

from __future__ import annotations

import json
import time

import cv2
import numpy as np
import pytest

from companion.bridge.payloads import keys
from ground_tools.analyze import analyze, grid_from_map_payload, path_cells, read_recording
from ground_tools.metrics import navigation_metrics
from ground_tools.record import write_recording
from tests.ground_tools.zenoh_support import (
    PATH_PX,
    RES_M,
    flight_samples,
    flown_px,
    map_payload,
    pose_payload,
    px_to_m,
    start_tool,
    status_payload,
    test_map,
)

DT_S = 0.1


def record_samples(path, samples) -> None:
    t0 = time.time_ns()
    write_recording(path, [(t0 + i * 20_000_000, k, d) for i, (k, d) in enumerate(samples)])


@pytest.fixture(scope="module")
def offset_flight(tmp_path_factory):
    """120 flying poses along the plan, 2.6 cells (0.325 m) below it on the image: the horizontal leg passes
    0.11 m above the block, inside the 0.2335 m footprint."""
    path = tmp_path_factory.mktemp("an") / "offset.mcap"
    record_samples(path, flight_samples(n_air=120, offset_px=2.6, dt_s=DT_S))
    return path


def test_map_payload_round_trip() -> None:
    grid = grid_from_map_payload(json.loads(map_payload()))
    img = test_map()
    assert grid.shape == img.shape and grid.resolution_m == RES_M and grid.origin_m == (1.0, -2.0)
    assert np.array_equal(grid.free, img == 255) and np.array_equal(grid.unknown, img == 127)
    # the payload's path_m and path_px agree through the grid's own conversion
    assert np.allclose(grid.px_to_world(np.asarray(PATH_PX, float)), px_to_m(PATH_PX))


def test_analysis_of_a_known_flight(offset_flight) -> None:
    rec = read_recording(offset_flight)
    assert rec.vehicle_id == "sim1" and rec.n_poses == 126 and len(rec.flown_xy_m) == 120
    report, extras = analyze(rec)
    f = report["flight"]
    assert f["n_flying"] == 120 and f["flight_time_s"] == pytest.approx(119 * DT_S)
    expected_xy = np.asarray(px_to_m([tuple(p) for p in flown_px(120, 2.6)]))
    assert np.allclose(rec.flown_xy_m, expected_xy)
    assert f["distance_flown_m"] == pytest.approx(np.linalg.norm(np.diff(expected_xy, axis=0), axis=1).sum())
    # cross-track: 2.6 cells on the horizontal leg, 2.6 / sqrt(2) cells across the 45-degree first leg
    t = report["tracking"]
    assert t["max_m"] == pytest.approx(2.6 * RES_M, abs=1e-9) and 0.2 < t["rms_m"] < 2.6 * RES_M
    col = report["collisions"]
    assert col["planned"]["n_collisions"] == 0 and col["planned"]["n_near"] == 0
    assert col["flown"]["n_collision_events"] == 1 and col["flown"]["n_near"] > 0
    # the horizontal leg is 6 rows + 0.4 cells above the block's top edge: 0.11 m clearance there
    assert col["flown"]["min_clearance_m"] == pytest.approx((8 - 0.5 - (4 + 2.6)) * RES_M, abs=1e-9)
    # metrics: the planned path's vertices; hand-computed: 4 cells from each vertex to a wall, chord/arc
    planned = report["metrics"]["planned"]["paper"]
    assert planned["distance_to_closest_obstacle"] == pytest.approx(4.0)
    arc = np.hypot(8, 8) + 16 + np.hypot(7, 8)
    assert planned["tortuosity_chord_over_arc"] == pytest.approx(31 / arc)
    grid = extras["grid"]
    cells = path_cells(grid, grid.world_to_px(rec.flown_xy_m))
    for d in ("paper", "barn"):
        direct = navigation_metrics(grid, cells, d)
        assert report["metrics"]["flown"][d] == pytest.approx(direct)
    assert report["flight"]["daemon_mission_done"]["distance_m"] == 5.0
    assert report["events"] == {"takeoff": 1, "mission_done": 1}


def test_flying_rule_needs_armed_and_half_a_metre(tmp_path) -> None:
    k = keys("r1")
    samples = [(k.map, map_payload("r1")), (k.status, status_payload("r1", armed=False))]
    samples += [(k.pose, pose_payload("r1", (5.0, 12.0 - i), 3.0, i)) for i in range(3)]  # disarmed, high
    samples += [(k.status, status_payload("r1", armed=True))]
    samples += [(k.pose, pose_payload("r1", (5.0, 10.0), 0.5, 3))]  # armed, at 0.5 m: not flying
    samples += [
        (k.pose, pose_payload("r1", (6.0, 10.0), 0.51, 4)),
        (k.pose, pose_payload("r1", (7, 10), 2, 5)),
    ]
    path = tmp_path / "rule.mcap"
    record_samples(path, samples)
    rec = read_recording(path)
    assert rec.n_poses == 6 and len(rec.flown_xy_m) == 2 and list(rec.flown_t_s) == [4.0, 5.0]
    report, _ = analyze(rec)
    assert report["plan"] is None and report["tracking"] is None and "planned" not in report["metrics"]
    assert report["flight"]["distance_flown_m"] == pytest.approx(RES_M)


def test_cli_json_and_figure(offset_flight, tmp_path) -> None:
    png = tmp_path / "fig1.png"
    tool = start_tool("analyze", str(offset_flight), "--json", "--plot", str(png), "--robot-radius-m", "0.05")
    try:
        assert tool.wait(120) == 0, tool.lines
    finally:
        tool.stop()
    doc = json.loads(tool.stdout)
    assert doc["schema"] == "skelnav.ground.analysis" and doc["version"] == 1
    assert doc["collisions"]["flown"]["radius_m"] == 0.05 and doc["collisions"]["flown"]["n_collisions"] == 0
    assert doc["collisions"]["flown"]["n_near"] > 0  # 0.11 m clearance: within 0.05 + 0.1
    img = cv2.imread(str(png))[:, :, ::-1].astype(int)  # RGB
    red = (img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] < 60)
    blue = (img[..., 2] > 200) & (img[..., 0] < 60) & (img[..., 1] < 60)
    orange = (img[..., 0] > 200) & (img[..., 1] > 120) & (img[..., 1] < 230) & (img[..., 2] < 150)
    assert red.sum() > 200 and blue.sum() > 200 and orange.sum() > 50


def test_cli_text_report(offset_flight) -> None:
    tool = start_tool("analyze", str(offset_flight))
    try:
        assert tool.wait(120) == 0, tool.lines
    finally:
        tool.stop()
    out = tool.stdout
    assert "cross-track error: RMS" in out and "max 0.325 m over 120 samples" in out
    # the radius is half of configs/vehicle.toml's span_m (0.47 m)
    assert "collisions (flown, radius 0.235 m)" in out and "tortuosity_chord_over_arc" in out


def test_bad_recordings_give_one_line_and_exit_2(tmp_path, capsys) -> None:
    text = tmp_path / "notes.mcap"
    text.write_text("not an mcap\n")
    nomap = tmp_path / "nomap.mcap"
    record_samples(nomap, [(keys("a").pose, pose_payload("a", (5.0, 5.0), 2.0, 0.0))])
    two = tmp_path / "two.mcap"
    record_samples(two, flight_samples("a", n_air=5) + flight_samples("b", n_air=5))
    cases = [
        ([str(tmp_path / "missing.mcap")], "cannot read recording"),
        ([str(text)], "is not a readable MCAP recording"),
        ([str(nomap)], "holds no skelnav.map for vehicle 'a'"),
        ([str(two)], "holds vehicles a, b: pick one with --vehicle"),
        ([str(two), "--vehicle", "c"], "no vehicle 'c'"),
        ([str(two), "--robot-radius-m", "-1"], "--robot-radius must be a positive number"),
        ([str(two), "--plot", str(tmp_path / "nope" / "f.png")], "--plot folder does not exist"),
    ]
    from ground_tools.cli import main

    for args, needle in cases:  # the command line in this process (one subprocess run is below)
        assert main(["analyze", *args]) == 2, args
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and needle in err[0], err
    tool = start_tool("analyze", str(text))
    try:
        assert tool.wait(60) == 2
    finally:
        tool.stop()
    assert len(tool.lines) == 1 and "is not a readable MCAP recording" in tool.lines[0], tool.lines
    tool = start_tool("analyze", str(two), "--vehicle", "b", "--json")
    try:
        assert tool.wait(60) == 0, tool.lines
    finally:
        tool.stop()
    assert json.loads(tool.stdout)["vehicle_id"] == "b"
