"""The companion daemon: a map, a roadmap built once, a vehicle over MAVLink, the ground over Zenoh.

``Daemon.run`` goes through these stages, each with a timeout and a one-line message:

1. load the map and prepare the planner (build the roadmap once, or reuse a saved one) — all input is checked
   here, before the vehicle is touched;
2. open the Zenoh session (map, plan, events, the telemetry bridge, goals in);
3. connect over MAVLink, wait for the autopilot's heartbeat and home, place the map on the globe;
4. if the vehicle is already armed (the daemon was restarted in flight): download its mission and supervise
   it, without uploading or arming;
5. otherwise, for each goal (config, command line, or ``skelnav/<id>/goal``): plan from the vehicle's cell,
   simplify, upload with the mission protocol, download it back to check it, then GUIDED → arm → take off →
   AUTO, and supervise through MISSION_CURRENT and MISSION_ITEM_REACHED until the mission ends;
6. a goal in flight replans from where the vehicle is, on the same roadmap, and uploads the new mission
   without landing; a goal that cannot be reached is refused and the vehicle keeps its mission;
7. on SIGINT/SIGTERM (``stop``): a vehicle in the air is left holding in LOITER; Zenoh and MAVLink close.
"""

from __future__ import annotations

import base64
import logging
import math
import queue
import threading
import time
from typing import Any

import numpy as np

from companion.bridge import payloads as pl
from companion.bridge.session import open_session, zenoh_config
from companion.bridge.telemetry import MapFrame, TelemetryBridge, mode_name
from companion.daemon.config import CompanionConfig
from companion.daemon.planning import MissionPlan, MissionShape, goal_cell, map_id, plan_mission, point_cell
from companion.errors import EXIT_INTERRUPTED, InputError, NoPathError, SkelNavError
from companion.maps.grid import OccupancyGrid
from companion.maps.io import load_map
from companion.maps.regions import PATH_CONNECTIVITY, free_regions
from companion.mavlink.geodesy import MapAnchor
from companion.mavlink.link import Cancelled, LinkError, MavLink, load_signing_key
from companion.mavlink.mission_client import MissionClient, MissionError, MissionProtocolTiming
from companion.mavlink.mission_items import (
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MissionItem,
    first_waypoint_seq,
)
from companion.mavlink.vehicle import AUTO, GUIDED, LOITER, Vehicle
from companion.roadmap.cspace import cspace_grid
from companion.roadmap.planners import Planner, PlannerOptions, make_planner
from companion.roadmap.simplify import clearance_field_px, edge_clearance_field_px

__all__ = ["Daemon", "prepare_planner"]

log = logging.getLogger("companion")
_MISSION_COMPLETE = 5  # MISSION_CURRENT.mission_state
_DISARMED_GRACE_S = 2.0  # wall s disarmed before the end of the mission: a landing that ended it
_LANDING_COMMANDS = (MAV_CMD_NAV_LAND, MAV_CMD_NAV_RETURN_TO_LAUNCH)


def prepare_planner(cfg: CompanionConfig) -> tuple[OccupancyGrid, Planner, dict[str, float]]:
    """Load the configured map and prepare its planner (the multi-query roadmap); InputError on bad input."""
    t0 = time.perf_counter()
    grid = load_map(cfg.map.file, invert=cfg.map.invert, resolution_m=cfg.map.resolution_m)
    t_load = (time.perf_counter() - t0) * 1e3
    p = cfg.planner
    options = PlannerOptions(
        k=p.k,
        repair=p.repair,
        seed=p.seed,
        skelunet_model=p.model,
        skelunet_device=p.device,
        skelunet_threads=p.threads,
        robot_radius_m=p.radius_m(),
        clearance_weight=p.clearance_weight,
    )
    planner = make_planner(p.method, options)
    if cfg.map.roadmap_file is not None:
        timings = planner.prepare(grid, roadmap_file=cfg.map.roadmap_file)
    else:
        timings = planner.prepare(grid)
    return grid, planner, {"load": t_load, **timings}


