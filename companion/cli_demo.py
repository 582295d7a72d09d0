"""``demo`` (the planners compared on the bundled map) and ``maps generate`` (paper-style dungeons)."""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from companion.cli_args import add_arguments, from_args
from companion.errors import InputError, SkelNavError
from companion.maps.dungeon import DungeonParams, write_dungeon_set
from companion.maps.io import load_map
from companion.plot import plot_plans
from companion.roadmap.planners import METHODS, PlannerOptions, make_planner
from companion.roadmap.simplify import clearance_field_px

__all__ = ["add_commands", "DemoConfig", "GenerateConfig", "run_demo", "DEFAULT_MAP", "DEFAULT_QUERY"]

DEFAULT_MAP = Path(__file__).parent / "data" / "default_map.png"
DEFAULT_QUERY = Path(__file__).parent / "data" / "default_query.json"


@dataclass(frozen=True, kw_only=True)
class DemoConfig:
    """``demo``: the bundled query on the bundled map (or another map) with every method."""

    out_dir: Path = field(default=Path("out/demo"), metadata={"help": "output folder", "flag": "--out"})
    map_path: Path = field(
        default=DEFAULT_MAP, metadata={"help": "another map instead of the bundled one", "flag": "--map"}
    )


@dataclass(frozen=True, kw_only=True)
class GenerateConfig:
    """``maps generate``: dungeon maps like the paper's, as PNGs plus ``maps.csv``."""

    count: int = field(metadata={"help": "how many maps"})
    seed: int = field(metadata={"help": "random seed"})
    size_px: int = field(
        default=DungeonParams().size_px,
        metadata={"help": "side in cells; lengths scale from the 64-cell maps", "flag": "--size"},
    )
    out_dir: Path = field(metadata={"help": "output folder", "flag": "--out"})

    def __post_init__(self) -> None:
        if self.count < 1:
            raise InputError(f"--count must be at least 1, got {self.count}")


def run_demo(out_dir: Path, *, map_path: Path = DEFAULT_MAP) -> list[dict]:
    """Plan the bundled query with every method, print the comparison, write the figure."""
    grid = load_map(map_path)
    query = json.loads(DEFAULT_QUERY.read_text())
    start = grid.px_to_cell(*query["start_px"])
    goal = grid.px_to_cell(*query["goal_px"])
    clearance = clearance_field_px(grid.free)
    rows, panels = [], []
    for method in METHODS:
        planner = make_planner(method, PlannerOptions())
        try:
            prep = planner.prepare(grid)
            res = planner.plan(start, goal)
        except SkelNavError as exc:
            print(f"{method:>11}: skipped ({exc})")
            continue
        cells = np.rint(res.path_rc).astype(int)
        rows.append(
            {
                "method": method,
                "length_m": res.length_px * grid.resolution_m,
                "min_clearance_m": float(clearance[cells[:, 0], cells[:, 1]].min()) * grid.resolution_m,
                "prepare_ms": sum(prep.values()),
                "query_ms": sum(res.timings_ms.values()),
                "vertices": res.vertices,
                "edges": res.edges,
            }
        )
        panels.append(
            {
                "title": f"{method}: {rows[-1]['length_m']:.2f} m",
                "roadmap": planner.roadmap,
                "path_rc": res.path_rc,
            }
        )
    print(
        f"map {map_path.name} ({grid.shape[1]}x{grid.shape[0]} cells, {grid.resolution_m} m/cell), "
        f"start {query['start_px']}, goal {query['goal_px']}"
    )
    print(
        f"{'method':>11} {'length m':>9} {'min clear m':>11} {'build ms':>9} {'query ms':>9} "
        f"{'vertices':>8} {'edges':>6}"
    )
    for r in rows:
        print(
            f"{r['method']:>11} {r['length_m']:9.3f} {r['min_clearance_m']:11.3f} {r['prepare_ms']:9.3f} "
            f"{r['query_ms']:9.3f} {r['vertices']:8d} {r['edges']:6d}"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    fig = plot_plans(out_dir / "demo_plans.png", grid, panels, start, goal)
    (out_dir / "demo_plans.json").write_text(json.dumps(rows, indent=2))
    print(f"wrote {fig}")
    return rows


def _cmd_demo(args: argparse.Namespace) -> int:
    cfg = from_args(DemoConfig, args)
    run_demo(cfg.out_dir, map_path=cfg.map_path)
    return 0


def _cmd_maps_generate(args: argparse.Namespace) -> int:
    cfg = from_args(GenerateConfig, args)
    try:
        params = (
            DungeonParams() if cfg.size_px == DungeonParams().size_px else DungeonParams().scaled(cfg.size_px)
        )
    except ValueError as exc:
        raise InputError(str(exc)) from None
    paths = write_dungeon_set(cfg.out_dir, cfg.count, seed=cfg.seed, params=params, progress=True)
    print(f"wrote {len(paths)} maps and maps.csv to {cfg.out_dir}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    mp = sub.add_parser("maps", help="map utilities")
    msub = mp.add_subparsers(dest="maps_command", required=True, parser_class=type(mp))
    g = msub.add_parser("generate", help="dungeon maps like the paper's, as PNGs plus maps.csv")
    add_arguments(g, GenerateConfig)
    g.set_defaults(func=_cmd_maps_generate)
    d = sub.add_parser("demo", help="plan on the bundled map with every method and draw the figure")
    add_arguments(d, DemoConfig)
    d.set_defaults(func=_cmd_demo)
