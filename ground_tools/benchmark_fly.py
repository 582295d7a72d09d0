"""``benchmark --fly``: fly each planned path through the real chain and judge the flown trajectory.

Each worker process owns one ``python -m vehicle_sim`` subprocess (started by PID, on its own loopback UDP
port, at ``--speedup``) and one companion link (:class:`~companion.mavlink.link.MavLink`). It reuses that
simulator for all its flights: a flight's mission ends with NAV_LAND, on which the simulator lands and
disarms, and the next map is placed on the globe where the vehicle stands (its start cell's centre at the
vehicle's position), so every flight starts on the ground, disarmed, at its start. A flight that fails
(timeout, link or mission error) restarts the simulator before the next one.

Per flight, as the daemon does: ``plan_mission`` (the planned path → fewest-waypoint simplification →
mission items: home, take-off, speed, waypoints, land), upload with :class:`MissionClient`, then GUIDED →
arm → take off → AUTO with :class:`Vehicle`, until the vehicle has landed and disarmed. GLOBAL_POSITION_INT
(10 Hz of simulated time) is recorded; the fixes above :data:`AIRBORNE_ALT_M` are the flown trajectory,
judged with ``footprint_collisions`` (the vehicle's disc, default options) and ``tracking_error`` against the
planned path.
"""

from __future__ import annotations

import math
import multiprocessing
import queue
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from companion.daemon.planning import MissionShape, plan_mission
from companion.errors import SkelNavError
from companion.maps.grid import OccupancyGrid
from companion.maps.io import load_map
from companion.mavlink.geodesy import MapAnchor
from companion.mavlink.link import MavLink, mavlink
from companion.mavlink.mission_client import MissionClient
from companion.mavlink.vehicle import GUIDED, Vehicle
from companion.roadmap.cspace import cspace_grid
from companion.roadmap.graph import Roadmap
from companion.roadmap.planners import PlanResult
from companion.roadmap.simplify import clearance_field_px, edge_clearance_field_px
from ground_tools.collision import FootprintOptions, footprint_collisions, vehicle_footprint_radius_m
from ground_tools.foxglove import AIRBORNE_ALT_M
from ground_tools.tracking import tracking_error

__all__ = [
    "fly_rows",
    "FlightJob",
    "FLIGHT_COLUMNS",
    "TELEMETRY_RATE_HZ",
    "mission_shape",
    "flight_clearance",
]

REPO = Path(__file__).resolve().parents[1]
#: GLOBAL_POSITION_INT rate asked of the simulator, Hz of simulated time.
TELEMETRY_RATE_HZ = 10.0
FLIGHT_COLUMNS = (
    "flown", "fly_reason", "n_waypoints", "flight_time_s", "airborne_time_s", "fly_wall_s", "speedup",
    "n_fixes", "collisions", "collision_events", "near_collisions", "endpoint_collisions",
    "planned_collisions", "min_clearance_m", "tracking_rms_m", "tracking_max_m", "goal_error_m",
)  # fmt: skip
#: Streams a flight does not read, turned off (the flight needs HEARTBEAT, GLOBAL_POSITION_INT,
#: MISSION_CURRENT, MISSION_ITEM_REACHED and HOME_POSITION).
_UNUSED_STREAMS = tuple(
    getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
    for name in ("LOCAL_POSITION_NED", "ATTITUDE", "GPS_RAW_INT", "VFR_HUD", "EXTENDED_SYS_STATE",
                 "SYS_STATUS", "BATTERY_STATUS")
)  # fmt: skip
_CONNECT_TIMEOUT_S = 60.0  # a simulator's start on a loaded machine (imports, first heartbeat)
_START_TRIES = 2


@dataclass(frozen=True)
class FlightJob:
    """One path to fly: ``row`` indexes the benchmark's rows; cells (row, col)."""

    row: int
    map_path: str
    path_rc: np.ndarray
    start_rc: tuple[int, int]
    goal_rc: tuple[int, int]


