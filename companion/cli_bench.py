"""``bench plan`` (batch planning over a folder of maps) and ``demo`` (the main job on the bundled map)."""

from __future__ import annotations

import argparse
import csv
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from companion.errors import InputError, NoPathError, SkelNavError
from companion.maps.dungeon import DungeonParams, write_dungeon_set
from companion.maps.grid import OccupancyGrid
from companion.maps.io import MAP_SUFFIXES, load_map
from companion.maps.movingai import load_scenarios
from companion.plot import plot_plans
from companion.roadmap.planners import METHODS, PlannerOptions, make_planner
from companion.roadmap.smoothing import clearance_px

__all__ = ["add_commands", "BenchConfig", "run_bench", "run_demo", "DEFAULT_MAP"]

DEFAULT_MAP = Path(__file__).parent / "data" / "default_map.png"
DEFAULT_QUERY = Path(__file__).parent / "data" / "default_query.json"


@dataclass(frozen=True)
class BenchConfig:
    maps_dir: Path
    out: Path
    methods: tuple[str, ...] = ("zhang-suen", "astar", "maprm")
    scen: Path | None = None
    queries_per_map: int = 20
    seed: int = 0
    options: PlannerOptions = PlannerOptions()

    def __post_init__(self) -> None:
        bad = [m for m in self.methods if m not in METHODS]
        if bad:
            raise InputError(f"unknown methods {', '.join(bad)}; choose from {', '.join(METHODS)}")
        if self.queries_per_map < 1:
            raise InputError(f"--queries must be at least 1, got {self.queries_per_map}")


def _queries(
    grid: OccupancyGrid, rng: np.random.Generator, n: int
) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    cells = np.argwhere(grid.free)
    if len(cells) == 0:
        return []
    pick = cells[rng.integers(0, len(cells), size=(n, 2))]
    return [((int(a[0]), int(a[1])), (int(b[0]), int(b[1]))) for a, b in pick]


