"""Every method plans for a disc of radius R: paths keep R from every occupied square, or are refused with
the narrowest passage named.

Independent checks: shapely's exact distance from the path (a LineString, image x = col, y = row) to every
occupied square on the free space's border and to the map's outside; the widest way through a map by a
plain maximin search (a priority queue over the cells' square clearances), not the planners' own code.
"""

from __future__ import annotations

import heapq
import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point

from companion.cli import main
from companion.daemon.planning import MissionShape, plan_mission
from companion.errors import InputError, NoPathError
from companion.maps.grid import OccupancyGrid
from companion.maps.io import load_map
from companion.maps.regions import free_regions
from companion.mavlink.geodesy import MapAnchor
from companion.roadmap.cspace import (
    RobotSpace,
    min_passage_cells,
    segment_square_distance,
    square_clearance_px,
)
from companion.roadmap.planners import METHODS, PlannerOptions, make_planner
from companion.roadmap.simplify import clearance_field_px
from tests.shared_data import SHARED_DATA

RES_M = 0.125
_WIDTH_RE = re.compile(
    r"no path for a ([0-9.]+) m robot: the passage at \((-?[0-9.]+), (-?[0-9.]+)\) m is ([0-9.]+) m wide"
)


# -- independent references --------------------------------------------------------------------------------
def path_clearance_px(occupied: np.ndarray, path_rc: np.ndarray) -> float:
    """Shapely: the least distance (cells) from the polyline to an occupied square or the map's outside."""
    padded = np.pad(occupied, 1, constant_values=True)  # the ring stands for the outside: it is nearest
    near_free = cv2.dilate((~padded).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    rr, cc = np.nonzero(padded & near_free)  # squares on the free space's border: the nearest ones
    rr, cc = rr - 1, cc - 1
    squares = shapely.box(cc - 0.5, rr - 0.5, cc + 0.5, rr + 0.5)
    xy = np.asarray(path_rc, dtype=float)[:, ::-1]
    line = Point(xy[0]) if len(xy) == 1 or np.all(xy == xy[0]) else LineString(xy)
    return float(shapely.distance(squares, line).min())


def widest_bottleneck_px(occupied: np.ndarray, s: tuple[int, int], g: tuple[int, int]) -> float:
    """The largest t such that s and g are joined 4-connectedly through cells of square clearance >= t."""
    clear = square_clearance_px(occupied)
    free = ~occupied
    best = np.full(occupied.shape, -1.0)
    best[s] = clear[s]
    heap = [(-clear[s], s)]
    h, w = occupied.shape
    while heap:
        neg, (r, c) = heapq.heappop(heap)
        if (r, c) == g:
            return -neg
        if -neg < best[r, c]:
            continue
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            rr, cc = r + dr, c + dc
            if 0 <= rr < h and 0 <= cc < w and free[rr, cc]:
                v = min(-neg, clear[rr, cc])
                if v > best[rr, cc]:
                    best[rr, cc] = v
                    heapq.heappush(heap, (-v, (rr, cc)))
    return -1.0


def assert_roadmap_keeps(planner, radius_px: float) -> None:
    """Every vertex and edge of the planner's roadmap keeps the radius from the map (exact distances)."""
    rm = planner.roadmap
    if rm is None:
        return
    occ = planner.space.grid.occupied
    v = rm.vertices_rc
    d_v = segment_square_distance(occ, v[:, ::-1], v[:, ::-1], max_px=radius_px + 1)
    assert d_v.min() >= radius_px - 1e-9
    if rm.edge_count:
        e = rm.edges
        d_e = segment_square_distance(occ, v[e[:, 0], ::-1], v[e[:, 1], ::-1], max_px=radius_px + 1)
        assert d_e.min() >= radius_px - 1e-9


# -- hand-built maps ---------------------------------------------------------------------------------------
def two_rooms(corridor_cells: int) -> OccupancyGrid:
    """Two 20×20 rooms joined by a straight corridor ``corridor_cells`` wide and 12 long, walls of 3 cells."""
    free = np.zeros((26, 58), dtype=bool)
    free[3:23, 3:23] = True
    free[3:23, 35:55] = True
    top = 13 - corridor_cells // 2
    free[top : top + corridor_cells, 23:35] = True
    return OccupancyGrid(free=free, resolution_m=RES_M)


START, GOAL = (13, 8), (13, 50)


@pytest.mark.parametrize("method", METHODS)
def test_a_corridor_narrower_than_the_disc_is_refused_with_its_width(method: str) -> None:
    radius_m = 0.30  # 2R = 0.60 m = 4.8 cells
    grid = two_rooms(4)  # 0.50 m
    planner = make_planner(method, PlannerOptions(robot_radius_m=radius_m))
    planner.prepare(grid)
    with pytest.raises(NoPathError) as err:
        planner.plan(START, GOAL)
    m = _WIDTH_RE.match(err.value.reason)
    assert m is not None, err.value.reason
    assert float(m.group(1)) == pytest.approx(radius_m, abs=0.005)
    assert float(m.group(4)) == pytest.approx(4 * RES_M, abs=0.01)
    x_m, y_m = float(m.group(2)), float(m.group(3))
    col, row = grid.world_to_px(np.array([[x_m, y_m]]))[0]
    assert 23 <= round(col) <= 34 and 11 <= round(row) <= 14  # in the corridor
    assert "\n" not in err.value.reason


@pytest.mark.parametrize("method", METHODS)
def test_a_corridor_wide_enough_is_planned_and_keeps_the_radius(method: str) -> None:
    radius_m = 0.30
    radius_px = radius_m / RES_M
    grid = two_rooms(min_passage_cells(radius_px))  # 7 cells = 0.875 m
    planner = make_planner(method, PlannerOptions(robot_radius_m=radius_m))
    planner.prepare(grid)
    result = planner.plan(START, GOAL)
    assert path_clearance_px(grid.occupied, result.path_rc) >= radius_px - 1e-9
    assert_roadmap_keeps(planner, radius_px)
    if method == "astar":  # optimal: a point's path may hug the walls, the disc's is longer or equal
        point = make_planner(method)
        point.prepare(grid)
        assert point.plan(START, GOAL).length_px <= result.length_px + 1e-9


def test_the_conservative_cells_cost_at_most_three_cells_of_width() -> None:
    """Corridors between 2R and the inflation's bound are refused too; the message says what is needed."""
    radius_m = 0.30
    radius_px = radius_m / RES_M
    need = min_passage_cells(radius_px)
    assert 2 * radius_px <= need < 2 * radius_px + 3
    for width in range(5, need):  # wider than 2R = 4.8 cells, narrower than the bound
        planner = make_planner("astar", PlannerOptions(robot_radius_m=radius_m))
        planner.prepare(two_rooms(width))
        with pytest.raises(NoPathError, match=rf"{need * RES_M:.3g} m on this map's 0.125 m cells"):
            planner.plan(START, GOAL)


@pytest.mark.parametrize("method", ["zhang-suen", "astar"])
def test_a_start_or_goal_too_close_to_a_wall_is_refused(method: str) -> None:
    planner = make_planner(method, PlannerOptions(robot_radius_m=0.30))
    planner.prepare(two_rooms(9))
    with pytest.raises(NoPathError, match=r"the start cell at \(.*\) m comes within 0.12 m of an obstacle"):
        planner.plan((13, 4), GOAL)  # one cell from the left wall: its square is 1 cell = 0.125 m away
    with pytest.raises(NoPathError, match=r"the goal cell at .* comes within 0.00 m"):
        planner.plan(START, (3, 50))  # on the wall's edge
    with pytest.raises(NoPathError, match="obstacle or unknown"):  # a point robot's reason still comes first
        planner.plan(START, (0, 0))


def test_a_roadmap_file_records_its_radius(tmp_path: Path) -> None:
    grid = two_rooms(9)
    f = tmp_path / "rm.npz"
    built = make_planner("zhang-suen", PlannerOptions(robot_radius_m=0.25))
    built.prepare(grid, roadmap_file=f)
    loaded = make_planner("zhang-suen", PlannerOptions(robot_radius_m=0.25))
    assert "roadmap_load" in loaded.prepare(grid, roadmap_file=f)
    assert loaded.roadmap is not None and loaded.roadmap.robot_radius_m == 0.25
    assert np.array_equal(loaded.plan(START, GOAL).path_rc, built.plan(START, GOAL).path_rc)
    for radius in (0.0, 0.3):
        with pytest.raises(InputError, match="built for a robot radius of 0.25 m, not"):
            make_planner("zhang-suen", PlannerOptions(robot_radius_m=radius)).prepare(grid, roadmap_file=f)
    with pytest.raises(InputError, match="built with 'zhang-suen'"):
        make_planner("maprm", PlannerOptions(robot_radius_m=0.25)).prepare(grid, roadmap_file=f)


def test_bad_radius_refused() -> None:
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(InputError, match="robot-radius-m"):
            PlannerOptions(robot_radius_m=bad)


def test_daemon_waypoints_keep_the_radius() -> None:
    """The daemon simplifies on the map's clearance zeroed where the disc does not fit: legs keep R."""
    radius_m = 0.3
    grid = two_rooms(7)
    planner = make_planner("zhang-suen", PlannerOptions(robot_radius_m=radius_m))
    planner.prepare(grid)
    space = RobotSpace(grid, radius_m)
    clearance = np.where(space.cgrid.free, clearance_field_px(grid.free), 0.0)
    anchor = MapAnchor(47.0, 8.0, 0.0, 0.0, (0.0, 0.0))
    plan = plan_mission(
        planner, grid, anchor, (18, 8), (7, 49), shape=MissionShape(2.0, 1.0), home_geo=(47.0, 8.0, 0.0),
        clearance=clearance,
    )  # fmt: skip
    assert len(plan.waypoints_rc) < len(plan.path_rc)
    assert path_clearance_px(grid.occupied, plan.waypoints_rc) >= radius_m / RES_M - 1e-9


def test_plan_cli_radius_and_refusal(tmp_path: Path, capsys) -> None:
    png = tmp_path / "rooms.png"
    cv2.imwrite(str(png), np.where(two_rooms(4).free, 0, 255).astype(np.uint8))
    base = ["plan", "--map", str(png), "--start", "8,13", "--goal", "50,13", "--method", "astar", "--json"]
    assert main(base) == 0
    assert json.loads(capsys.readouterr().out)["status"] == "ok"
    assert main([*base, "--robot-radius-m", "0.3"]) == 3
    out = capsys.readouterr()
    rep = json.loads(out.out)
    assert rep["status"] == "no_path" and _WIDTH_RE.match(rep["reason"]) and rep["robot_radius_m"] == 0.3
    assert out.err.startswith("no path: no path for a 0.3 m robot: the passage at")
    assert main([*base, "--robot-radius-m", "-1"]) == 2


# -- maps nobody here drew ---------------------------------------------------------------------------------
REAL_MAPS = [  # maps whose open places are joined through passages a disc can take
    SHARED_DATA / "movingai" / "den312d.map",
    SHARED_DATA / "movingai" / "ht_chantry.map",
    SHARED_DATA / "ros_maps" / "turtlebot3_world" / "turtlebot3_world.yaml",
    SHARED_DATA / "ros_maps" / "small_house" / "map.yaml",
]
# ... and maps whose rooms or aisles open through doors of 1-2 cells (no disc passes them)
DOOR_MAPS = [
    SHARED_DATA / "movingai" / "room-64-64-8.map",
    SHARED_DATA / "movingai" / "random-64-64-20.map",
    SHARED_DATA / "movingai" / "warehouse-10-20-10-2-1.map",
    SHARED_DATA / "ros_maps" / "tb3_sandbox" / "tb3_sandbox.yaml",
]


def _open_queries(
    grid: OccupancyGrid, min_clear_px: float, n: int, rng: np.random.Generator
) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """Up to ``n`` pairs of cells of square clearance >= ``min_clear_px`` in one free region of the map
    (not necessarily one region of the disc's configuration space)."""
    labels, _ = free_regions(grid.free, connectivity=4)
    cells = np.argwhere(grid.free & (square_clearance_px(grid.occupied) >= min_clear_px))
    pairs = []
    for _ in range(20 * n):
        s, g = (tuple(int(v) for v in cells[i]) for i in rng.integers(0, len(cells), size=2))
        if labels[s] == labels[g] and s != g:
            pairs.append((s, g))
        if len(pairs) == n:
            break
    return pairs


@pytest.mark.parametrize("map_path", DOOR_MAPS + REAL_MAPS[:2], ids=lambda p: p.stem)
def test_real_maps_every_method_agrees_and_keeps_the_radius(map_path: Path) -> None:
    """Random queries, a disc of 1.5 cells: every method finds a path exactly when grid A* on the same
    configuration space does (repair joins each region), and every path keeps the radius (shapely)."""
    grid = load_map(map_path)
    radius_px = 1.5
    planners = {
        m: make_planner(m, PlannerOptions(robot_radius_m=radius_px * grid.resolution_m)) for m in METHODS
    }
    for p in planners.values():
        p.prepare(grid)
        assert_roadmap_keeps(p, radius_px)
    outcomes = {"found": 0, "refused": 0}
    for s, g in _open_queries(grid, radius_px, 12, np.random.default_rng(3)):
        results = {}
        for m, p in planners.items():
            try:
                results[m] = p.plan(s, g)
            except NoPathError as exc:
                assert "\n" not in exc.reason
                results[m] = None
        assert len({r is None for r in results.values()}) == 1, (s, g, results)
        if results["astar"] is None:
            outcomes["refused"] += 1
            continue
        outcomes["found"] += 1
        for m, r in results.items():
            assert path_clearance_px(grid.occupied, r.path_rc) >= radius_px - 1e-9, (m, s, g)
    assert outcomes["refused"] + outcomes["found"] >= 6
    assert outcomes["found"] >= 1 or map_path.stem == "room-64-64-8"  # its rooms open through 1-cell doors


@pytest.mark.parametrize("map_path", REAL_MAPS, ids=lambda p: p.stem)
def test_real_maps_just_wider_found_just_narrower_refused(map_path: Path) -> None:
    """Per query: R at the widest way's bottleneck (found, path keeps R by shapely) and R a little above
    it (refused, naming a passage at a cell of that bottleneck clearance)."""
    grid = load_map(map_path)
    rng = np.random.default_rng(7)
    occ = grid.occupied
    clear = square_clearance_px(occ)
    # starts and goals in open places, in one region of the map, joined through something narrower
    labels, _ = free_regions(grid.free, connectivity=4)
    open_cells = np.argwhere(grid.free & (clear >= max(2.0, float(np.quantile(clear[grid.free], 0.8)))))
    queries = []
    for _ in range(60):
        s, g = (tuple(int(v) for v in open_cells[i]) for i in rng.integers(0, len(open_cells), size=2))
        if labels[s] == labels[g] and s != g:
            queries.append((s, g))
    checked = 0
    for s, g in queries:
        b = widest_bottleneck_px(occ, s, g)
        if not (1.0 <= b <= 40.0 and b + 0.05 < min(clear[s], clear[g])):
            continue
        for method in ("zhang-suen", "astar") if grid.shape[0] * grid.shape[1] > 40_000 else METHODS:
            wide = make_planner(method, PlannerOptions(robot_radius_m=b * grid.resolution_m))
            wide.prepare(grid)
            found = wide.plan(s, g)
            assert path_clearance_px(occ, found.path_rc) >= b - 1e-6, (method, s, g)
            assert_roadmap_keeps(wide, b - 1e-6)
            narrow = make_planner(method, PlannerOptions(robot_radius_m=(b + 0.05) * grid.resolution_m))
            narrow.prepare(grid)
            with pytest.raises(NoPathError) as err:
                narrow.plan(s, g)
            m = _WIDTH_RE.match(err.value.reason)
            assert m is not None, err.value.reason
            col, row = grid.world_to_px(np.array([[float(m.group(2)), float(m.group(3))]]))[0]
            cell = (int(round(row)), int(round(col)))
            assert clear[cell] == pytest.approx(b, abs=1e-9)  # the place is a cell of the bottleneck
            width_m = float(m.group(4))
            assert 2 * b * grid.resolution_m - 0.01 <= width_m <= (2 * b + 3.5) * grid.resolution_m + 0.01
        checked += 1
        if checked == 3:
            break
    assert checked >= 1


# -- the daemon and upload plan for the vehicle ------------------------------------------------------------
def test_daemon_config_gives_the_vehicles_radius(tmp_path: Path) -> None:
    from companion.daemon.config import DEFAULT_CONFIG, load_config
    from companion.daemon.daemon import prepare_planner
    from companion.roadmap.cspace import vehicle_half_span_m

    cfg = load_config(DEFAULT_CONFIG)
    want = vehicle_half_span_m() + 0.05
    assert cfg.planner.tracking_margin_m == 0.05 and cfg.planner.radius_m() == pytest.approx(want)
    _, planner, _ = prepare_planner(cfg)
    assert planner.roadmap is not None and planner.roadmap.robot_radius_m == pytest.approx(want)
    text = DEFAULT_CONFIG.read_text().replace("tracking_margin_m = 0.05", "robot_radius_m = 0.1")
    text = text.replace(
        '"../companion/data/default_map.png"',
        f'"{DEFAULT_CONFIG.parent.parent}/companion/data/default_map.png"',
    )
    f = tmp_path / "c.toml"
    f.write_text(text)
    assert load_config(f).planner.radius_m() == 0.1
    f.write_text(text.replace("robot_radius_m = 0.1", "tracking_margin_m = -0.1"))
    with pytest.raises(InputError, match="tracking_margin_m must be in"):
        load_config(f)
    f.write_text(text.replace("robot_radius_m = 0.1", f'vehicle_file = "{tmp_path / "none.toml"}"'))
    with pytest.raises(InputError, match="vehicle file not found"):
        load_config(f)


def test_upload_plans_for_the_vehicle_by_default(tmp_path: Path, capsys) -> None:
    repo = Path(__file__).resolve().parents[3]
    args = ["upload", "--map", str(repo / "companion" / "data" / "default_map.png"), "--goal", "77,120",
            "--dry-run", str(tmp_path / "m.waypoints"), "--anchor", "47.0,8.0"]  # fmt: skip
    assert main([*args, "--start", "8,108"]) == 3  # that room's door is 0.50 m: too narrow for the vehicle
    assert "the passage at (0.69, 7.69) m is 0.50 m wide" in capsys.readouterr().err
    assert main([*args, "--start", "8,108", "--robot-radius-m", "0"]) == 0  # a point gets through
    assert main([*args, "--start", "13,53"]) == 0
