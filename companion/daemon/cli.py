"""``run``, ``fly`` and ``upload``: the companion daemon and the plan-and-upload command.

* ``python -m companion run --config configs/companion.toml [--once]``: the daemon (goals from the config
  and from Zenoh; ``--once`` exits after the first mission).
* ``python -m companion fly --config FILE --goal X,Y | --goal-m X,Y | --goal-geo LAT,LON``: one mission to
  that goal, then exit.
* ``python -m companion upload --map FILE --start X,Y --goal X,Y --mavlink URL``: plan and upload only (or
  ``--dry-run FILE.waypoints`` to write a QGC WPL 110 file instead).

Exit codes (through ``companion.cli``): 0 done, 2 bad input (refused before the vehicle is touched), 3 no
path, 1 a vehicle or link fault.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np

from companion.bridge.payloads import Goal
from companion.cli_plan import parse_point
from companion.daemon.config import DEFAULT_CONFIG, CompanionConfig, PlannerConfig, load_config
from companion.daemon.daemon import Daemon
from companion.daemon.planning import MissionShape, plan_mission
from companion.errors import InputError
from companion.maps.io import load_map
from companion.mavlink.geodesy import MapAnchor
from companion.mavlink.link import MavLink, load_signing_key
from companion.mavlink.mission_client import MissionClient, MissionProtocolTiming
from companion.mavlink.mission_items import END_ACTIONS
from companion.mavlink.vehicle import Vehicle
from companion.mavlink.wpl import write_wpl
from companion.roadmap.planners import METHODS, PlannerOptions, make_planner

__all__ = ["add_commands", "parse_goal_args", "parse_anchor", "parse_home"]

_RADIUS_HELP = (
    "plan for a disc of this radius, m (default: half the vehicle's span in configs/vehicle.toml plus "
    f"the {PlannerConfig.tracking_margin_m} m tracking margin)"
)


def _stop_on_signals() -> threading.Event:
    stop = threading.Event()
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
    return stop


def _logging(level: str) -> None:
    logging.basicConfig(level=level.upper(), format="companion: %(message)s", stream=sys.stderr, force=True)


def parse_goal_args(args: argparse.Namespace) -> Goal | None:
    given = [(n, getattr(args, n)) for n in ("goal", "goal_m", "goal_geo") if getattr(args, n, None)]
    if len(given) > 1:
        raise InputError("give at most one of --goal, --goal-m, --goal-geo")
    if not given:
        return None
    name, text = given[0]
    pair = parse_point(text, "--" + name.replace("_", "-"))
    try:
        return Goal(**{{"goal": "px", "goal_m": "m", "goal_geo": "geo"}[name]: pair})
    except ValueError as exc:
        raise InputError(str(exc)) from None


def _latlon_and(text: str, flag: str, third: str) -> tuple[float, float, float]:
    """``LAT,LON[,X]`` → (lat, lon, X or 0); InputError naming ``flag``."""
    parts = text.split(",")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        vals = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"{flag} must be LAT,LON[,{third}], got {text!r}") from None
    if not (abs(vals[0]) < 90 and abs(vals[1]) <= 180) or not all(np.isfinite(vals)):
        raise InputError(f"{flag} out of range: {text!r}")
    return vals[0], vals[1], vals[2] if len(vals) == 3 else 0.0


def parse_anchor(text: str) -> tuple[float, float, float]:
    """``LAT,LON[,HEADING_DEG]`` → (lat, lon, heading, default 0)."""
    return _latlon_and(text, "--anchor", "HEADING_DEG")


def parse_home(text: str) -> tuple[float, float, float]:
    """``LAT,LON[,ALT_M]`` → (lat, lon, alt above mean sea level, default 0)."""
    return _latlon_and(text, "--home", "ALT_M")


def _overrides(cfg: CompanionConfig, args: argparse.Namespace) -> CompanionConfig:
    """The command line's --mavlink, --vehicle-id and Zenoh flags over the config file's."""
    try:
        if args.mavlink is not None:
            cfg = replace(cfg, mavlink=replace(cfg.mavlink, url=args.mavlink))
        if args.vehicle_id is not None:
            cfg = replace(cfg, vehicle_id=args.vehicle_id)
        z = cfg.zenoh
        if args.zenoh_config is not None:
            z = replace(z, config_file=args.zenoh_config)
        if args.zenoh_connect is not None or args.zenoh_listen is not None:
            z = replace(
                z,
                connect=tuple(args.zenoh_connect or ()),
                listen=tuple(args.zenoh_listen or ()),
                mode=args.zenoh_mode or z.mode,
            )
        elif args.zenoh_mode is not None:
            z = replace(z, mode=args.zenoh_mode)
        if args.robot_radius_m is not None:
            cfg = replace(cfg, planner=replace(cfg.planner, robot_radius_m=args.robot_radius_m))
        return replace(cfg, zenoh=z)
    except ValueError as exc:
        raise InputError(str(exc)) from None


def _cmd_run(args: argparse.Namespace) -> int:
    _logging(args.log_level)
    cfg = _overrides(load_config(args.config), args)
    goal = parse_goal_args(args)
    once = bool(getattr(args, "once", False)) or args.command == "fly"
    if args.command == "fly" and goal is None and cfg.mission.goal is None:
        raise InputError(
            "fly needs a goal: --goal X,Y, --goal-m X,Y or --goal-geo LAT,LON (or one in the config)"
        )
    return Daemon(cfg, once=once).run(_stop_on_signals(), goal=goal)


def _cmd_upload(args: argparse.Namespace) -> int:
    _logging(args.log_level)
    if args.mavlink is None and args.dry_run is None:
        raise InputError("give --mavlink URL (upload to a vehicle) or --dry-run FILE (write the mission)")
    if args.dry_run is not None and args.mavlink is None and args.anchor is None and args.home is None:
        raise InputError(
            "--dry-run without a vehicle needs --home LAT,LON[,ALT_M] or --anchor LAT,LON[,HEADING_DEG]"
        )
    try:
        timing = MissionProtocolTiming(args.mission_timeout_s, args.mission_retries)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    grid = load_map(Path(args.map), invert=args.invert, resolution_m=args.resolution_m)
    start = grid.px_to_cell(*parse_point(args.start, "--start"))
    goal = grid.px_to_cell(*parse_point(args.goal, "--goal"))
    if args.robot_radius_m is None:  # the vehicle's own size, as the daemon plans (PlannerConfig)
        radius_m = PlannerConfig().radius_m()
    else:
        radius_m = args.robot_radius_m
    model = None if args.model is None else Path(args.model)
    planner = make_planner(
        args.method,
        PlannerOptions(
            k=args.k, skelunet_model=model, robot_radius_m=radius_m, clearance_weight=args.clearance_weight
        ),
    )
    planner.prepare(grid)
    shape = MissionShape(
        args.alt_m, args.speed_m_s, args.end, args.acceptance_radius_m, robot_radius_m=radius_m
    )
    anchor_arg = None if args.anchor is None else parse_anchor(args.anchor)
    link = None
    home: tuple[float, float, float] | None = None
    try:
        if args.mavlink is not None:
            key = None if args.signing_key is None else load_signing_key(Path(args.signing_key))
            link = MavLink(args.mavlink, baud=args.baud, signing_key=key)
            link.wait_heartbeat(args.timeout_s)
            home = Vehicle(link).home(args.timeout_s).as_tuple()
        elif args.home is not None:
            home = parse_home(args.home)
        if anchor_arg is not None:
            anchor = MapAnchor(anchor_arg[0], anchor_arg[1], 0.0, anchor_arg[2], (0.0, 0.0))
            if home is None:
                here = anchor.map_to_geodetic(
                    grid.px_to_world(np.array([[start[1], start[0]]], dtype=float))
                )[0]
                home = (float(here[0]), float(here[1]), 0.0)
            anchor = replace(anchor, alt_msl_m=home[2])
        else:
            assert home is not None  # a vehicle or --home gave it (checked above)
            start_m = grid.px_to_world(np.array([[start[1], start[0]]], dtype=float))[0]
            anchor = MapAnchor(home[0], home[1], home[2], 0.0, (float(start_m[0]), float(start_m[1])))
        plan = plan_mission(planner, grid, anchor, start, goal, shape=shape, home_geo=home)
        print(f"{planner.name}: {plan.summary()}")
        if args.dry_run is not None:
            write_wpl(args.dry_run, plan.items)
            print(f"wrote {len(plan.items)} items to {args.dry_run} (QGC WPL 110, home at seq 0)")
            return 0
        assert link is not None
        client = MissionClient(link, timing)
        client.upload(plan.items)
        client.verify(plan.items)
        print(f"uploaded and checked {len(plan.items)} items ({client.last_upload_retries} retries)")
        return 0
    finally:
        if link is not None:
            link.close()


def add_commands(sub: argparse._SubParsersAction) -> None:
    for name, help_text in (
        ("run", "the companion daemon: plan, upload and fly missions, telemetry on Zenoh"),
        ("fly", "fly one mission to a goal, then exit"),
    ):
        p = sub.add_parser(name, help=help_text)
        p.add_argument(
            "--config",
            type=Path,
            default=DEFAULT_CONFIG,
            help=f"companion TOML (default {DEFAULT_CONFIG.name})",
        )
        p.add_argument("--goal", help="goal X,Y in map image cells (replaces the config's)")
        p.add_argument("--goal-m", help="goal x,y in map-frame metres")
        p.add_argument("--goal-geo", help="goal LAT,LON in degrees")
        if name == "run":
            p.add_argument("--once", action="store_true", help="exit after the first mission ends")
        p.add_argument("--mavlink", help="pymavlink URL (replaces the config's [mavlink] url)")
        p.add_argument("--vehicle-id", help="the id in the Zenoh keys (replaces the config's)")
        p.add_argument("--zenoh-connect", action="append", metavar="ENDPOINT",
                       help="Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable; replaces the "
                       "config's endpoints)")  # fmt: skip
        p.add_argument(
            "--zenoh-listen", action="append", metavar="ENDPOINT", help="Zenoh endpoint to listen on"
        )
        p.add_argument("--zenoh-mode", choices=("peer", "client", "router"), help="Zenoh session mode")
        p.add_argument("--zenoh-config", type=Path, metavar="FILE.json5", help="a Zenoh JSON5 config file")
        p.add_argument("--robot-radius-m", type=float, help=_RADIUS_HELP + " (replaces the config's)")
        p.add_argument("--log-level", default="info", choices=("debug", "info", "warning", "error"))
        p.set_defaults(func=_cmd_run)
    p = sub.add_parser(
        "upload", help="plan a path and upload it as a MAVLink mission (or write a .waypoints file)"
    )
    p.add_argument("--map", required=True, help="map file (PNG/BMP, ROS YAML, MovingAI .map, .npy)")
    p.add_argument("--start", required=True, help="start X,Y in image cells: placed at the vehicle's home")
    p.add_argument("--goal", required=True, help="goal X,Y in image cells")
    p.add_argument("--mavlink", help="pymavlink URL: udpin:HOST:PORT, tcp:HOST:PORT, or a serial device")
    p.add_argument("--baud", type=int, default=57600, help="serial baud rate")
    p.add_argument("--signing-key", help="MAVLink 2 signing key file")
    p.add_argument(
        "--anchor",
        help="LAT,LON[,HEADING_DEG]: the map's bottom-left corner on the globe and its +y axis' bearing",
    )
    p.add_argument("--home", help="LAT,LON[,ALT_M]: the vehicle's home for --dry-run without a vehicle")
    p.add_argument("--method", choices=METHODS, default="skelunet")
    p.add_argument("--model", help="skelunet: another exported SkelUnet .onnx")
    p.add_argument("--k", type=int, default=PlannerOptions.k)
    p.add_argument("--robot-radius-m", type=float, help=_RADIUS_HELP)
    p.add_argument(
        "--clearance-weight", type=float, default=PlannerOptions.clearance_weight,
        help="trade length for clearance (0: shortest on the roadmap; see docs/safe_flight.md)",
    )  # fmt: skip
    p.add_argument("--invert", action="store_true", help="image maps: dark = obstacle")
    p.add_argument("--resolution-m", type=float, default=None, help="image maps: metres per cell")
    p.add_argument("--alt-m", type=float, default=2.0, help="flight altitude above home, m")
    p.add_argument("--speed-m-s", type=float, default=1.0, help="cruise speed, m/s")
    p.add_argument("--end", choices=END_ACTIONS, default="land", help="what ends the mission")
    p.add_argument("--acceptance-radius-m", type=float, default=0.0, help="waypoint radius (0: autopilot's)")
    p.add_argument("--timeout-s", type=float, default=30.0, help="wait for heartbeat and home, s")
    p.add_argument(
        "--mission-timeout-s",
        type=float,
        default=MissionProtocolTiming.timeout_s,
        help="mission protocol wait per step, s (default %(default)s)",
    )
    p.add_argument("--mission-retries", type=int, default=MissionProtocolTiming.retries,
                   help="mission protocol retries per step (default %(default)s)")  # fmt: skip
    p.add_argument(
        "--dry-run", type=Path, help="write the mission to this QGC WPL 110 file instead of uploading"
    )
    p.add_argument("--log-level", default="warning", choices=("debug", "info", "warning", "error"))
    p.set_defaults(func=_cmd_upload)
