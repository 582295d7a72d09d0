"""``python -m ground_tools analyze run.mcap``: judge a recorded flight.

From the raw ``skelnav/...`` channels of a recording (read with the ``mcap`` package's reader) it rebuilds

* the map: the latest ``skelnav.map`` payload as an :class:`~companion.maps.grid.OccupancyGrid` (its PNG,
  ``resolution_m`` and ``origin_m``; unknown cells are not free);
* the planned path: the latest ``skelnav.plan`` (``path_px`` cells, ``path_m`` metres);
* the flown trajectory: ``skelnav.pose`` ``pos_map_m`` while the vehicle flies, i.e. armed (the latest
  ``skelnav.status`` before the pose) and ``alt_rel_m`` > :data:`~ground_tools.foxglove.AIRBORNE_ALT_M`
  (0.5 m: take-off and landing are left out). A recording without any status uses the altitude alone.

and reports the navigation metrics (``paper`` and ``barn`` definitions) of the planned path and of the flown
one (its samples as whole cells, consecutive repeats dropped), the cross-track error (RMS, max) of the
flight against the plan, footprint collisions and near-collisions (flown and planned), flight time
(vehicle clock ``t_boot_s`` of the first and last flying pose) and horizontal distance flown (map frame).
``--plot out.png`` draws the paper's Figure 1 (:func:`ground_tools.plot.plot_figure1`).
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from companion.bridge.payloads import (
    EVENT_SCHEMA,
    MAP_SCHEMA,
    PLAN_SCHEMA,
    POSE_SCHEMA,
    STATUS_SCHEMA,
    PayloadError,
    decode,
)
from companion.errors import InputError
from companion.maps.grid import OccupancyGrid
from ground_tools.collision import CollisionReport, FootprintOptions, footprint_collisions
from ground_tools.foxglove import AIRBORNE_ALT_M, is_flying, map_image
from ground_tools.metrics import DEFINITIONS, navigation_metrics
from ground_tools.tracking import tracking_error

__all__ = [
    "ANALYSIS_SCHEMA",
    "AnalyzeOptions",
    "Recording",
    "add_commands",
    "analyze",
    "grid_from_map_payload",
    "path_cells",
    "read_recording",
    "run",
]

#: ``schema`` of the ``analyze --json`` document (with ``version`` 1).
ANALYSIS_SCHEMA = "skelnav.ground.analysis"
_SCHEMAS = (MAP_SCHEMA, PLAN_SCHEMA, POSE_SCHEMA, STATUS_SCHEMA, EVENT_SCHEMA)


def grid_from_map_payload(payload: dict[str, Any]) -> OccupancyGrid:
    """A ``skelnav.map`` payload → OccupancyGrid (255 free, 0 occupied, 127 unknown, row 0 at the top)."""
    img = map_image(payload)
    try:
        res = float(payload["resolution_m"])
        origin = payload.get("origin_m") or (0.0, 0.0)
        origin_m = (float(origin[0]), float(origin[1]))
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise PayloadError(f"skelnav.map resolution_m/origin_m unusable: {exc!r}") from None
    free = img >= 192
    unknown = (img >= 64) & ~free
    try:
        return OccupancyGrid(free=free, resolution_m=res, origin_m=origin_m, unknown=unknown)
    except InputError as exc:
        raise PayloadError(f"skelnav.map: {exc}") from None


@dataclass
class Recording:
    """What one vehicle's raw channels hold, in log-time order.

    Attributes
    ----------
    vehicle_id : str
    map_payload, plan_payload : dict or None
        The latest ``skelnav.map`` and ``skelnav.plan``.
    flown_xy_m : ndarray of float, shape (N, 2)
        Map-frame positions of the flying poses (see the module docstring).
    flown_t_s : ndarray of float, shape (N,)
        Their vehicle time ``t_boot_s`` (receive time where that is null), s.
    n_poses : int
        All pose samples of the vehicle.
    had_status : bool
        Whether any ``skelnav.status`` was recorded (else flying = altitude alone).
    events : list of dict
        The ``skelnav.event`` payloads.
    """

    vehicle_id: str
    map_payload: dict[str, Any] | None = None
    plan_payload: dict[str, Any] | None = None
    flown_xy_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    flown_t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    n_poses: int = 0
    had_status: bool = False
    events: list[dict[str, Any]] = field(default_factory=list)


def read_recording(path: str | Path, *, vehicle_id: str | None = None) -> Recording:
    """Read the raw SkelNav channels of an MCAP recording; InputError for a missing or unreadable file, no
    SkelNav data, or several vehicles without ``vehicle_id``."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    p = Path(path)
    per_vehicle: dict[str, list[tuple[int, dict[str, Any]]]] = {}
    try:
        with p.open("rb") as f:
            for schema, _channel, message in make_reader(f).iter_messages(log_time_order=True):
                if schema is None or schema.name not in _SCHEMAS:
                    continue
                try:
                    obj = decode(message.data, schema.name)
                except PayloadError:
                    continue  # another version or a broken sample: not this reader's
                per_vehicle.setdefault(str(obj.get("vehicle_id")), []).append((message.log_time, obj))
    except OSError as exc:
        raise InputError(f"cannot read recording {str(p)!r}: {exc.strerror or exc}") from None
    except (McapError, ValueError, EOFError) as exc:
        raise InputError(f"{str(p)!r} is not a readable MCAP recording: {exc}") from None
    if not per_vehicle:
        raise InputError(f"{str(p)!r} holds no SkelNav payloads (skelnav/<vehicle>/... channels)")
    if vehicle_id is None:
        if len(per_vehicle) > 1:
            raise InputError(
                f"{str(p)!r} holds vehicles {', '.join(sorted(per_vehicle))}: pick one with --vehicle"
            )
        vehicle_id = next(iter(per_vehicle))
    if vehicle_id not in per_vehicle:
        raise InputError(
            f"no vehicle {vehicle_id!r} in {str(p)!r} (it holds {', '.join(sorted(per_vehicle))})"
        )
    return _fold(vehicle_id, per_vehicle[vehicle_id])


