"""``python -m ground_tools benchmark``: the paper's navigation experiment as one command (docs/benchmark.md).

Maps come from a folder (any format ``load_map`` reads) or are generated (paper-style 64² dungeons at a fixed
seed, written into ``OUT/maps``). Each query (random same-region start/goal pairs, or a CSV file) is planned
with each method, the roadmap built once per map and method; each successful path gets the five navigation
metrics under both definitions: ``paper`` on the path's own vertices, ``barn`` on the path densified to cells
(:func:`densify_cells`). With ``--fly`` every planned path is also flown through the real chain (vehicle_sim
over UDP MAVLink, :mod:`ground_tools.benchmark_fly`). Outputs: ``queries.csv`` (one row per query and method),
``summary.csv`` / ``summary.md`` (Table 5), ``boxplots.png``, and the roadmap coverage comparison
(:mod:`ground_tools.coverage`).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import math
import multiprocessing
import sys
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from companion.cli_args import add_arguments, from_args
from companion.errors import InputError, NoPathError, SkelNavError
from companion.maps.dungeon import generate_dungeon, write_dungeon_set
from companion.maps.grid import OccupancyGrid
from companion.maps.io import MAP_SUFFIXES, load_map
from companion.maps.regions import PATH_CONNECTIVITY, free_regions, sample_queries
from companion.roadmap.costs import check_clearance_weight
from companion.roadmap.cspace import check_radius_m, cspace_grid
from companion.roadmap.planners import METHODS, Planner, PlannerOptions, make_planner
from ground_tools.benchmark_queries import Query, densify_cells, load_queries
from ground_tools.benchmark_robot import (
    Variant,
    cspace_labels,
    parse_robot_radius,
    parse_weights,
    path_clearance_m,
    variants,
)
from ground_tools.metrics import BARN_KEYS, PAPER_KEYS, navigation_metrics

__all__ = [
    "BenchmarkConfig",
    "Query",
    "densify_cells",
    "load_queries",
    "run_benchmark",
    "add_commands",
    "QUERY_COLUMNS",
    "GENERATED_MAPS_SEED",
]

#: Seed of the generated navigation maps (the training set's is 2026: these are unseen maps).
GENERATED_MAPS_SEED = 5150

#: Columns of ``queries.csv``, in order (flight columns are added by ``benchmark_fly.FLIGHT_COLUMNS``).
QUERY_COLUMNS: tuple[str, ...] = (
    "map", "query", "method", "start_x", "start_y", "goal_x", "goal_y", "reachable", "cspace_ends",
    "cspace_reachable", "success", "reason", "length_m", "length_cells", "path_clearance_m", "n_vertices",
    "n_cells", "build_ms", "query_ms", "roadmap_vertices", "roadmap_edges",
    *(f"paper_{k}" for k in PAPER_KEYS),
    *(f"barn_{k}" for k in BARN_KEYS),
)  # fmt: skip


def _methods(text: str, flag: str) -> tuple[str, ...]:
    return tuple(m.strip() for m in text.split(",") if m.strip())


def _radii(text: str, flag: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise InputError(f"{flag} takes comma-separated metres, got {text!r}") from None


@dataclass(frozen=True, kw_only=True)
class BenchmarkConfig:
    """One benchmark run; the command's flags and their defaults come from these fields."""

    out: Path = field(metadata={"help": "output folder (queries.csv, summary.csv/.md, plots, maps/)"})
    maps_dir: Path | None = field(
        default=None,
        metadata={"help": "folder of map files (.png .bmp .yaml .map .npy); without it, --count "
                  "paper-style dungeon maps are generated into OUT/maps", "flag": "--maps"},
    )  # fmt: skip
    methods: tuple[str, ...] = field(
        default=("skelunet", "zhang-suen", "astar", "maprm"),
        metadata={"help": f"comma-separated, of {', '.join(METHODS)}", "parse": _methods},
    )
    queries_file: Path | None = field(
        default=None,
        metadata={"help": "CSV map,start_x,start_y,goal_x,goal_y (map = a file name in the maps folder; "
                  "X = column, Y = row) instead of random queries", "flag": "--queries"},
    )  # fmt: skip
    queries_per_map: int = field(default=1, metadata={"help": "random same-region queries per map"})
    count: int = field(default=250, metadata={"help": "maps generated without --maps"})
    seed: int = field(
        default=GENERATED_MAPS_SEED,
        metadata={"help": "seed of the generated maps, the random queries and MAPRM's sampling"},
    )
    workers: int = field(default=1, metadata={"help": "worker processes (planning, and flights with --fly)"})
    coverage_maps: int = field(
        default=5, metadata={"help": "maps of the roadmap coverage comparison (0: none)"}
    )
    coverage_radii_m: tuple[float, ...] = field(
        default=(0.5, 1.0, 2.0),
        metadata={"help": "coverage: a free cell is covered by a vertex it sees within this radius, m; "
                  "comma-separated", "parse": _radii},
    )  # fmt: skip
    fly: bool = field(default=False, metadata={"help": "also fly every planned path through vehicle_sim"})
    speedup: float = field(default=60.0, metadata={"help": "--fly: vehicle_sim's --speedup"})
    fly_alt_m: float = field(default=2.0, metadata={"help": "--fly: flight altitude above home, m"})
    fly_speed_m_s: float = field(default=1.0, metadata={"help": "--fly: cruise ground speed, m/s"})
    flight_timeout_s: float = field(default=60.0, metadata={"help": "--fly: wall-clock limit per flight"})
    fly_all_streams: bool = field(
        default=False,
        metadata={"help": "--fly: keep every telemetry stream at the simulator's default rates (by default "
                  "the streams a flight does not read are turned off)"},
    )  # fmt: skip
    fly_limit: int | None = field(
        default=None, metadata={"help": "--fly: fly at most this many maps (the first ones)"}
    )
    robot_radius_m: float = field(
        default=0.0,
        metadata={"help": "plan (and fly) for a disc of this radius, metres, every method on the same "
                  "configuration space; 'vehicle': the daemon's default, half the span + the tracking margin "
                  "(0.285 m); 0: a point robot, the paper's experiment", "parse": parse_robot_radius,
                  "metavar": "R"},
    )  # fmt: skip
    clearance_weight: float = field(
        default=0.0,
        metadata={"help": "roadmap methods: minimise length x (1 + W / least clearance in cells) "
                  "(0: the shortest path)", "metavar": "W"},
    )  # fmt: skip
    sweep_clearance_weights: tuple[float, ...] = field(
        default=(),
        metadata={"help": "also run skelunet at each of these clearance weights (comma-separated), as "
                  "methods skelunet-w<W>", "parse": parse_weights, "metavar": "W,W,..."},
    )  # fmt: skip
    sample_radius_m: float = field(
        default=0.0,
        metadata={"help": "draw the random queries in the configuration space of a disc of this radius "
                  "(metres or 'vehicle'; the same queries for every method), so that none is refused for "
                  "its ends or its passages at that radius; 0: on the map as drawn, the paper's sampling",
                  "parse": parse_robot_radius, "metavar": "R"},
    )  # fmt: skip
    smooth_clearance_px: float | None = field(
        default=None,
        metadata={"help": "judge (and fly) each path shortcut-smoothed in the configuration space, keeping "
                  "this clearance (cells), instead of the planner's own path", "metavar": "C"},
    )  # fmt: skip
    progress: bool = field(default=True, metadata={"help": "no progress bars", "flag": "--no-progress"})

    @property
    def variants(self) -> tuple[Variant, ...]:
        """The planners run, in the order of the ``method`` column's labels."""
        return variants(self.methods, self.clearance_weight, self.sweep_clearance_weights)

    @property
    def labels(self) -> tuple[str, ...]:
        """The ``method`` labels: the methods, then ``skelunet-w<W>`` for the sweep."""
        return tuple(v.label for v in self.variants)

    def planner_options(self, clearance_weight: float) -> PlannerOptions:
        """Every method's options: the seed, the radius, the smoothing and this clearance weight."""
        return PlannerOptions(seed=self.seed, robot_radius_m=self.robot_radius_m,
                              clearance_weight=clearance_weight,
                              smooth_clearance_px=self.smooth_clearance_px)  # fmt: skip

    def __post_init__(self) -> None:
        object.__setattr__(self, "robot_radius_m", check_radius_m(self.robot_radius_m, "--robot-radius-m"))
        object.__setattr__(self, "sample_radius_m", check_radius_m(self.sample_radius_m, "--sample-radius-m"))
        object.__setattr__(
            self, "clearance_weight", check_clearance_weight(self.clearance_weight, "--clearance-weight")
        )
        for w in self.sweep_clearance_weights:
            check_clearance_weight(w, "--sweep-clearance-weights")
        if self.smooth_clearance_px is not None and not (
            math.isfinite(self.smooth_clearance_px) and self.smooth_clearance_px >= 0
        ):
            raise InputError(f"--smooth-clearance-px must be >= 0 cells, got {self.smooth_clearance_px!r}")
        bad = [m for m in self.methods if m not in METHODS]
        if bad or not self.methods or len(set(self.methods)) != len(self.methods):
            raise InputError(
                f"--methods: unknown or repeated {', '.join(bad) or ','.join(self.methods) or '(none)'}; "
                f"choose from {', '.join(METHODS)}"
            )
        for name, low in (("queries_per_map", 1), ("count", 1), ("workers", 1), ("coverage_maps", 0)):
            if getattr(self, name) < low:
                raise InputError(
                    f"--{name.replace('_', '-')} must be at least {low}, got {getattr(self, name)}"
                )
        if self.fly_limit is not None and self.fly_limit < 1:
            raise InputError(f"--fly-limit must be at least 1, got {self.fly_limit}")
        for name, hi in (("speedup", 1000.0), ("fly_alt_m", 100.0), ("fly_speed_m_s", 20.0),
                         ("flight_timeout_s", 3600.0)):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 < v <= hi):
                raise InputError(f"--{name.replace('_', '-')} must be in (0, {hi:g}], got {v!r}")
        if not self.coverage_radii_m or not all(math.isfinite(r) and r > 0 for r in self.coverage_radii_m):
            raise InputError(f"--coverage-radii-m must be positive metres, got {self.coverage_radii_m!r}")
        object.__setattr__(self, "out", Path(self.out))
        if self.maps_dir is not None:
            object.__setattr__(self, "maps_dir", Path(self.maps_dir))
            if not self.maps_dir.is_dir():
                raise InputError(f"--maps {self.maps_dir} is not a folder")
        if self.queries_file is not None:
            object.__setattr__(self, "queries_file", Path(self.queries_file))
            if not self.queries_file.is_file():
                raise InputError(f"--queries {self.queries_file} is not a file")