class _FixedPlanner:
    """Hands ``plan_mission`` the path already planned (the benchmark timed the planning)."""

    name = "fixed"
    method_id = "fixed"
    roadmap: Roadmap | None = None

    def __init__(self, path_rc: np.ndarray) -> None:
        self.path_rc = np.asarray(path_rc, dtype=float)

    def prepare(self, grid: OccupancyGrid, *, roadmap_file: Path | None = None) -> dict[str, float]:
        return {}

    def plan(self, start_rc: tuple[int, int], goal_rc: tuple[int, int]) -> PlanResult:
        p = self.path_rc
        length = float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0
        return PlanResult(self.name, p, length)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _Sim:
    """One simulator subprocess and the companion's link to it; GLOBAL_POSITION_INT recorded on demand."""

    def __init__(self, speedup: float, log_path: Path, *, quiet: bool = True) -> None:
        self.speedup = speedup
        self.quiet = quiet
        self.log_path = log_path
        self.proc: subprocess.Popen[bytes] | None = None
        self.link: MavLink | None = None
        self._fixes: list[tuple[float, float, float, float, float]] = []
        self._recording = threading.Event()

    def start(self) -> None:
        port = _free_udp_port()
        self.link = MavLink(f"udpin:127.0.0.1:{port}")
        with open(self.log_path, "ab") as log:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "vehicle_sim", "--mavlink", f"udpout:127.0.0.1:{port}",
                 "--speedup", f"{self.speedup:g}"],
                cwd=REPO, stdout=subprocess.DEVNULL, stderr=log,
            )  # fmt: skip
        self.link.wait_heartbeat(_CONNECT_TIMEOUT_S)
        self.vehicle = Vehicle(self.link)
        self.home = self.vehicle.home(_CONNECT_TIMEOUT_S)
        self.vehicle.request_streams(TELEMETRY_RATE_HZ)
        if self.quiet:
            for msg_id in _UNUSED_STREAMS:  # interval -1: off; packing them is most of a fast sim's cost
                self.link.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, float(msg_id), -1.0)
        self.client = MissionClient(self.link)
        self.link.add_listener(self._on)

    def _on(self, msg: Any) -> None:
        if self._recording.is_set() and msg.get_type() == "GLOBAL_POSITION_INT":
            self._fixes.append((msg.time_boot_ms / 1e3, msg.lat / 1e7, msg.lon / 1e7, msg.relative_alt / 1e3,
                                time.monotonic()))  # fmt: skip

    def stop(self) -> None:
        if self.link is not None:
            self.link.close()
            self.link = None
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self.proc = None

    def position(self) -> tuple[float, float]:
        s = self.vehicle.state
        self.vehicle.wait_until(lambda st: math.isfinite(st.lat_deg), 10.0, "a position fix")
        return s.lat_deg, s.lon_deg

    def fly(self, job: FlightJob, grid: OccupancyGrid, clearance: tuple[np.ndarray, np.ndarray],
            shape: MissionShape, timeout_s: float) -> dict[str, Any]:  # fmt: skip
        """Fly ``job``; ``clearance``: the fields to simplify on (the first; :func:`flight_clearance`) and to
        judge by (the second, with ``edges``)."""
        v = self.vehicle
        v.wait_until(lambda st: not st.armed, 10.0, "disarmed on the ground")
        lat, lon = self.position()
        start_m = grid.px_to_world(np.array([[job.start_rc[1], job.start_rc[0]]], dtype=float))[0]
        anchor = MapAnchor.at_home(lat, lon, self.home.alt_msl_m, (float(start_m[0]), float(start_m[1])))
        plan = plan_mission(_FixedPlanner(job.path_rc), grid, anchor, job.start_rc, job.goal_rc, shape=shape,
                            home_geo=self.home.as_tuple(), clearance=clearance[0])  # fmt: skip
        self.client.upload(plan.items)
        first_reached = len(v.reached_since(0))
        self._fixes = []
        self._recording.set()
        t0 = time.monotonic()
        try:
            v.set_mode(GUIDED)
            v.arm()
            v.takeoff(shape.alt_rel_m, timeout_s=timeout_s)
            v.start_mission()
            auto_wall_s = time.monotonic()  # MISSION_START acknowledged: the mission runs
            v.wait_until(lambda st: not st.armed, timeout_s, "the mission to land and disarm")
        finally:
            self._recording.clear()
        wall_s = time.monotonic() - t0
        reached = v.reached_since(first_reached)
        fixes = np.asarray(self._fixes, dtype=float).reshape(-1, 5)
        return _judge(grid, anchor, plan.path_m, job, fixes, reached, len(plan.items), len(plan.waypoints_rc),
                      wall_s, auto_wall_s)  # fmt: skip


_FOOTPRINT = FootprintOptions()
#: Take-off and landing zone: within the footprint radius plus the near margin of the start or goal.
_ENDPOINT_ZONE_M = vehicle_footprint_radius_m() + _FOOTPRINT.near_margin_m


