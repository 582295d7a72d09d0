"""``plan``, ``bench plan`` and ``demo`` subcommands."""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from companion.errors import InputError, NoPathError
from companion.maps.grid import OccupancyGrid
from companion.maps.io import load_map
from companion.plot import plot_plans
from companion.roadmap.planners import METHODS, PlannerOptions, PlanResult, make_planner

__all__ = ["add_commands", "PlanConfig", "run_plan", "parse_point"]


def parse_point(text: str, what: str) -> tuple[float, float]:
    """``"X,Y"`` → (x, y) floats; InputError naming ``what`` otherwise."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        x, y = float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(f"{what} must be X,Y (two numbers), got {text!r}") from None
    if not (np.isfinite(x) and np.isfinite(y)):
        raise InputError(f"{what} must be finite, got {text!r}")
    return x, y


@dataclass(frozen=True)
class PlanConfig:
    """One ``plan`` run. Points are image (x = column, y = row) unless given in metres."""

    map_path: Path
    method: str = "skelunet"
    start_px: tuple[float, float] | None = None
    goal_px: tuple[float, float] | None = None
    start_m: tuple[float, float] | None = None
    goal_m: tuple[float, float] | None = None
    invert: bool = False
    resolution_m: float | None = None
    options: PlannerOptions = PlannerOptions()
    json_out: bool = False
    plot: Path | None = None
    roadmap_file: Path | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}")
        if self.options.skelunet_model is not None and self.method != "skelunet":
            raise InputError(f"--model is for --method skelunet, not {self.method!r}")
        for name, px, m in (("start", self.start_px, self.start_m), ("goal", self.goal_px, self.goal_m)):
            if (px is None) == (m is None):
                raise InputError(f"give exactly one of --{name} X,Y and --{name}-m X,Y")


def _cell(
    grid: OccupancyGrid, px: tuple[float, float] | None, m: tuple[float, float] | None, what: str
) -> tuple[int, int]:
    if px is None:
        assert m is not None  # PlanConfig guarantees exactly one of the two
        x_px, y_px = grid.world_to_px(np.array([m]))[0]
        if not grid.contains_px(x_px, y_px):
            raise InputError(f"{what} {m[0]:g},{m[1]:g} m lies outside the map")
        px = (float(x_px), float(y_px))
    try:
        return grid.px_to_cell(*px)
    except InputError as exc:
        raise InputError(f"{what}: {exc}") from None


def run_plan(cfg: PlanConfig) -> tuple[dict, PlanResult | None, int]:
    """Plan one query. Returns (the JSON report, the result or None, the exit code)."""
    t0 = time.perf_counter()

    grid = load_map(cfg.map_path, invert=cfg.invert, resolution_m=cfg.resolution_m)
    t_load = (time.perf_counter() - t0) * 1e3
    start = _cell(grid, cfg.start_px, cfg.start_m, "start")
    goal = _cell(grid, cfg.goal_px, cfg.goal_m, "goal")
    planner = make_planner(cfg.method, cfg.options)
    timings = {"load": t_load, **planner.prepare(grid, roadmap_file=cfg.roadmap_file)}
    report: dict = {"method": cfg.method, "start_px": [start[1], start[0]], "goal_px": [goal[1], goal[0]]}
    roadmap = planner.roadmap
    report["vertices"] = roadmap.vertex_count if roadmap is not None else 0
    report["edges"] = roadmap.edge_count if roadmap is not None else 0
    try:
        result = planner.plan(start, goal)
    except NoPathError as exc:
        report.update(status="no_path", reason=exc.reason, timings_ms=timings)
        _maybe_plot(cfg, grid, roadmap, None, start, goal)
        return report, None, 3
    timings.update(result.timings_ms)
    path_px = np.rint(result.path_rc[:, ::-1]).astype(int)  # vertices are cell centres: integer X,Y
    report.update(
        status="ok",
        path_px=path_px.tolist(),
        path_m=grid.px_to_world(path_px).round(4).tolist(),
        length_px=round(result.length_px, 6),
        length_m=round(result.length_px * grid.resolution_m, 6),
        timings_ms={k: round(v, 4) for k, v in timings.items()},
    )
    if result.smoothed_rc is not None and result.smoothed_length_px is not None:
        report["smoothed_path_px"] = np.rint(result.smoothed_rc[:, ::-1]).astype(int).tolist()
        report["smoothed_length_m"] = round(result.smoothed_length_px * grid.resolution_m, 6)
    _maybe_plot(cfg, grid, roadmap, result, start, goal)
    return report, result, 0


def _maybe_plot(
    cfg: PlanConfig,
    grid: OccupancyGrid,
    roadmap,
    result: PlanResult | None,
    start: tuple[int, int],
    goal: tuple[int, int],
) -> None:
    if cfg.plot is None:
        return

    title = f"{cfg.method}: " + (f"{result.length_px * grid.resolution_m:.2f} m" if result else "no path")
    plot_plans(
        cfg.plot,
        grid,
        [
            {
                "title": title,
                "roadmap": roadmap,
                "path_rc": None if result is None else result.path_rc,
                "smoothed_rc": None if result is None else result.smoothed_rc,
            }
        ],
        start,
        goal,
    )


def _cmd_plan(args: argparse.Namespace) -> int:
    cfg = PlanConfig(
        map_path=Path(args.map),
        method=args.method,
        start_px=None if args.start is None else parse_point(args.start, "--start"),
        goal_px=None if args.goal is None else parse_point(args.goal, "--goal"),
        start_m=None if args.start_m is None else parse_point(args.start_m, "--start-m"),
        goal_m=None if args.goal_m is None else parse_point(args.goal_m, "--goal-m"),
        invert=args.invert,
        resolution_m=args.resolution_m,
        options=PlannerOptions(
            k=args.k,
            repair=not args.no_repair,
            maprm_samples=args.maprm_samples,
            seed=args.seed,
            smooth_clearance_px=args.smooth_clearance_px,
            skelunet_model=args.model,  # PlannerOptions makes it a Path and checks it exists
        ),
        json_out=args.json,
        plot=None if args.plot is None else Path(args.plot),
        roadmap_file=None if args.roadmap is None else Path(args.roadmap),
    )
    report, _, code = run_plan(cfg)
    if cfg.json_out:
        print(json.dumps(report))
    elif code == 0:
        print(
            f"{report['method']}: path of {len(report['path_px'])} points, {report['length_m']:.3f} m; "
            f"roadmap {report['vertices']} vertices, {report['edges']} edges"
        )
        print("timings (ms): " + ", ".join(f"{k} {v:.3f}" for k, v in report["timings_ms"].items()))
    if report["status"] == "no_path":  # the JSON report is out; companion.cli gives the line and exit code
        raise NoPathError(report["reason"])
    return code


def add_commands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan one path on a map")
    p.add_argument(
        "--map", required=True, help="map file: PNG/BMP (white = obstacle), ROS YAML, MovingAI .map, .npy"
    )
    p.add_argument("--start", help="start X,Y in image cells (X = column, Y = row, row 0 at the top)")
    p.add_argument("--goal", help="goal X,Y in image cells")
    p.add_argument("--start-m", help="start x,y in world metres (ROS map frame)")
    p.add_argument("--goal-m", help="goal x,y in world metres")
    p.add_argument("--method", choices=METHODS, default="skelunet", help="planner (default: skelunet)")
    p.add_argument(
        "--k", type=int, default=PlannerOptions.k, help="roadmap neighbours per vertex (default 6)"
    )
    p.add_argument("--model", help="skelunet: an exported SkelUnet .onnx to use instead of the shipped model")
    p.add_argument("--no-repair", action="store_true", help="do not join broken roadmap components")
    p.add_argument("--maprm-samples", type=int, default=PlannerOptions.maprm_samples)
    p.add_argument("--seed", type=int, default=0, help="random seed (MAPRM sampling)")
    p.add_argument(
        "--smooth-clearance-px",
        type=float,
        default=None,
        help="also report a shortcut-smoothed path keeping this clearance (cells)",
    )
    p.add_argument("--invert", action="store_true", help="image maps: dark = obstacle")
    p.add_argument(
        "--resolution-m", type=float, default=None, help="image maps: metres per cell (default 0.125)"
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", help="write a PNG of map, skeleton, roadmap and path")
    p.add_argument(
        "--roadmap",
        help="roadmap file (.npz): reused when it exists and was built for this map and method, else written",
    )
    p.set_defaults(func=_cmd_plan)