# ---- maps and queries ------------------------------------------------------------------------------------


def _map_files(folder: Path) -> list[Path]:
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MAP_SUFFIXES)
    if not files:
        raise InputError(f"no map files ({' '.join(MAP_SUFFIXES)}) in {folder}")
    return files


def _prepare_maps(cfg: BenchmarkConfig) -> tuple[list[Path], dict[str, OccupancyGrid]]:
    if cfg.maps_dir is None:
        folder = cfg.out / "maps"
        write_dungeon_set(folder, cfg.count, seed=cfg.seed, progress=cfg.progress)
        files = sorted(folder.glob("dungeon_*.png"))
    else:
        files = _map_files(cfg.maps_dir)
    names = [p.name for p in files]
    if len(set(names)) != len(names):
        raise InputError("map file names must be unique")
    grids = {p.name: load_map(p) for p in files}
    return files, grids


def _sample(cfg: BenchmarkConfig, files: list[Path], grids: dict[str, OccupancyGrid]) -> list[Query]:
    rng = np.random.default_rng(cfg.seed)
    queries: list[Query] = []
    for p in files:
        free = cspace_grid(grids[p.name], cfg.sample_radius_m).free
        pairs = sample_queries(free, cfg.queries_per_map, rng)
        queries.extend(Query(p.name, i, s, g) for i, (s, g) in enumerate(pairs))
    return queries


