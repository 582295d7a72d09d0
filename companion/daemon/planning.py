"""From a goal to a mission, without any wire: plan on the held planner, simplify, place on the globe.

Used by the daemon (each goal, each replan) and by ``upload``: the planner is prepared once per map and
answers every query (multi-query roadmap).
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field

import numpy as np

from companion.bridge.payloads import Goal
from companion.daemon.tracking import leg_speeds
from companion.errors import InputError
from companion.maps.grid import OccupancyGrid
from companion.mavlink.geodesy import MapAnchor
from companion.mavlink.mission_items import MissionItem, path_mission
from companion.roadmap.collision import segments_min
from companion.roadmap.planners import Planner
from companion.roadmap.simplify import clearance_field_px, edge_clearance_field_px, simplify_path

__all__ = ["MissionPlan", "goal_cell", "point_cell", "plan_mission", "map_id", "MissionShape"]


def map_id(grid: OccupancyGrid) -> str:
    """The map's content hash: SHA-256 of its free mask, shape, resolution and origin (hex)."""
    h = hashlib.sha256()
    h.update(np.asarray(grid.shape, dtype=np.int64).tobytes())
    h.update(np.packbits(grid.free).tobytes())
    h.update(np.asarray([grid.resolution_m, *grid.origin_m], dtype=np.float64).tobytes())
    return h.hexdigest()


def point_cell(grid: OccupancyGrid, xy_m: tuple[float, float], what: str) -> tuple[int, int]:
    """The (row, col) cell holding map-frame point ``xy_m``; InputError off the map."""
    px = grid.world_to_px(np.array([xy_m]))[0]
    if not grid.contains_px(float(px[0]), float(px[1])):
        raise InputError(f"{what} {xy_m[0]:.2f},{xy_m[1]:.2f} m lies outside the map")
    return grid.px_to_cell(float(px[0]), float(px[1]))


def goal_cell(goal: Goal, grid: OccupancyGrid, anchor: MapAnchor | None) -> tuple[int, int]:
    """The (row, col) cell of ``goal`` in any of its forms; InputError when it lies off the map."""
    if goal.px is not None:
        try:
            return grid.px_to_cell(*goal.px)
        except InputError as exc:
            raise InputError(f"goal: {exc}") from None
    if goal.m is not None:
        return point_cell(grid, goal.m, "goal")
    assert goal.geo is not None
    if anchor is None:
        raise InputError("a geodetic goal needs the map placed on the globe first")
    xy = anchor.geodetic_to_map(np.array([goal.geo]))[0]
    return point_cell(grid, (float(xy[0]), float(xy[1])), f"goal {goal.describe()} at")


@dataclass(frozen=True)
class MissionShape:
    """How a path becomes a mission: altitude, cruise speed, end action, acceptance radius, and the robot's
    radius for the tracking-aware leg speeds (:mod:`companion.daemon.tracking`; ``tracking_speeds=False``
    flies every leg at the cruise speed)."""

    alt_rel_m: float
    speed_m_s: float
    end: str = "land"
    acceptance_radius_m: float = 0.0
    robot_radius_m: float = 0.0
    tracking_speeds: bool = True
    min_speed_m_s: float = 0.1


@dataclass
class MissionPlan:
    """One planned mission. Cells (row, col); ``*_m`` map-frame metres; ``*_geo`` (lat_deg, lon_deg)."""

    start_rc: tuple[int, int]
    goal_rc: tuple[int, int]
    path_rc: np.ndarray
    waypoints_rc: np.ndarray
    length_m: float
    items: list[MissionItem]
    path_m: np.ndarray
    waypoints_m: np.ndarray
    path_geo: np.ndarray
    waypoints_geo: np.ndarray
    timings_ms: dict[str, float] = field(default_factory=dict)
    leg_speeds_m_s: list[float] | None = None

    def summary(self) -> str:
        return (
            f"path {len(self.path_rc)} points, {self.length_m:.2f} m -> {len(self.waypoints_rc)} waypoints, "
            f"{len(self.items)} mission items"
        )


def plan_mission(
    planner: Planner,
    grid: OccupancyGrid,
    anchor: MapAnchor,
    start_rc: tuple[int, int],
    goal_rc: tuple[int, int],
    *,
    shape: MissionShape,
    home_geo: tuple[float, float, float],
    clearance: np.ndarray | None = None,
    edge_clearance: np.ndarray | None = None,
    first_waypoint_m: tuple[float, float] | None = None,
) -> MissionPlan:
    """Plan ``start_rc`` → ``goal_rc`` on the prepared ``planner`` and build its mission.

    ``first_waypoint_m``: in flight, the vehicle's own map position, flown to before the path (it is rarely
    exactly on a cell centre). Raises NoPathError (from the planner) when there is no path, InputError on a
    cell off the map. ``clearance`` (the simplification's field) and ``edge_clearance`` (the leg speeds',
    :func:`~companion.roadmap.simplify.edge_clearance_field_px`) are computed here unless a caller that plans
    many missions on one map keeps them.
    """
    t0 = time.perf_counter()
    result = planner.plan(start_rc, goal_rc)
    t1 = time.perf_counter()
    clear = clearance_field_px(grid.free) if clearance is None else clearance
    waypoints_rc = simplify_path(grid.free, result.path_rc, clearance=clear)
    t2 = time.perf_counter()
    path_m = grid.px_to_world(result.path_rc[:, ::-1])
    wps_m = grid.px_to_world(waypoints_rc[:, ::-1])
    if first_waypoint_m is not None:
        wps_m = np.concatenate([np.asarray([first_waypoint_m], dtype=float), wps_m[1:]])
    path_geo = anchor.map_to_geodetic(path_m)
    wps_geo = anchor.map_to_geodetic(wps_m)
    speeds = None
    if shape.tracking_speeds:
        # The distance from a waypoint (or a leg) to the nearest obstacle's square or the map's edge: its cell
        # centres' clearance on the map padded with obstacles, less half a cell, which never overstates it.
        edge_clear = edge_clearance_field_px(grid.free) if edge_clearance is None else edge_clearance
        cells = np.rint(waypoints_rc).astype(int)
        xy = waypoints_rc[:, ::-1]
        res = grid.resolution_m
        speeds = leg_speeds(
            wps_m, (edge_clear[cells[:, 0], cells[:, 1]] - 0.5) * res,
            leg_clearance_m=(segments_min(edge_clear, xy[:-1], xy[1:]) - 0.5) * res,
            robot_radius_m=shape.robot_radius_m, cruise_m_s=shape.speed_m_s,
            min_speed_m_s=min(shape.min_speed_m_s, shape.speed_m_s),
        ).tolist()  # fmt: skip
    items = path_mission(
        [(float(a), float(b)) for a, b in wps_geo],
        home_geo=home_geo,
        alt_rel_m=shape.alt_rel_m,
        speed_m_s=shape.speed_m_s,
        end=shape.end,
        acceptance_radius_m=shape.acceptance_radius_m,
        leg_speeds_m_s=speeds,
    )
    timings = {"plan": (t1 - t0) * 1e3, "simplify": (t2 - t1) * 1e3}
    return MissionPlan(
        start_rc=start_rc,
        goal_rc=goal_rc,
        path_rc=result.path_rc,
        waypoints_rc=waypoints_rc,
        length_m=float(result.length_px * grid.resolution_m),
        items=items,
        path_m=path_m,
        waypoints_m=wps_m,
        path_geo=path_geo,
        waypoints_geo=wps_geo,
        timings_ms=timings,
        leg_speeds_m_s=speeds,
    )
