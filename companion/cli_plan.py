"""The ``plan`` subcommand: one query on one map, as text or JSON, optionally with a figure."""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from companion.cli_args import add_arguments, from_args
from companion.errors import InputError, NoPathError
from companion.maps.grid import PAPER_RESOLUTION_M, OccupancyGrid
from companion.maps.io import load_map
from companion.plot import plot_plans
from companion.roadmap.export import EXPORT_FORMATS, roadmap_to_networkx, write_graph
from companion.roadmap.planners import METHODS, PlannerOptions, PlanResult, make_planner

if TYPE_CHECKING:
    import networkx as nx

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


def _point_field(help_text: str, **flag: str) -> Any:
    return field(default=None, metadata={"help": help_text, "parse": parse_point, "metavar": "X,Y", **flag})


@dataclass(frozen=True)
class PlanConfig:
    """One ``plan`` run. Points are image (x = column, y = row) unless given in metres.

    The ``plan`` flags and their help come from these fields (``companion.cli_args``)."""

    map_path: Path = field(
        metadata={
            "help": "map file: PNG/BMP (white = obstacle), ROS YAML, MovingAI .map, .npy",
            "flag": "--map",
        }
    )
    method: str = field(default="skelunet", metadata={"help": "planner", "choices": METHODS})
    start_px: tuple[float, float] | None = _point_field(
        "start X,Y in image cells (X = column, Y = row, row 0 at the top)", flag="--start"
    )
    goal_px: tuple[float, float] | None = _point_field("goal X,Y in image cells", flag="--goal")
    start_m: tuple[float, float] | None = _point_field("start x,y in world metres (ROS map frame)")
    goal_m: tuple[float, float] | None = _point_field("goal x,y in world metres")
    invert: bool = field(default=False, metadata={"help": "image maps: dark = obstacle"})
    resolution_m: float | None = field(
        default=None, metadata={"help": f"image maps: metres per cell (default {PAPER_RESOLUTION_M})"}
    )
    options: PlannerOptions = PlannerOptions()
    json_out: bool = field(default=False, metadata={"help": "print the result as JSON", "flag": "--json"})
    plot: Path | None = field(
        default=None, metadata={"help": "write a PNG of map, skeleton, roadmap and path"}
    )
    roadmap_file: Path | None = field(
        default=None,
        metadata={
            "help": "roadmap file (.npz): reused when it exists and was built for this map and method, "
            "else written",
            "flag": "--roadmap",
        },
    )

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}")
        if self.options.skelunet_model is not None and self.method != "skelunet":
            raise InputError(f"--model is for --method skelunet, not {self.method!r}")
        if self.options.skelunet_device == "cuda" and self.method != "skelunet":
            raise InputError(f"--device cuda is for --method skelunet, not {self.method!r}")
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
    report["robot_radius_m"] = cfg.options.robot_radius_m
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
    cfg = from_args(PlanConfig, args)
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


ROADMAP_METHODS = tuple(m for m in METHODS if m != "astar")  # grid A* has no roadmap


@dataclass(frozen=True)
class ExportConfig:
    """One ``roadmap`` run: build (or load) a map's roadmap and export it. Flags from the fields."""

    map_path: Path = field(
        metadata={
            "help": "map file: PNG/BMP (white = obstacle), ROS YAML, MovingAI .map, .npy",
            "flag": "--map",
        }
    )
    export: Path = field(metadata={"help": "write the roadmap here: FILE.graphml (GraphML) or FILE.json"})
    method: str = field(default="skelunet", metadata={"help": "roadmap method", "choices": ROADMAP_METHODS})
    invert: bool = field(default=False, metadata={"help": "image maps: dark = obstacle"})
    resolution_m: float | None = field(
        default=None, metadata={"help": f"image maps: metres per cell (default {PAPER_RESOLUTION_M})"}
    )
    options: PlannerOptions = PlannerOptions()
    roadmap_file: Path | None = field(
        default=None,
        metadata={"help": "roadmap file (.npz): reused when it fits, else written", "flag": "--roadmap"},
    )

    def __post_init__(self) -> None:
        if self.method not in METHODS or self.method == "astar":
            raise InputError(
                f"grid A* has no roadmap; choose one of the roadmap methods, not {self.method!r}"
            )
        if self.export.suffix.lower() not in EXPORT_FORMATS:
            raise InputError(f"--export must end in {' or '.join(EXPORT_FORMATS)}, got {self.export.name!r}")
        if self.options.skelunet_model is not None and self.method != "skelunet":
            raise InputError(f"--model is for --method skelunet, not {self.method!r}")


def run_export(cfg: ExportConfig) -> nx.Graph:
    """Build or load the roadmap of ``cfg.map_path`` and write it to ``cfg.export``; returns the graph."""
    grid = load_map(cfg.map_path, invert=cfg.invert, resolution_m=cfg.resolution_m)
    planner = make_planner(cfg.method, cfg.options)
    planner.prepare(grid, roadmap_file=cfg.roadmap_file)
    assert planner.roadmap is not None  # every method but astar builds one
    graph = roadmap_to_networkx(planner.roadmap, grid)
    write_graph(graph, cfg.export)
    return graph


def _cmd_roadmap(args: argparse.Namespace) -> int:
    cfg = from_args(ExportConfig, args)
    graph = run_export(cfg)
    print(f"{cfg.method}: roadmap of {graph.number_of_nodes()} vertices, {graph.number_of_edges()} edges "
          f"(robot radius {cfg.options.robot_radius_m:g} m) -> {cfg.export}")  # fmt: skip
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan one path on a map")
    add_arguments(p, PlanConfig)
    p.set_defaults(func=_cmd_plan)
    p = sub.add_parser("roadmap", help="build a map's roadmap and export it as GraphML or node-link JSON")
    add_arguments(p, ExportConfig)
    p.set_defaults(func=_cmd_roadmap)