# ---- planning (in worker processes) -----------------------------------------------------------------------

_PLANNERS: dict[str, Planner] = {}


_RADIUS_M: list[float] = [0.0]
_SMOOTH: list[bool] = [False]


def _init_worker(cfg: BenchmarkConfig) -> None:
    """The planners of this process (one per variant, with the run's radius, smoothing and weight), each
    prepared once on a throw-away dungeon map so that one-time costs (loading the SkelUnet model into
    onnxruntime, first calls of compiled kernels) stay out of build_ms."""
    _PLANNERS.clear()
    _RADIUS_M[0] = cfg.robot_radius_m
    _SMOOTH[0] = cfg.smooth_clearance_px is not None
    warm, _ = generate_dungeon(np.random.default_rng(0))
    warm_grid = OccupancyGrid.from_obstacles(warm)
    for v in cfg.variants:
        planner = make_planner(v.method, cfg.planner_options(v.clearance_weight))
        with contextlib.suppress(SkelNavError):
            planner.prepare(warm_grid)
        _PLANNERS[v.label] = planner


def _finite(x: float) -> float | str:
    return x if math.isfinite(x) else ("" if math.isnan(x) else repr(x))


def _plan_map(map_path: Path, queries: list[Query]) -> list[tuple[dict[str, Any], np.ndarray | None]]:
    """Every query of one map with every method; (CSV row, path (N, 2) row/col or None) pairs."""
    grid = load_map(map_path)
    labels, _ = free_regions(grid.free, connectivity=PATH_CONNECTIVITY)
    clabels = cspace_labels(grid, _RADIUS_M[0])  # what the disc can fly at all: the same for every method
    res = grid.resolution_m
    out: list[tuple[dict[str, Any], np.ndarray | None]] = []
    for method, planner in _PLANNERS.items():
        t = time.perf_counter()
        try:
            planner.prepare(grid)
            build_err = None
        except SkelNavError as exc:
            build_err = f"build failed: {exc}"
        build_ms = (time.perf_counter() - t) * 1e3
        rm = planner.roadmap if build_err is None else None  # not a previous map's
        for q in queries:
            (sr, sc), (gr, gc) = q.start_rc, q.goal_rc
            row: dict[str, Any] = {
                "map": q.map_name, "query": q.index, "method": method, "start_x": sc, "start_y": sr,
                "goal_x": gc, "goal_y": gr, "reachable": int(labels[sr, sc] == labels[gr, gc] != 0),
                "cspace_ends": int(clabels[sr, sc] != 0 and clabels[gr, gc] != 0),
                "cspace_reachable": int(clabels[sr, sc] == clabels[gr, gc] != 0),
                "build_ms": round(build_ms, 4),
                "roadmap_vertices": rm.vertex_count if rm is not None else "",
                "roadmap_edges": rm.edge_count if rm is not None else "",
            }  # fmt: skip
            path = None
            t = time.perf_counter()
            try:
                if build_err is not None:
                    raise NoPathError(build_err)
                result = planner.plan(q.start_rc, q.goal_rc)
                own, length_px = result.path_rc, result.length_px
                if _SMOOTH[0] and result.smoothed_rc is not None and result.smoothed_length_px is not None:
                    own, length_px = result.smoothed_rc, result.smoothed_length_px
                path = np.rint(np.asarray(own, dtype=float)).astype(np.int64)
                row.update(success=1, reason="", length_cells=length_px, length_m=length_px * res,
                           path_clearance_m=path_clearance_m(grid, path))  # fmt: skip
            except NoPathError as exc:
                row.update(success=0, reason=exc.reason)
            row["query_ms"] = round((time.perf_counter() - t) * 1e3, 4)
            if path is not None:
                xy = path[:, ::-1]
                dense = densify_cells(xy)
                row.update(n_vertices=len(xy), n_cells=len(dense))
                for k, v in navigation_metrics(grid, xy, "paper").items():
                    row[f"paper_{k}"] = _finite(v)
                for k, v in navigation_metrics(grid, dense, "barn").items():
                    row[f"barn_{k}"] = _finite(v)
            out.append((row, path))
    return out


