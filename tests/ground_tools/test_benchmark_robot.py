"""``benchmark`` with the robot's size: the radius reaches every planner and the flown mission, refusals count
as failures, grid A* on the same configuration space is the reference, the clearance-weight sweep, the
Pareto plot and the dominance check; bad values are one line and exit 2. A handful of real dungeon maps."""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.daemon.config import PlannerConfig
from companion.daemon.planning import plan_mission
from companion.daemon.tracking import OVERSHOOT_S
from companion.maps.dungeon import generate_dungeons
from companion.maps.grid import OccupancyGrid
from companion.maps.io import load_map
from companion.mavlink.geodesy import MapAnchor
from companion.roadmap.cspace import cspace_grid, square_clearance_px
from companion.roadmap.simplify import clearance_field_px
from ground_tools import benchmark
from ground_tools.benchmark import BenchmarkConfig, run_benchmark
from ground_tools.benchmark_fly import _FixedPlanner, flight_clearance, mission_shape
from ground_tools.benchmark_robot import parse_robot_radius
from ground_tools.cli import main
from ground_tools.report import PAPER_BEST, dominance

R_VEHICLE_M = 0.285


def _read(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def maps_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("maps")
    for i, m in enumerate(generate_dungeons(5, seed=31)[0]):
        cv2.imwrite(str(d / f"m{i}.png"), m * 255)
    return d


@pytest.fixture(scope="module")
def vehicle_run(maps_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rv")
    cfg = BenchmarkConfig(maps_dir=maps_dir, out=out, queries_per_map=4, seed=3, coverage_maps=0,
                          methods=("skelunet", "astar"), robot_radius_m=parse_robot_radius("vehicle", "-r"),
                          sweep_clearance_weights=(0.0, 5.0), progress=False)  # fmt: skip
    run_benchmark(cfg)
    return out


def test_vehicle_is_the_daemons_default_radius() -> None:
    assert parse_robot_radius("vehicle", "--robot-radius-m") == pytest.approx(PlannerConfig().radius_m())
    assert PlannerConfig().radius_m() == pytest.approx(R_VEHICLE_M)
    assert parse_robot_radius("0.2", "--robot-radius-m") == 0.2


def test_the_radius_reaches_every_planner(maps_dir: Path, tmp_path: Path) -> None:
    cfg = BenchmarkConfig(maps_dir=maps_dir, out=tmp_path, robot_radius_m=0.3, clearance_weight=2.0,
                          smooth_clearance_px=1.0, sweep_clearance_weights=(0.5,),
                          progress=False)  # fmt: skip
    benchmark._init_worker(cfg)
    assert set(benchmark._PLANNERS) == {"skelunet", "zhang-suen", "astar", "maprm", "skelunet-w0.5"}
    for label, planner in benchmark._PLANNERS.items():
        opts = planner.options  # type: ignore[attr-defined]
        assert opts.robot_radius_m == 0.3 and opts.smooth_clearance_px == 1.0
        assert opts.clearance_weight == (0.5 if label == "skelunet-w0.5" else 2.0)


def test_the_radius_reaches_the_flown_mission(maps_dir: Path) -> None:
    shape = mission_shape(2.0, 1.0, R_VEHICLE_M)
    assert shape.robot_radius_m == R_VEHICLE_M and shape.tracking_speeds and shape.end == "land"
    grid = load_map(maps_dir / "m0.png")
    fits = cspace_grid(grid, R_VEHICLE_M).free
    daemon = np.where(fits, clearance_field_px(grid.free), 0.0)  # what the daemon simplifies on
    assert np.array_equal(flight_clearance(grid, R_VEHICLE_M), daemon)
    rows, cols = np.indices(grid.shape)
    h, w = grid.shape
    edge = np.minimum.reduce([rows + 1, cols + 1, h - rows, w - cols]).astype(float)  # to the off-map cells
    expected = np.where(grid.free, np.minimum(clearance_field_px(grid.free), edge), 0.0)
    clear = flight_clearance(grid, R_VEHICLE_M, edges=True)  # what the leg speeds read
    assert (clear[~fits] == 0).all() and np.array_equal(clear[fits], expected[fits])
    assert np.array_equal(flight_clearance(grid, 0.0, edges=True), expected)
    assert grid.free[[0, -1]].any() or grid.free[:, [0, -1]].any()  # this map's free space meets an edge
    assert (clear < daemon).any()


def test_leg_speeds_see_the_map_edge() -> None:
    """A goal 4 cell centres (0.375 m to the edge's square) from the edge of an open map: the mission's leg
    speeds count the map's edge as an obstacle (plan_mission builds that field itself, for the daemon too) and
    leave the disc its 0.0875 m margin instead of flying the leg at cruise."""
    grid = OccupancyGrid.from_obstacles(np.zeros((40, 40), dtype=np.uint8))
    start_rc, goal_rc = (20, 20), (20, 36)
    anchor = MapAnchor.at_home(47.0, 8.0, 400.0, (2.5, 2.5))
    shape = mission_shape(2.0, 1.0, R_VEHICLE_M)
    path = np.array([start_rc, goal_rc], dtype=float)
    home = (47.0, 8.0, 400.0)
    plan = plan_mission(_FixedPlanner(path), grid, anchor, start_rc, goal_rc, shape=shape, home_geo=home,
                        clearance=flight_clearance(grid, R_VEHICLE_M))  # fmt: skip
    assert plan.leg_speeds_m_s is not None
    assert plan.leg_speeds_m_s[-1] == pytest.approx((3.5 * 0.125 - R_VEHICLE_M) / OVERSHOOT_S)


def test_refused_queries_count_as_failures_and_astar_is_the_reference(vehicle_run: Path) -> None:
    rows = _read(vehicle_run / "queries.csv")
    assert {r["method"] for r in rows} == {"skelunet", "astar", "skelunet-w0", "skelunet-w5"}
    refused = [r for r in rows if r["success"] == "0"]
    assert refused, "uniform queries on the map as drawn put some ends within the radius of a wall"
    for r in refused:
        assert "0.285 m robot" in r["reason"] and r["length_m"] == "" and r["paper_dispersion"] == ""
        assert r["reachable"] == "1"  # a point could have flown it: refused for the radius
    for r in rows:
        if r["cspace_ends"] == "0":
            assert r["success"] == "0" and r["cspace_reachable"] == "0"
        if r["method"] == "astar":  # A* on the same configuration space solves exactly what the disc can fly
            assert r["success"] == r["cspace_reachable"]
    by = {(r["map"], r["query"], r["method"]): r["success"] for r in rows}
    for (m, q, method), ok in by.items():
        assert ok == by[(m, q, "astar")], (m, q, method)  # repaired roadmaps: the same success as A*
    summary = {(s["method"], s["group"], s["metric"]): s for s in _read(vehicle_run / "summary.csv")}
    for method in ("skelunet", "astar"):
        n_ok = sum(r["success"] == "1" for r in rows if r["method"] == method)
        s = summary[(method, "planning", "success")]
        assert int(s["n"]) == 20 and float(s["mean"]) == pytest.approx(n_ok / 20)
    md = (vehicle_run / "summary.md").read_text()
    assert f"| success | {n_ok}/20 |" in md and "Robot radius 0.285 m" in md
    assert (vehicle_run / "pareto.png").stat().st_size > 10_000


def test_every_solved_path_keeps_the_radius(vehicle_run: Path, maps_dir: Path) -> None:
    for r in _read(vehicle_run / "queries.csv"):
        if r["success"] == "1":
            grid = load_map(maps_dir / r["map"])
            assert float(r["path_clearance_m"]) >= R_VEHICLE_M - 1e-9, r
            start_clear_px = square_clearance_px(grid.occupied)[int(r["start_y"]), int(r["start_x"])]
            assert start_clear_px * grid.resolution_m >= R_VEHICLE_M - 1e-9


def test_sampling_in_the_configuration_space_refuses_nothing(maps_dir: Path, tmp_path: Path) -> None:
    cfg = BenchmarkConfig(maps_dir=maps_dir, out=tmp_path, queries_per_map=4, seed=3, coverage_maps=0,
                          methods=("skelunet", "astar"), robot_radius_m=R_VEHICLE_M,
                          sample_radius_m=R_VEHICLE_M, progress=False)  # fmt: skip
    rows = run_benchmark(cfg)["rows"]
    assert len(rows) == 40 and all(r["success"] == 1 and r["cspace_reachable"] == 1 for r in rows)


def test_dominance_against_the_papers_best_columns() -> None:
    def summary(paper: tuple[float, ...], barn: tuple[float, ...]) -> list[dict[str, object]]:
        keys = list(PAPER_BEST)
        rows: list[dict[str, object]] = [
            {"method": "x", "group": "paper", "metric": k, "mean": v}
            for k, v in zip(keys, paper, strict=True)
        ]
        bkeys = [*keys[:4], "tortuosity_chord_over_arc"]
        return rows + [{"method": "x", "group": "barn", "metric": k, "mean": v}
                       for k, v in zip(bkeys, barn, strict=True)]  # fmt: skip

    best = (8.78, 18.60, 0.25, 23.63, 0.78)
    assert all(dominance(summary(best, best), "x").values())  # the bounds themselves count as reached
    d = dominance(summary((9.0, 19.0, 0.26, 24.0, 0.8), (9.0, 19.0, 0.2, 24.0, 0.77)), "x")
    assert [k for k, v in d.items() if not v] == ["paper/dispersion", "barn/tortuosity_chord_over_arc"]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--robot-radius-m", "-0.1"], "--robot-radius-m takes metres >= 0 or 'vehicle'"),
        (["--robot-radius-m", "wide"], "--robot-radius-m takes metres >= 0 or 'vehicle'"),
        (["--sample-radius-m", "nan"], "--sample-radius-m takes metres >= 0"),
        (["--clearance-weight", "-1"], "--clearance-weight must be finite and >= 0"),
        (["--clearance-weight", "inf"], "--clearance-weight must be finite and >= 0"),
        (["--sweep-clearance-weights", "1,x"], "--sweep-clearance-weights takes comma-separated weights"),
        (["--sweep-clearance-weights", "1,1"], "a weight is repeated"),
        (["--smooth-clearance-px", "-2"], "--smooth-clearance-px must be >= 0"),
    ],
)
def test_bad_robot_options_are_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], needle: str
) -> None:
    rc = main(["benchmark", "--out", str(tmp_path / "o"), "--no-progress", *args])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and needle in err, err
    assert len(err.splitlines()) == 1, err
    assert not (tmp_path / "o").exists()
