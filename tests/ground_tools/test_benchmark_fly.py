"""``benchmark --fly`` on two maps: vehicle_sim subprocesses and the companion's link over real loopback UDP
MAVLink, two workers; the flown trajectories checked against the plan and re-judged from the saved fixes."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from companion.maps.io import load_map
from ground_tools.benchmark import BenchmarkConfig, run_benchmark
from ground_tools.collision import FootprintOptions, footprint_collisions
from ground_tools.foxglove import AIRBORNE_ALT_M
from ground_tools.tracking import tracking_error


def _read(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_two_maps_flown_through_vehicle_sim(tmp_path: Path) -> None:
    out = tmp_path / "o"
    cfg = BenchmarkConfig(out=out, count=2, workers=2, fly=True, speedup=60.0, coverage_maps=0,
                          progress=False)  # fmt: skip
    result = run_benchmark(cfg)
    rows = _read(out / "queries.csv")
    assert len(rows) == 2 * 4 and all(r["success"] == "1" for r in rows)
    flights = np.load(out / "flights.npz")
    paths = np.load(out / "paths.npz")
    for i, r in enumerate(rows):
        assert r["flown"] == "1", r["fly_reason"]
        grid = load_map(out / "maps" / r["map"])
        traj = flights[f"r{i}"]
        up = traj[traj[:, 3] > AIRBORNE_ALT_M]
        start_m = grid.px_to_world(np.array([[int(r["start_x"]), int(r["start_y"])]], float))[0]
        goal_m = grid.px_to_world(np.array([[int(r["goal_x"]), int(r["goal_y"])]], float))[0]
        assert np.hypot(*(traj[0, 1:3] - start_m)) < 0.05  # placed on the globe where the vehicle stood
        assert float(r["goal_error_m"]) == pytest.approx(np.hypot(*(up[-1, 1:3] - goal_m)))
        assert float(r["goal_error_m"]) < 0.3  # landed on the goal
        assert up[:, 3].max() < cfg.fly_alt_m + 0.5  # flew at the mission's altitude
        chord_m = float(np.hypot(*(goal_m - start_m)))
        t_s = float(r["flight_time_s"])
        assert float(r["airborne_time_s"]) == pytest.approx(up[-1, 0] - up[0, 0])
        assert 0 < t_s < float(r["airborne_time_s"])  # the mission starts after the take-off
        assert t_s >= chord_m / (cfg.fly_speed_m_s * 1.2)  # it cannot have flown faster than cruise
        # The judged numbers, recomputed from the saved fixes and the saved plan.
        col = footprint_collisions(grid, up[:, 1:3], FootprintOptions())
        assert int(r["collisions"]) == col.n_collisions and int(r["near_collisions"]) == col.n_near
        assert int(r["collision_events"]) == col.n_collision_events
        plan_m = grid.px_to_world(paths[f"r{i}"][:, ::-1].astype(float))
        tr = tracking_error(plan_m, up[:, 1:3])
        assert float(r["tracking_rms_m"]) == pytest.approx(tr.rms_m, rel=1e-9)
        assert (
            int(r["planned_collisions"])
            == footprint_collisions(grid, plan_m, FootprintOptions()).n_collisions
        )
        assert 0 <= int(r["endpoint_collisions"]) <= int(r["collisions"])
        # Cross-track error is measured against the planned path; the mission flies its simplified waypoints,
        # whose legs may cut a path's wiggles by up to the path's own clearance: MAPRM's retracted medial-axis
        # samples zigzag (seen 0.73 m RMS on one of these maps, every run); skeleton and grid paths do not.
        assert float(r["tracking_rms_m"]) < (1.5 if r["method"] == "maprm" else 0.6), r["method"]
        assert float(r["speedup"]) > 3.0, r["speedup"]  # asked for 60x; a loaded machine slips (seen 5x-100x)
        assert int(r["n_waypoints"]) >= 2 and float(r["fly_wall_s"]) > 0
    summary = {(s["method"], s["group"], s["metric"]): s for s in _read(out / "summary.csv")}
    for m in cfg.methods:
        assert float(summary[(m, "flight", "flown_ok")]["mean"]) == 1.0
        mean_t = np.mean([float(r["flight_time_s"]) for r in rows if r["method"] == m])
        assert math.isclose(float(summary[(m, "flight", "flight_time_s")]["mean"]), mean_t, rel_tol=1e-12)
    assert result["flying_wall_s"] > 0
    assert sorted(p.name for p in (out / "fly_logs").iterdir()) == ["vehicle_sim_0.log", "vehicle_sim_1.log"]


def test_flown_at_the_vehicle_radius(tmp_path: Path) -> None:
    """``--robot-radius-m vehicle --sample-radius-m vehicle``: the plan keeps the disc's clearance, the
    mission is flown with the radius (tracking-aware leg speeds), and the solved count is in the summary."""
    out = tmp_path / "o"
    cfg = BenchmarkConfig(out=out, count=2, workers=1, fly=True, coverage_maps=0, methods=("skelunet",),
                          robot_radius_m=0.285, sample_radius_m=0.285, progress=False)  # fmt: skip
    run_benchmark(cfg)
    rows = _read(out / "queries.csv")
    assert len(rows) == 2
    for r in rows:
        assert r["success"] == "1" and r["flown"] == "1", r["fly_reason"]
        assert float(r["path_clearance_m"]) >= 0.285 - 1e-9
        assert int(r["planned_collisions"]) == 0
        assert float(r["goal_error_m"]) < 0.3
    assert "| solved | 2/2 |" in (out / "summary.md").read_text()