def _plan_all(
    cfg: BenchmarkConfig, files: list[Path], queries: list[Query]
) -> tuple[list[dict[str, Any]], list[np.ndarray | None], float]:
    by_map: dict[str, list[Query]] = {}
    for q in queries:
        by_map.setdefault(q.map_name, []).append(q)
    jobs = [(p, by_map[p.name]) for p in files if p.name in by_map]
    results: dict[str, list[tuple[dict[str, Any], np.ndarray | None]]] = {}
    bar = tqdm(total=len(jobs), desc="planning", unit="map", mininterval=0.5, disable=not cfg.progress)
    t0 = time.perf_counter()
    if cfg.workers == 1:
        _init_worker(cfg)
        for p, qs in jobs:
            results[p.name] = _plan_map(p, qs)
            bar.update(1)
    else:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(cfg.workers, mp_context=ctx, initializer=_init_worker,
                                 initargs=(cfg,)) as pool:  # fmt: skip
            futures = {pool.submit(_plan_map, p, qs): p.name for p, qs in jobs}
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                bar.update(1)
    wall_s = time.perf_counter() - t0
    bar.close()
    rows: list[dict[str, Any]] = []
    paths: list[np.ndarray | None] = []
    order = {m: i for i, m in enumerate(cfg.labels)}
    for p, _ in jobs:
        for row, path in sorted(results[p.name], key=lambda rp: (rp[0]["query"], order[rp[0]["method"]])):
            rows.append(row)
            paths.append(path)
    return rows, paths, wall_s


# ---- the run ---------------------------------------------------------------------------------------------


def _write_csv(path: Path, rows: list[dict[str, Any]], columns: Sequence[str]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns), extrasaction="ignore", restval="")
        w.writeheader()
        w.writerows(rows)


def _say(cfg: BenchmarkConfig, text: str) -> None:
    if cfg.progress:
        tqdm.write(text, file=sys.stderr)