def _fold(vehicle_id: str, items: list[tuple[int, dict[str, Any]]]) -> Recording:
    rec = Recording(vehicle_id=vehicle_id)
    had_status = any(obj["schema"] == STATUS_SCHEMA for _, obj in items)
    armed: bool | None = None if had_status else True
    xy: list[tuple[float, float]] = []
    ts: list[float] = []
    for log_ns, obj in items:
        schema = obj["schema"]
        if schema == MAP_SCHEMA:
            rec.map_payload = obj
        elif schema == PLAN_SCHEMA:
            rec.plan_payload = obj
        elif schema == STATUS_SCHEMA:
            armed = obj.get("armed")
        elif schema == EVENT_SCHEMA:
            rec.events.append(obj)
        elif schema == POSE_SCHEMA:
            rec.n_poses += 1
            pos = obj.get("pos_map_m")
            if is_flying(armed, obj.get("alt_rel_m")) and pos is not None and None not in pos:
                xy.append((float(pos[0]), float(pos[1])))
                t = obj.get("t_boot_s")
                ts.append(float(t) if t is not None else log_ns / 1e9)
    rec.had_status = had_status
    rec.flown_xy_m = np.asarray(xy, float).reshape(-1, 2)
    rec.flown_t_s = np.asarray(ts, float)
    return rec


def path_cells(grid: OccupancyGrid, px: np.ndarray) -> np.ndarray:
    """Image points (N, 2) (x = column, y = row) → int (M, 2) whole cells on the map, consecutive repeats
    dropped (points beyond the edge are clamped onto the edge cells)."""
    rows, cols = grid.shape
    cells = np.rint(np.asarray(px, float).reshape(-1, 2)).astype(np.int64)
    cells[:, 0] = np.clip(cells[:, 0], 0, cols - 1)
    cells[:, 1] = np.clip(cells[:, 1], 0, rows - 1)
    if len(cells) > 1:
        keep = np.concatenate([[True], np.any(np.diff(cells, axis=0) != 0, axis=1)])
        cells = cells[keep]
    return cells


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _metrics(grid: OccupancyGrid, cells: np.ndarray) -> dict[str, dict[str, float | None]]:
    return {d: {k: _finite(v) for k, v in navigation_metrics(grid, cells, d).items()} for d in DEFINITIONS}


def _collisions(grid: OccupancyGrid, xy_m: np.ndarray, opts: FootprintOptions) -> CollisionReport | None:
    return footprint_collisions(grid, xy_m, opts) if len(xy_m) else None