def _judge(grid: OccupancyGrid, anchor: MapAnchor, path_m: np.ndarray, job: FlightJob, fixes: np.ndarray,
           reached: list[int], n_items: int, n_waypoints: int, wall_s: float,
           auto_wall_s: float) -> dict[str, Any]:  # fmt: skip
    out: dict[str, Any] = {"n_waypoints": n_waypoints, "fly_wall_s": round(wall_s, 4), "n_fixes": len(fixes)}
    if len(fixes) > 1 and fixes[-1, 4] > fixes[0, 4]:
        out["speedup"] = (fixes[-1, 0] - fixes[0, 0]) / (fixes[-1, 4] - fixes[0, 4])
    up = fixes[fixes[:, 3] > AIRBORNE_ALT_M]
    if len(up) < 2:
        return {**out, "flown": 0, "fly_reason": "no airborne fixes"}
    xy = anchor.geodetic_to_map(up[:, 1:3])
    every = anchor.geodetic_to_map(fixes[:, 1:3])
    out["_trajectory"] = np.column_stack([fixes[:, 0], every, fixes[:, 3]])  # t_s, x_m, y_m, alt_rel_m
    col = footprint_collisions(grid, xy, _FOOTPRINT)
    tr = tracking_error(path_m, xy)
    goal_m = grid.px_to_world(np.array([[job.goal_rc[1], job.goal_rc[0]]], dtype=float))[0]
    start_m = grid.px_to_world(np.array([[job.start_rc[1], job.start_rc[0]]], dtype=float))[0]
    hits = col.samples_xy_m[col.collision]
    to_end = np.minimum(np.hypot(*(hits - start_m).T), np.hypot(*(hits - goal_m).T))
    done = n_items - 1 in reached
    after = fixes[fixes[:, 4] >= auto_wall_s]
    t_auto_s = float(after[0, 0]) if len(after) else math.nan  # simulated time the mission started
    out.update(
        flown=1 if done else 0,
        fly_reason="" if done else f"mission not completed (reached {reached[-3:]})",
        flight_time_s=float(up[-1, 0] - t_auto_s),
        airborne_time_s=float(up[-1, 0] - up[0, 0]),
        collisions=col.n_collisions,
        collision_events=col.n_collision_events,
        near_collisions=col.n_near,
        endpoint_collisions=int((to_end <= _ENDPOINT_ZONE_M).sum()),
        planned_collisions=footprint_collisions(grid, path_m, _FOOTPRINT).n_collisions,
        min_clearance_m=float(np.min(col.clearance_m)),
        tracking_rms_m=tr.rms_m,
        tracking_max_m=tr.max_m,
        goal_error_m=float(np.hypot(*(xy[-1] - goal_m))),
    )
    return out


def mission_shape(alt_m: float, speed_m_s: float, robot_radius_m: float) -> MissionShape:
    """The daemon's mission shape for a flight: land at the goal, tracking-aware leg speeds for a disc of
    ``robot_radius_m`` (the planners' radius)."""
    return MissionShape(alt_m, speed_m_s, "land", robot_radius_m=robot_radius_m, tracking_speeds=True)


def flight_clearance(grid: OccupancyGrid, robot_radius_m: float, *, edges: bool = False) -> np.ndarray:
    """The clearance field (cells, map as drawn) of a flight, zero on the cells the disc may not touch.
    float (H, W).

    ``edges=False``: the daemon's field, on which ``plan_mission`` simplifies the path (its legs then keep to
    the disc's free space). ``edges=True``: the cells beyond the map's edge count as obstacles too, as they
    do for the planners' configuration space and for the footprint judge; the tracking-aware leg speeds are
    read off the edge-aware field, which ``plan_mission`` now builds itself for every mission, the daemon's
    included (off the daemon's old field, a goal 0.5 m from the edge of a map whose free space touches it was
    flown at cruise speed into the edge: 9 of the 16 colliding flights of the first 250-map run at the
    vehicle's radius, docs/benchmark.md).
    """
    free = np.asarray(grid.free, dtype=bool)
    if edges:
        clear = edge_clearance_field_px(free)
    else:
        clear = clearance_field_px(free)
    return np.where(cspace_grid(grid, robot_radius_m).free, clear, 0.0)


def _start(sim: _Sim) -> None:
    """Start the simulator, once more if the first start fails (stopped by PID in between)."""
    for attempt in range(_START_TRIES):
        try:
            sim.start()
            return
        except (SkelNavError, OSError):
            sim.stop()
            if attempt == _START_TRIES - 1:
                raise