def run_benchmark(cfg: BenchmarkConfig) -> dict[str, Any]:
    """Run the benchmark into ``cfg.out``; returns what it measured (rows, timings, file paths)."""
    from ground_tools import coverage, report  # matplotlib only when it runs

    cfg.out.mkdir(parents=True, exist_ok=True)
    files, grids = _prepare_maps(cfg)
    queries = (
        load_queries(cfg.queries_file, grids) if cfg.queries_file is not None else _sample(cfg, files, grids)
    )
    if not queries:
        raise InputError("no queries: the maps have no free cells")
    rows, paths, plan_wall_s = _plan_all(cfg, files, queries)
    _say(cfg, f"planned {len(queries)} queries x {len(cfg.labels)} methods on {len(files)} maps "
              f"in {plan_wall_s:.1f} s ({cfg.workers} workers)")  # fmt: skip
    columns = list(QUERY_COLUMNS)
    fly_wall_s = None
    if cfg.fly:
        from ground_tools import benchmark_fly

        fly_wall_s = benchmark_fly.fly_rows(cfg, rows, paths, {p.name: p for p in files})
        columns += list(benchmark_fly.FLIGHT_COLUMNS)
        _say(cfg, f"flew {sum(1 for r in rows if r.get('flown') == 1)} paths in {fly_wall_s:.1f} s")
    _write_csv(cfg.out / "queries.csv", rows, columns)
    saved = {f"r{i}": p for i, p in enumerate(paths) if p is not None}
    np.savez_compressed(cfg.out / "paths.npz", **saved)  # type: ignore[arg-type]  # numpy's stub
    summary = report.summarize(rows, cfg.labels)
    _write_csv(cfg.out / "summary.csv", summary, report.SUMMARY_COLUMNS)
    cov_rows: list[dict[str, Any]] = []
    if cfg.coverage_maps > 0:
        cov_files = files[: cfg.coverage_maps]
        cov_rows = coverage.coverage_table(
            [(p.name, grids[p.name]) for p in cov_files], radii_m=cfg.coverage_radii_m, seed=cfg.seed,
            progress=cfg.progress,
        )  # fmt: skip
        _write_csv(cfg.out / "coverage.csv", cov_rows, coverage.COVERAGE_COLUMNS)
        coverage.draw_roadmaps(grids[cov_files[0].name], cfg.out / "roadmaps.png", seed=cfg.seed,
                               title=cov_files[0].name)  # fmt: skip
    timing = {"maps": len(files), "queries": len(queries), "planning_wall_s": plan_wall_s,
              "flying_wall_s": fly_wall_s, "workers": cfg.workers, "robot_radius_m": cfg.robot_radius_m,
              "clearance_weight": cfg.clearance_weight, "sample_radius_m": cfg.sample_radius_m,
              "smooth_clearance_px": cfg.smooth_clearance_px}  # fmt: skip
    md = report.markdown(summary, cfg.labels, coverage_rows=cov_rows, timing=timing)
    (cfg.out / "summary.md").write_text(md)
    report.boxplots(rows, cfg.labels, cfg.out / "boxplots.png", flown=cfg.fly)
    report.pareto(rows, cfg.labels, cfg.out / "pareto.png", robot_radius_m=cfg.robot_radius_m)
    return {"rows": rows, "summary": summary, "coverage": cov_rows, **timing}


def _iter_summary_lines(result: dict[str, Any], methods: Sequence[str]) -> Iterator[str]:
    for m in methods:
        mine = [r for r in result["rows"] if r["method"] == m]
        ok = sum(int(r["success"]) for r in mine)
        joined = sum(int(r["cspace_reachable"]) for r in mine)
        yield (f"{m:>11}: {ok}/{len(mine)} solved, {len(mine) - ok} refused "
               f"(the robot's configuration space joins {joined})")  # fmt: skip


def _handler(ns: argparse.Namespace) -> int:
    cfg = from_args(BenchmarkConfig, ns)
    result = run_benchmark(cfg)
    for line in _iter_summary_lines(result, cfg.labels):
        print(line)
    print(
        f"wrote {cfg.out / 'queries.csv'}, {cfg.out / 'summary.md'} "
        f"(planning {result['planning_wall_s']:.1f} s)"
    )
    return 0


def add_commands(sub: Any) -> None:
    """Register ``benchmark`` on argparse subparsers."""
    p = sub.add_parser(
        "benchmark",
        help="the paper's navigation experiment: plan (and fly) queries on many maps, Table 5",
        description="Plan every query on every map with every method, judge the paths with the navigation "
        "metrics (paper and BARN definitions), optionally fly them through vehicle_sim (docs/benchmark.md).",
    )
    add_arguments(p, BenchmarkConfig)
    p.set_defaults(func=_handler)