def _plan_xy_m(grid: OccupancyGrid, plan: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """(path_px (N, 2), path_m (N, 2)); either is derived from the other when missing."""
    px = np.asarray(plan.get("path_px") or [], float).reshape(-1, 2)
    m = np.asarray(plan.get("path_m") or [], float).reshape(-1, 2)
    if len(m) == 0 and len(px):
        m = grid.px_to_world(px)
    if len(px) == 0 and len(m):
        px = grid.world_to_px(m)
    return px, m


def analyze(
    rec: Recording, *, robot_radius_m: float | None = None, near_margin_m: float | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The report (a JSON-able dict) and the arrays the plot needs (``grid``, ``planned_xy_m``,
    ``flown_xy_m``, ``flown_collisions``, ``planned_collisions``); InputError without a map."""
    if rec.map_payload is None:
        raise InputError(f"the recording holds no skelnav.map for vehicle {rec.vehicle_id!r}")
    try:
        grid = grid_from_map_payload(rec.map_payload)
    except PayloadError as exc:
        raise InputError(f"the recorded map is unusable: {exc}") from None
    fopts = (
        FootprintOptions(radius_m=robot_radius_m)
        if near_margin_m is None
        else FootprintOptions(radius_m=robot_radius_m, near_margin_m=near_margin_m)
    )
    report: dict[str, Any] = {
        "schema": ANALYSIS_SCHEMA,
        "version": 1,
        "vehicle_id": rec.vehicle_id,
        "map": {
            k: rec.map_payload.get(k)
            for k in ("name", "map_id", "width_px", "height_px", "resolution_m", "origin_m")
        },
        "flying_rule": f"armed and alt_rel_m > {AIRBORNE_ALT_M} m"
        + ("" if rec.had_status else " (no status recorded: altitude only)"),
    }
    planned_px = planned_m = np.zeros((0, 2))
    plan = rec.plan_payload
    if plan is not None:
        planned_px, planned_m = _plan_xy_m(grid, plan)
        report["plan"] = {
            "plan_id": plan.get("plan_id"),
            "method": plan.get("method"),
            "n_vertices": int(len(planned_px)),
            "length_m": plan.get("length_m"),
            "alt_rel_m": plan.get("alt_rel_m"),
        }
    else:
        report["plan"] = None
    flown = rec.flown_xy_m
    steps = np.linalg.norm(np.diff(flown, axis=0), axis=1) if len(flown) > 1 else np.zeros(0)
    report["flight"] = {
        "n_poses": rec.n_poses,
        "n_flying": int(len(flown)),
        "flight_time_s": float(rec.flown_t_s[-1] - rec.flown_t_s[0]) if len(flown) > 1 else 0.0,
        "distance_flown_m": float(steps.sum()),
    }
    done = [e for e in rec.events if e.get("kind") == "mission_done"]
    if done:
        report["flight"]["daemon_mission_done"] = {
            k: done[-1].get(k) for k in ("flight_time_s", "distance_m")
        }
    report["events"] = {}
    for e in rec.events:
        report["events"][str(e.get("kind"))] = report["events"].get(str(e.get("kind")), 0) + 1
    metrics: dict[str, Any] = {"units": "cells"}
    if len(planned_px):
        metrics["planned"] = _metrics(grid, path_cells(grid, planned_px))
    if len(flown):
        flown_cells = path_cells(grid, grid.world_to_px(flown))
        metrics["flown"] = _metrics(grid, flown_cells)
        metrics["flown"]["n_cells"] = int(len(flown_cells))  # type: ignore[assignment]
    report["metrics"] = metrics
    report["tracking"] = tracking_error(planned_m, flown).summary() if len(planned_m) and len(flown) else None
    flown_col = _collisions(grid, flown, fopts)
    planned_col = _collisions(grid, planned_m, fopts)
    report["collisions"] = {
        "flown": flown_col.summary() if flown_col is not None else None,
        "planned": planned_col.summary() if planned_col is not None else None,
    }
    for part in report["collisions"].values():
        if part is not None:
            part["min_clearance_m"] = _finite(float(part["min_clearance_m"]))
    extras = {
        "grid": grid,
        "planned_xy_m": planned_m,
        "flown_xy_m": flown,
        "flown_collisions": flown_col,
        "planned_collisions": planned_col,
    }
    return report, extras


# -- command line ----------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class AnalyzeOptions:
    """One ``analyze`` run.

    Attributes
    ----------
    recording : Path
        The MCAP file (``record``'s output).
    json_out : bool
        Print one JSON document instead of text.
    plot : Path or None
        Also draw the paper's Figure 1 there.
    robot_radius_m : float or None
        Footprint radius for collisions; None: half the vehicle's span from ``configs/vehicle.toml``.
    near_margin_m : float or None
        Near-collision margin beyond the radius; None: ``collision.DEFAULT_NEAR_MARGIN_M``.
    vehicle_id : str or None
        Which vehicle, when the recording holds several.
    """

    recording: Path
    json_out: bool = False
    plot: Path | None = None
    robot_radius_m: float | None = None
    near_margin_m: float | None = None
    vehicle_id: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "recording", Path(self.recording))
        for name in ("robot_radius_m", "near_margin_m"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and (v > 0 if name == "robot_radius_m" else v >= 0)):
                raise InputError(
                    f"--{name.replace('_', '-')[:-2]} must be a positive number of metres, got {v!r}"
                )
        if self.plot is not None:
            plot = Path(self.plot)
            if not plot.parent.is_dir():
                raise InputError(f"--plot folder does not exist: {plot.parent}")
            object.__setattr__(self, "plot", plot)


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _text(report: dict[str, Any]) -> str:
    lines = [
        f"vehicle {report['vehicle_id']}, map {_fmt(report['map'].get('name'))} "
        f"({report['map'].get('width_px')}x{report['map'].get('height_px')} cells of "
        f"{_fmt(report['map'].get('resolution_m'))} m)"
    ]
    plan = report["plan"]
    lines.append(
        "plan: none"
        if plan is None
        else f"plan {plan['plan_id']} ({plan['method']}): {plan['n_vertices']} vertices, "
        f"{_fmt(plan['length_m'])} m"
    )
    f = report["flight"]
    lines.append(
        f"flight: {f['n_flying']} of {f['n_poses']} poses flying ({report['flying_rule']}), "
        f"{f['flight_time_s']:.1f} s, {f['distance_flown_m']:.2f} m flown"
    )
    t = report["tracking"]
    if t is not None:
        lines.append(
            f"cross-track error: RMS {t['rms_m']:.3f} m, max {t['max_m']:.3f} m over {t['n_samples']} samples"
        )
    for which, c in report["collisions"].items():
        if c is not None:
            lines.append(
                f"collisions ({which}, radius {c['radius_m']:.3f} m): {c['n_collisions']} samples in "
                f"{c['n_collision_events']} events, {c['n_near']} near (+{c['near_margin_m']:.2f} m), "
                + (
                    f"min clearance {c['min_clearance_m']:.3f} m"
                    if c["min_clearance_m"] is not None
                    else f"clearance > {c['radius_m'] + c['near_margin_m']:.3f} m"
                )
            )
    m = report["metrics"]
    paths = [p for p in ("planned", "flown") if p in m]
    if paths:
        lines.append(
            "navigation metrics (cells): " + "  ".join(f"{p}/{d}" for p in paths for d in DEFINITIONS)
        )
        keys = sorted({k for p in paths for d in DEFINITIONS for k in m[p][d]})
        for k in keys:
            row = "  ".join(f"{_fmt(m[p][d].get(k)):>12}" for p in paths for d in DEFINITIONS)
            lines.append(f"  {k:<28}{row}")
    return "\n".join(lines)


def run(opts: AnalyzeOptions) -> int:
    """Read, analyse, print (and plot); returns the exit code. InputError on bad input."""
    rec = read_recording(opts.recording, vehicle_id=opts.vehicle_id)
    report, extras = analyze(rec, robot_radius_m=opts.robot_radius_m, near_margin_m=opts.near_margin_m)
    report["recording"] = str(opts.recording)
    if opts.plot is not None:
        from ground_tools.plot import plot_figure1

        plot_figure1(
            extras["grid"],
            opts.plot,
            planned_xy_m=extras["planned_xy_m"],
            flown_xy_m=extras["flown_xy_m"],
            collisions=extras["flown_collisions"]
            if len(extras["flown_xy_m"])
            else extras["planned_collisions"],
            title=f"{rec.vehicle_id}: {opts.recording.name}",
        )
        report["plot"] = str(opts.plot)
    if opts.json_out:
        print(json.dumps(report, allow_nan=False))
    else:
        print(_text(report))
        if opts.plot is not None:
            print(f"figure: {opts.plot}")
    return 0


def _handler(ns: argparse.Namespace) -> int:
    return run(
        AnalyzeOptions(
            recording=ns.recording,
            json_out=ns.json,
            plot=ns.plot,
            robot_radius_m=ns.robot_radius_m,
            near_margin_m=ns.near_margin_m,
            vehicle_id=ns.vehicle,
        )
    )


def add_commands(sub: Any) -> None:
    """Register ``analyze`` on argparse subparsers."""
    p = sub.add_parser("analyze", help="metrics, tracking error and collisions of a recorded flight")
    p.add_argument("recording", type=Path, help="an MCAP file written by `record`")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.add_argument("--plot", type=Path, default=None, metavar="OUT.png", help="draw the paper's Figure 1")
    p.add_argument(
        "--robot-radius-m",
        type=float,
        default=None,
        metavar="R",
        help="footprint radius (default: half the vehicle's span, configs/vehicle.toml)",
    )
    p.add_argument(
        "--near-margin-m",
        type=float,
        default=None,
        metavar="M",
        help="near-collision margin beyond the radius (default 0.1)",
    )
    p.add_argument("--vehicle", default=None, help="the vehicle id when the recording holds several")
    p.set_defaults(func=_handler)