class Daemon:
    """One vehicle's companion process (module docstring)."""

    def __init__(self, cfg: CompanionConfig, *, once: bool = False) -> None:
        self.cfg = cfg
        self.once = once
        self.keys = pl.Keys(cfg.vehicle_id)
        self.goals: queue.Queue[pl.Goal] = queue.Queue()
        self.grid: OccupancyGrid | None = None
        self.planner: Planner | None = None
        self.anchor: MapAnchor | None = None
        self.home: tuple[float, float, float] | None = None
        self.mission: list[MissionItem] | None = None
        self.plan: MissionPlan | None = None
        self.plan_id = 0
        self.summary: dict[str, Any] = {}
        self._session: Any = None
        self._pubs: dict[str, Any] = {}
        self._latest: dict[str, bytes] = {}
        self._link: MavLink | None = None
        self._vehicle: Vehicle | None = None
        self._bridge: TelemetryBridge | None = None
        self._clearance: np.ndarray | None = None
        self._edge_clearance: np.ndarray | None = None
        self._reached_from: int | None = None  # MISSION_ITEM_REACHED count when the flight's mission began
        self._goal_failure = 3  # exit code of the last goal not flown: 3 refused (no path), 1 upload failed
        self._cgrid: OccupancyGrid | None = None
        self.planner_radius_m = cfg.planner.radius_m()
        self.timings_ms: dict[str, float] = {}
        # (wall s, vehicle s, distance m) when the flight started
        self._stop: threading.Event | None = None
        self._flight_t0: tuple[float, float, float] = (time.monotonic(), math.nan, 0.0)

    # -- the whole run -------------------------------------------------------------------------------------
    def run(self, stop: threading.Event, *, goal: pl.Goal | None = None) -> int:
        """Run until the mission ends (``once``) or ``stop`` is set. Returns an exit code (130 when ``stop``
        ended a wait)."""
        cfg = self.cfg
        self._stop = stop
        signing = (
            None if cfg.mavlink.signing_key_file is None else load_signing_key(cfg.mavlink.signing_key_file)
        )
        zconf = None
        if cfg.zenoh.enabled:
            z = cfg.zenoh
            zconf = zenoh_config(mode=z.mode, connect=z.connect, listen=z.listen, config_file=z.config_file)
        self.grid, self.planner, self.timings_ms = prepare_planner(cfg)
        # The clearance of the map as drawn (cells), zero where the robot's disc does not fit: simplified legs
        # then keep to the disc's free space, and a waypoint's clearance stays its distance to the walls.
        self._cgrid = cspace_grid(self.grid, self.planner_radius_m)
        self._clearance = np.where(self._cgrid.free, clearance_field_px(self.grid.free), 0.0)
        self._edge_clearance = edge_clearance_field_px(self.grid.free)  # the leg speeds', once per map
        first = goal if goal is not None else cfg.mission.goal
        if first is not None and first.geo is None:  # geodetic goals wait for the map's placement
            self._check_goal_cell(goal_cell(first, self.grid, None))
        log.info(
            "map %s: %dx%d cells at %.3f m, %s roadmap %s in %.0f ms, for a robot radius of %.3f m",
            cfg.map.file.name, self.grid.shape[1], self.grid.shape[0], self.grid.resolution_m,
            self.planner.name, _roadmap_size(self.planner), sum(self.timings_ms.values()),
            self.planner_radius_m,
        )  # fmt: skip
        try:
            if zconf is not None:
                self._open_zenoh(zconf)
            self._event("started", f"companion for {cfg.vehicle_id} started")
            self._connect(signing)
            if self._vehicle is not None and self._vehicle.state.armed:
                self._resume()
                return self._supervise_loop(stop)
            if first is not None:
                self.goals.put(first)
            return self._serve(stop)
        except Cancelled as exc:
            log.warning("%s", exc)
            return EXIT_INTERRUPTED
        finally:
            self._shutdown(stop)

    def _serve(self, stop: threading.Event) -> int:
        """Wait for goals; fly each one; return after the first mission when ``once``."""
        while not stop.is_set():
            try:
                g = self.goals.get(timeout=0.1)
            except queue.Empty:
                continue
            if not self._accept_goal(g, in_flight=False):
                if self.once:
                    return self._goal_failure
                continue
            code = self._fly(stop)
            if code is not None:
                return code
            code = self._supervise_loop(stop)
            if self.once or code != 0:
                return code
        return 0

    # -- stages --------------------------------------------------------------------------------------------
    def _open_zenoh(self, zconf: Any) -> None:
        self._session = open_session(zconf)
        s = self._session
        for name in ("events", "plan", "map"):
            self._pubs[name] = s.declare_publisher(getattr(self.keys, name))
        for name in ("plan", "map"):
            key = getattr(self.keys, name)
            s.declare_queryable(key, lambda q, name=name, key=key: self._answer(q, name, key))
        s.declare_subscriber(self.keys.goal, self._on_goal)

    def _answer(self, query: Any, name: str, key: str) -> None:
        data = self._latest.get(name)
        if data is not None:
            query.reply(key, data)

    def _on_goal(self, sample: Any) -> None:  # a Zenoh thread: hand over through the queue
        try:
            goal = pl.parse_goal(sample.payload.to_bytes())
        except pl.PayloadError as exc:
            self._event("goal_refused", f"bad goal payload: {exc}")
            return
        self.goals.put(goal)

    def _connect(self, signing: bytes | None) -> None:
        m = self.cfg.mavlink
        self._link = MavLink(
            m.url, baud=m.baud, source_system=m.source_system, source_component=m.source_component,
            signing_key=signing, cancel=self._stop,
        )  # fmt: skip
        hb = self._link.wait_heartbeat(m.connect_timeout_s)
        self._vehicle = Vehicle(self._link)
        first_hb = self._link.latest("HEARTBEAT")
        self._vehicle.state.armed = first_hb is not None and bool(first_hb.base_mode & 128)
        home = self._vehicle.home(m.home_timeout_s)
        self.home = home.as_tuple()
        self._place_map(home.as_tuple())
        if self._session is not None:
            self._bridge = TelemetryBridge(self._link, self._session, self.keys)
            assert self.grid is not None and self.anchor is not None
            self._bridge.set_frame(MapFrame(self.grid, self.anchor), self.home)
        self._vehicle.request_streams(m.telemetry_rate_hz)
        self._event(
            "connected",
            f"vehicle system {hb.system_id} on {m.url}, home {home.lat_deg:.7f},{home.lon_deg:.7f}, "
            f"{home.alt_msl_m:.1f} m",
        )
        self._publish_map()

    def _place_map(self, home: tuple[float, float, float]) -> None:
        p = self.cfg.placement
        assert self.grid is not None
        if p.home_px is not None:
            cell = self.grid.px_to_cell(*p.home_px)
            here_m = tuple(self.grid.px_to_world(np.array([[cell[1], cell[0]]], dtype=float))[0])
            self.anchor = MapAnchor(
                home[0], home[1], home[2], p.heading_deg, (float(here_m[0]), float(here_m[1]))
            )
        else:
            assert p.anchor_geo is not None
            self.anchor = MapAnchor(
                p.anchor_geo[0], p.anchor_geo[1], p.anchor_alt_msl_m, p.heading_deg, p.anchor_m
            )

    def _current_cell(self, *, in_flight: bool = False) -> tuple[tuple[int, int], tuple[float, float]]:
        """The vehicle's map cell (the nearest free one when it hovers over an occupied cell; in flight, the
        nearest one the robot's disc fits in, since the track strays from the plan) and its map position (m).
        On the ground a start too close to a wall is left to the planner, which refuses it."""
        assert self._vehicle is not None and self.anchor is not None and self.grid is not None
        s = self._vehicle.state
        deadline = time.monotonic() + 5.0
        while not math.isfinite(s.lat_deg) and time.monotonic() < deadline:
            time.sleep(0.02)
        if not math.isfinite(s.lat_deg):
            raise LinkError("no position from the vehicle")
        xy = self.anchor.geodetic_to_map(np.array([[s.lat_deg, s.lon_deg]]))[0]
        cell = point_cell(self.grid, (float(xy[0]), float(xy[1])), "the vehicle at")
        fits = self.grid.free
        if in_flight and self._cgrid is not None and self.grid.free[cell]:
            # the nearest cell the disc fits in on this side of the walls
            labels, _ = free_regions(self.grid.free, connectivity=PATH_CONNECTIVITY)
            fits = self._cgrid.free & (labels == labels[cell])
        if not fits[cell] and fits.any():
            free = np.argwhere(fits)
            r, c = free[np.argmin(np.hypot(*(free - np.array(cell)).T))]
            cell = (int(r), int(c))
        return cell, (float(xy[0]), float(xy[1]))

    def _check_goal_cell(self, cell: tuple[int, int]) -> None:
        assert self.grid is not None
        if not self.grid.free[cell]:
            raise InputError(f"goal X,Y = {cell[1]},{cell[0]} lies in an obstacle or unknown cell")

    def _accept_goal(self, goal: pl.Goal, *, in_flight: bool) -> bool:
        """Plan and upload a mission for ``goal``; publish why not when it cannot."""
        assert self.grid is not None and self.planner is not None and self.anchor is not None
        assert self.home is not None and self._link is not None
        goal_d = goal.as_dict()
        try:
            g = goal_cell(goal, self.grid, self.anchor)
            self._check_goal_cell(g)
            start, here_m = self._current_cell(in_flight=in_flight)
            m = self.cfg.mission
            shape = MissionShape(
                m.alt_rel_m, m.speed_m_s, m.end, m.acceptance_radius_m, robot_radius_m=self.planner_radius_m
            )
            plan = plan_mission(
                self.planner, self.grid, self.anchor, start, g, shape=shape, home_geo=self.home,
                clearance=self._clearance, edge_clearance=self._edge_clearance,
                first_waypoint_m=here_m if in_flight else None,
            )  # fmt: skip
        except (InputError, NoPathError) as exc:
            reason = exc.reason if isinstance(exc, NoPathError) else str(exc)
            self._event("goal_refused", f"goal {goal.describe()} refused: {reason}", goal=goal_d)
            self._goal_failure = 3
            return False
        self._event(
            "goal_accepted", f"goal {goal.describe()} (cell {g[1]},{g[0]}): {plan.summary()}", goal=goal_d
        )
        log.info("simplified %d path points to %d waypoints", len(plan.path_rc), len(plan.waypoints_rc))
        client = self._mission_client()
        t0 = time.perf_counter()
        try:
            client.upload(plan.items)
            client.verify(plan.items)
        except (MissionError, LinkError) as exc:
            self._event("upload_failed", f"mission upload failed: {exc}", goal=goal_d)
            self._goal_failure = 1  # a vehicle or link fault, not a goal without a path
            return False
        plan.timings_ms["upload"] = (time.perf_counter() - t0) * 1e3
        self.plan, self.mission = plan, plan.items
        self.plan_id += 1
        self._publish_plan(plan)
        self._event(
            "upload_done",
            f"mission of {len(plan.items)} items uploaded and checked in {plan.timings_ms['upload']:.0f} ms "
            f"({client.last_upload_retries} retries)",
            items=len(plan.items),
        )
        return True

    def _mission_client(self) -> MissionClient:
        assert self._link is not None
        m = self.cfg.mavlink
        return MissionClient(self._link, MissionProtocolTiming(m.mission_timeout_s, m.mission_retries))

    def _fly(self, stop: threading.Event) -> int | None:
        """GUIDED → arm → take off → AUTO. None on success, else an exit code."""
        v = self._vehicle
        assert v is not None
        m = self.cfg.mission
        try:
            v.set_mode(GUIDED)
            v.arm()
            self._flight_t0 = (time.monotonic(), v.state.t_boot_s, v.state.distance_m)
            v.takeoff(m.alt_rel_m, timeout_s=m.takeoff_timeout_s)
            self._event("takeoff", f"took off to {m.alt_rel_m:g} m")
            # the take-off, the speed and a first waypoint at the vehicle's cell are reached at once,
            # often before start_mission's acknowledgements: the supervision reports them from here
            self._reached_from = len(v.reached)
            v.start_mission()
        except LinkError as exc:
            self._event("fault", f"could not start the flight: {exc}")
            return 1
        return None

    def _resume(self) -> None:
        try:
            self.mission = self._mission_client().download()
        except (MissionError, LinkError) as exc:
            self._event("fault", f"restarted in flight, but the mission could not be read: {exc}")
            self.mission = None
            return
        assert self._vehicle is not None
        self._flight_t0 = (time.monotonic(), self._vehicle.state.t_boot_s, self._vehicle.state.distance_m)
        self._event(
            "mission_resumed",
            f"vehicle armed in {mode_name(self._vehicle.state.custom_mode)}: supervising its mission of "
            f"{len(self.mission)} items from item {self._vehicle.state.mission_seq}",
            items=len(self.mission),
        )

    def _supervise_loop(self, stop: threading.Event) -> int:
        """Follow the mission until it ends; replan on new goals; ride out link losses."""
        v, link = self._vehicle, self._link
        assert v is not None and link is not None
        if self.mission is None:
            return 1
        n = len(self.mission)
        ends_landed = self.mission[-1].command in _LANDING_COMMANDS
        deadline = time.monotonic() + self.cfg.mission.mission_timeout_s
        seen = len(v.reached) if self._reached_from is None else self._reached_from
        self._reached_from = None
        connected = True
        last_mode = v.state.custom_mode
        disarmed_at: float | None = None
        while not stop.is_set():
            if time.monotonic() > deadline:
                self._event("fault", "the mission took longer than mission_timeout_s")
                return 1
            new = v.reached_since(seen)
            seen += len(new)
            for seq in new:
                self._event("waypoint_reached", f"item {seq} of {n - 1} reached", seq=seq)
            h = link.health()
            if connected and not h.connected:
                connected = False
                self._event("link_lost", "no heartbeat from the vehicle: waiting for the link")
            elif not connected and h.connected:
                connected = True
                self._event("link_restored", "heartbeat back: supervising on")
                self._check_mission_kept()
            if connected:
                s = v.state
                reached_end = s.last_reached >= n - 1 or s.mission_state == _MISSION_COMPLETE
                if reached_end and (not ends_landed or not s.armed):
                    self._mission_done()
                    return 0
                if s.custom_mode != last_mode:  # a failsafe (or another ground station) took over
                    if last_mode == AUTO and s.armed:
                        self._event(
                            "fault",
                            f"the vehicle left AUTO for {mode_name(s.custom_mode)} at item {s.mission_seq} "
                            f"of {n - 1} (its failsafe or another ground station): supervising on",
                        )
                    last_mode = s.custom_mode
                if s.armed or reached_end:
                    disarmed_at = None
                elif disarmed_at is None:
                    disarmed_at = time.monotonic()
                elif time.monotonic() - disarmed_at > _DISARMED_GRACE_S:  # it will not fly on by itself
                    self._event(
                        "fault",
                        f"the vehicle disarmed in {mode_name(s.custom_mode)} before its mission ended "
                        f"(item {s.mission_seq} of {n - 1})",
                    )
                    return 1
            try:
                g = self.goals.get(timeout=0.05)
            except queue.Empty:
                continue
            if v.airborne and self._accept_goal(g, in_flight=True):
                try:
                    v.start_mission(first_waypoint_seq())
                except LinkError as exc:
                    self._event("fault", f"could not start the new mission: {exc}")
                    return 1
                n = len(self.mission)
                ends_landed = self.mission[-1].command in _LANDING_COMMANDS
                v.state.last_reached = -1
                v.state.mission_state = 0
            elif not v.airborne:
                self.goals.put(g)  # landed meanwhile: the serve loop flies it
                time.sleep(0.05)
        return 0

    def _check_mission_kept(self) -> None:
        if self.mission is None:
            return
        try:
            self._mission_client().verify(self.mission)
        except (MissionError, LinkError) as exc:
            self._event("fault", f"after the link came back: {exc}")

    def _mission_done(self) -> None:
        v = self._vehicle
        assert v is not None
        t0, tv0, d0 = self._flight_t0
        wall_s = time.monotonic() - t0
        flight_s = v.state.t_boot_s - tv0  # the vehicle's clock: the flight's own time at any speedup
        dist = v.state.distance_m - d0
        self.summary = {"flight_time_s": flight_s, "flight_time_wall_s": wall_s, "distance_m": dist}
        self._event(
            "mission_done",
            f"mission complete: {dist:.1f} m flown in {flight_s:.1f} s ({wall_s:.1f} s of wall clock)",
            flight_time_s=flight_s,
            flight_time_wall_s=wall_s,
            distance_m=dist,
        )

    def _shutdown(self, stop: threading.Event) -> None:
        v = self._vehicle
        if stop.is_set() and v is not None and v.airborne:
            try:
                v.set_mode(LOITER)
                self._event("stopped", "stopped: the vehicle holds in LOITER")
            except SkelNavError as exc:
                self._event("fault", f"stopped, but LOITER was not accepted: {exc}")
        else:
            self._event("stopped", "companion stopped")
        if self._bridge is not None:
            self._bridge.close()
        if self._link is not None:
            self._link.close()
        if self._session is not None:
            try:
                self._session.close()
            except Exception as exc:  # noqa: BLE001 - closing must not raise past the summary
                log.warning("closing Zenoh: %s", exc)
            self._session = None

    # -- Zenoh payloads ------------------------------------------------------------------------------------
    def _event(self, kind: str, message: str, **extra: Any) -> None:
        if kind not in pl.EVENT_KINDS:  # a kind the docs and ground tools do not know is a bug here
            raise ValueError(f"unknown event kind {kind!r}")
        level = (
            logging.WARNING
            if kind in ("goal_refused", "upload_failed", "fault", "link_lost")
            else logging.INFO
        )
        log.log(level, "%s", message)
        pub = self._pubs.get("events")
        if pub is not None:
            body = {"kind": kind, "message": message, "t_wall_s": time.time(), **extra}
            pub.put(pl.encode(pl.EVENT_SCHEMA, self.keys.vehicle_id, body))

    def _put(self, name: str, data: bytes) -> None:
        self._latest[name] = data
        pub = self._pubs.get(name)
        if pub is not None:
            pub.put(data)

    def _publish_map(self) -> None:
        import cv2

        g = self.grid
        assert g is not None and self.anchor is not None
        img = np.where(g.free, 255, 0).astype(np.uint8)
        if g.unknown is not None:
            img[np.asarray(g.unknown, dtype=bool)] = 127
        ok, png = cv2.imencode(".png", img)
        body = {
            "map_id": map_id(g),
            "name": self.cfg.map.file.name,
            "width_px": g.shape[1],
            "height_px": g.shape[0],
            "resolution_m": g.resolution_m,
            "origin_m": list(g.origin_m),
            "anchor": self.anchor.as_dict(),
            "image_png_b64": base64.b64encode(png.tobytes()).decode("ascii") if ok else None,
        }
        self._put("map", pl.encode(pl.MAP_SCHEMA, self.keys.vehicle_id, body))

    def _publish_plan(self, plan: MissionPlan) -> None:
        assert self.grid is not None and self.planner is not None
        rm = self.planner.roadmap
        model = self.cfg.planner.model
        body = {
            "plan_id": self.plan_id,
            "map_id": map_id(self.grid),
            "method": self.planner.name,
            "model": None if self.planner.name != "skelunet" else (model.name if model else "skelunet.onnx"),
            "start_px": [plan.start_rc[1], plan.start_rc[0]],
            "goal_px": [plan.goal_rc[1], plan.goal_rc[0]],
            "path_px": np.rint(plan.path_rc[:, ::-1]).astype(int).tolist(),
            "path_m": np.round(plan.path_m, 4).tolist(),
            "path_geo": np.round(plan.path_geo, 8).tolist(),
            "waypoints_px": np.rint(plan.waypoints_rc[:, ::-1]).astype(int).tolist(),
            "waypoints_m": np.round(plan.waypoints_m, 4).tolist(),
            "waypoints_geo": np.round(plan.waypoints_geo, 8).tolist(),
            "length_m": round(plan.length_m, 4),
            "alt_rel_m": self.cfg.mission.alt_rel_m,
            "speed_m_s": self.cfg.mission.speed_m_s,
            "roadmap": {
                "vertices": 0 if rm is None else rm.vertex_count,
                "edges": 0 if rm is None else rm.edge_count,
                "method_id": self.planner.method_id,
            },
            "timings_ms": {k: round(v, 3) for k, v in {**self.timings_ms, **plan.timings_ms}.items()},
        }
        self._put("plan", pl.encode(pl.PLAN_SCHEMA, self.keys.vehicle_id, body))


def _roadmap_size(planner: Planner) -> str:
    rm = planner.roadmap
    return (
        "(grid search, no roadmap)" if rm is None else f"of {rm.vertex_count} vertices, {rm.edge_count} edges"
    )
