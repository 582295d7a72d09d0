"""Batch planning: every query on every map of a folder with every method, one CSV row per query.

Queries are a MovingAI ``.scen`` file's (``--scen``; its optimal lengths go into the CSV) or random
start/goal pairs sharing a free region (``companion.maps.regions.sample_queries``). Each planner is
prepared once per map (``prepare_ms`` and its stages) and then answers that map's queries (``query_ms``).
Prints each method's solved count and median query time.

    python benchmarks/bench_batch.py --maps FOLDER --out results.csv [--scen FILE.scen] [--methods ...]
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from companion.cli_args import add_arguments, from_args
from companion.errors import InputError, NoPathError, SkelNavError
from companion.maps.io import MAP_SUFFIXES, load_map
from companion.maps.movingai import load_scenarios
from companion.maps.regions import sample_queries
from companion.roadmap.planners import METHODS, PlannerOptions, make_planner

__all__ = ["BenchConfig", "run_bench", "main"]


def _methods(text: str, flag: str) -> tuple[str, ...]:
    return tuple(m.strip() for m in text.split(",") if m.strip())


@dataclass(frozen=True, kw_only=True)
class BenchConfig:
    """One batch run; the script's flags come from these fields."""

    maps_dir: Path = field(metadata={"help": "folder of map files", "flag": "--maps"})
    out: Path = field(metadata={"help": "CSV of per-query results"})
    methods: tuple[str, ...] = field(
        default=("zhang-suen", "astar", "maprm"),
        metadata={"help": f"comma-separated, of {', '.join(METHODS)}", "parse": _methods},
    )
    scen: Path | None = field(default=None, metadata={"help": "MovingAI .scen file: its queries, not random"})
    queries_per_map: int = field(
        default=20, metadata={"help": "random queries per map (without --scen)", "flag": "--queries"}
    )
    query_seed: int = field(default=0, metadata={"help": "seed of the random queries"})
    options: PlannerOptions = PlannerOptions()

    def __post_init__(self) -> None:
        bad = [m for m in self.methods if m not in METHODS]
        if bad or not self.methods:
            raise InputError(
                f"unknown methods {', '.join(bad) or '(none)'}; choose from {', '.join(METHODS)}"
            )
        if self.queries_per_map < 1:
            raise InputError(f"--queries must be at least 1, got {self.queries_per_map}")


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
    rng = np.random.default_rng(cfg.query_seed)
    rows: list[dict] = []
    cfg.out.parent.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=len(maps) * len(cfg.methods), desc="bench", unit="map·method", disable=not progress)
    for path in maps:
        grid = load_map(path)
        pairs: list[tuple[tuple[int, int], tuple[int, int], float | None]]
        if scen is not None:
            pairs = [
                ((s.start_y, s.start_x), (s.goal_y, s.goal_x), s.optimal_length)
                for s in scen
                if s.map_name.split("/")[-1] == path.name
            ]
        else:
            pairs = [(a, b, None) for a, b in sample_queries(grid.free, cfg.queries_per_map, rng)]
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(ap, BenchConfig)
    args = ap.parse_args(argv)
    try:
        cfg = from_args(BenchConfig, args)
        rows = run_bench(cfg)
    except SkelNavError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for method in cfg.methods:
        mine = [r for r in rows if r["method"] == method]
        if not mine:
            continue
        ok = [r for r in mine if r["status"] == "ok"]
        q = np.median([r["query_ms"] for r in mine])
        print(f"{method:>11}: {len(ok)}/{len(mine)} solved, median query {q:.3f} ms")
    print(f"wrote {cfg.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