def run_bench(cfg: BenchConfig, *, progress: bool = True) -> list[dict]:
    """Plan every query on every map with every method; write one CSV row per (map, query, method)."""
    if not cfg.maps_dir.is_dir():
        raise InputError(f"--maps {cfg.maps_dir} is not a folder")
    maps = sorted(p for p in cfg.maps_dir.iterdir() if p.suffix.lower() in MAP_SUFFIXES)
    scen = load_scenarios(cfg.scen) if cfg.scen is not None else None
    if scen is not None:
        names = {s.map_name.split("/")[-1] for s in scen}
        maps = [p for p in maps if p.name in names]
    if not maps:
        raise InputError(f"no map files in {cfg.maps_dir}" + (" named by the scenario file" if scen else ""))
    rng = np.random.default_rng(cfg.seed)
    rows: list[dict] = []
    cfg.out.parent.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=len(maps) * len(cfg.methods), desc="bench plan", unit="map·method", disable=not progress)
    for path in maps:
        grid = load_map(path)
        if scen is not None:
            pairs = [
                ((s.start_y, s.start_x), (s.goal_y, s.goal_x), s.optimal_length)
                for s in scen
                if s.map_name.split("/")[-1] == path.name
            ]
        else:
            pairs = [(a, b, None) for a, b in _queries(grid, rng, cfg.queries_per_map)]  # type: ignore[misc]
        for method in cfg.methods:
            planner = make_planner(method, cfg.options)
            t = time.perf_counter()
            try:
                prep = planner.prepare(grid)
            except SkelNavError as exc:
                bar.write(f"{path.name} {method}: {exc}")
                bar.update(1)
                continue
            prep_ms = (time.perf_counter() - t) * 1e3
            for start, goal, optimal in pairs:
                row = {
                    "map": path.name,
                    "method": method,
                    "start_x": start[1],
                    "start_y": start[0],
                    "goal_x": goal[1],
                    "goal_y": goal[0],
                    "optimal_px": optimal,
                    "prepare_ms": round(prep_ms, 4),
                    **{f"{k}_ms": round(v, 4) for k, v in prep.items()},
                }
                t = time.perf_counter()
                try:
                    res = planner.plan(start, goal)
                    row.update(status="ok", length_px=round(res.length_px, 6), points=len(res.path_rc))
                except NoPathError as exc:
                    row.update(status="no_path", reason=exc.reason)
                row["query_ms"] = round((time.perf_counter() - t) * 1e3, 4)
                rows.append(row)
            bar.update(1)
    bar.close()
    fields: list[str] = []
    for r in rows:
        fields.extend(k for k in r if k not in fields)
    with open(cfg.out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    return rows


def _cmd_bench_plan(args: argparse.Namespace) -> int:
    cfg = BenchConfig(
        maps_dir=Path(args.maps),
        out=Path(args.out),
        methods=tuple(m.strip() for m in args.methods.split(",")),
        scen=None if args.scen is None else Path(args.scen),
        queries_per_map=args.queries,
        seed=args.seed,
    )
    rows = run_bench(cfg)
    for method in cfg.methods:
        mine = [r for r in rows if r["method"] == method]
        if not mine:
            continue
        ok = [r for r in mine if r["status"] == "ok"]
        q = np.median([r["query_ms"] for r in mine])
        print(f"{method:>11}: {len(ok)}/{len(mine)} solved, median query {q:.3f} ms")
    print(f"wrote {cfg.out}")
    return 0


def run_demo(out_dir: Path, *, map_path: Path = DEFAULT_MAP) -> list[dict]:
    """Plan the bundled query with every method, print the comparison, write the figure."""
    grid = load_map(map_path)
    query = json.loads(DEFAULT_QUERY.read_text())
    start = grid.px_to_cell(*query["start_px"])
    goal = grid.px_to_cell(*query["goal_px"])
    clearance = clearance_px(grid.free)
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
        roadmap = planner.roadmap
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
            {"title": f"{method}: {rows[-1]['length_m']:.2f} m", "roadmap": roadmap, "path_rc": res.path_rc}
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
    run_demo(Path(args.out), map_path=Path(args.map) if args.map else DEFAULT_MAP)
    return 0


def _cmd_maps_generate(args: argparse.Namespace) -> int:
    if args.count < 1:
        raise InputError(f"--count must be at least 1, got {args.count}")
    try:
        params = DungeonParams() if args.size == 64 else DungeonParams().scaled(args.size)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    paths = write_dungeon_set(Path(args.out), args.count, seed=args.seed, params=params, progress=True)
    print(f"wrote {len(paths)} maps and maps.csv to {args.out}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    mp = sub.add_parser("maps", help="map utilities")
    msub = mp.add_subparsers(dest="maps_command", required=True, parser_class=type(mp))
    g = msub.add_parser("generate", help="dungeon maps like the paper's, as PNGs plus maps.csv")
    g.add_argument("--count", type=int, required=True)
    g.add_argument("--seed", type=int, required=True)
    g.add_argument("--size", type=int, default=64, help="side in cells; lengths scale from the 64-cell maps")
    g.add_argument("--out", required=True, help="output folder")
    g.set_defaults(func=_cmd_maps_generate)

    b = sub.add_parser("bench", help="batch benchmarks")
    bsub = b.add_subparsers(dest="bench_command", required=True, parser_class=type(b))
    p = bsub.add_parser("plan", help="plan a batch of queries over a folder of maps")
    p.add_argument("--maps", required=True, help="folder of map files")
    p.add_argument("--scen", help="MovingAI .scen file: its queries instead of random ones")
    p.add_argument("--methods", default="zhang-suen,astar,maprm", help="comma-separated methods")
    p.add_argument("--queries", type=int, default=20, help="random queries per map (without --scen)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="CSV of per-query results")
    p.set_defaults(func=_cmd_bench_plan)
    d = sub.add_parser("demo", help="plan on the bundled map with every method and draw the figure")
    d.add_argument("--out", default="out/demo", help="output folder")
    d.add_argument("--map", help="another map instead of the bundled one")
    d.set_defaults(func=_cmd_demo)