def _worker(index: int, cfg: dict[str, Any], jobs: Any, results: Any, log_dir: str) -> None:
    """A worker process: one simulator, flights from ``jobs`` until a ``None``; puts (row, result) on
    ``results``."""
    sim = _Sim(cfg["speedup"], Path(log_dir) / f"vehicle_sim_{index}.log", quiet=cfg["quiet"])
    radius_m = cfg["robot_radius_m"]
    shape = mission_shape(cfg["alt_m"], cfg["speed_m_s"], radius_m)
    grids: dict[str, tuple[OccupancyGrid, np.ndarray, np.ndarray]] = {}
    started = False
    try:
        while True:
            job = jobs.get()
            if job is None:
                break
            try:
                if not started:
                    _start(sim)
                    started = True
                if job.map_path not in grids:
                    g = load_map(job.map_path)
                    grids[job.map_path] = (g, flight_clearance(g, radius_m),
                                           flight_clearance(g, radius_m, edges=True))  # fmt: skip
                grid, clear, clear_edges = grids[job.map_path]
                res = sim.fly(job, grid, (clear, clear_edges), shape, cfg["timeout_s"])
            except (SkelNavError, ValueError, OSError) as exc:
                res = {"flown": 0, "fly_reason": f"{type(exc).__name__}: {exc}"}
                sim.stop()  # a clean start for the next flight
                started = False
            results.put((job.row, res))
    finally:
        sim.stop()


def fly_rows(cfg: Any, rows: list[dict[str, Any]], paths: list[np.ndarray | None],
             map_files: dict[str, Path]) -> float:  # fmt: skip
    """Fly every solved row's path (``cfg``: a BenchmarkConfig); fills the rows' flight columns in place
    and writes ``OUT/flights.npz``: per flown row ``r<row>``, the recorded fixes (M, 4) as simulated time s,
    map-frame x, y m and altitude above home m. Returns the wall-clock seconds the flights took."""
    allowed = None
    if cfg.fly_limit is not None:
        allowed = set(list(dict.fromkeys(r["map"] for r in rows))[: cfg.fly_limit])
    jobs = [
        FlightJob(i, str(map_files[r["map"]]), p, (int(r["start_y"]), int(r["start_x"])),
                  (int(r["goal_y"]), int(r["goal_x"])))
        for i, (r, p) in enumerate(zip(rows, paths, strict=True))
        if p is not None and (allowed is None or r["map"] in allowed)
    ]  # fmt: skip
    if not jobs:
        return 0.0
    log_dir = cfg.out / "fly_logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    ctx = multiprocessing.get_context("spawn")
    jq, rq = ctx.Queue(), ctx.Queue()
    for j in jobs:
        jq.put(j)
    n_workers = min(cfg.workers, len(jobs))
    for _ in range(n_workers):
        jq.put(None)
    wcfg = {"speedup": cfg.speedup, "alt_m": cfg.fly_alt_m, "speed_m_s": cfg.fly_speed_m_s,
            "timeout_s": cfg.flight_timeout_s, "quiet": not cfg.fly_all_streams,
            "robot_radius_m": cfg.robot_radius_m}  # fmt: skip
    t0 = time.perf_counter()
    procs = [ctx.Process(target=_worker, args=(i, wcfg, jq, rq, str(log_dir)), daemon=True)
             for i in range(n_workers)]  # fmt: skip
    for p in procs:
        p.start()
    done: set[int] = set()
    trajectories: dict[str, np.ndarray] = {}
    bar = tqdm(total=len(jobs), desc="flying", unit="flight", mininterval=0.5, disable=not cfg.progress)
    try:
        while len(done) < len(jobs):
            try:
                row, res = rq.get(timeout=1.0)
            except queue.Empty:
                if not any(p.is_alive() for p in procs):
                    break
                continue
            traj = res.pop("_trajectory", None)
            if traj is not None:
                trajectories[f"r{row}"] = traj
            rows[row].update(res)
            done.add(row)
            bar.update(1)
    finally:
        bar.close()
        for p in procs:
            p.join(timeout=30)
            if p.is_alive():
                p.terminate()
                p.join(10)
    for j in jobs:
        if j.row not in done:
            rows[j.row].update(flown=0, fly_reason="the flight worker died")
    np.savez_compressed(cfg.out / "flights.npz", **trajectories)  # type: ignore[arg-type]  # numpy's stub
    return time.perf_counter() - t0
