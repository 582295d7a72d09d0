"""Planning benchmark: median time per stage and method on generated dungeons of 64², 256² and 1024².

Peers measured in the same run: scikit-image's Zhang-Suen (``skeletonize(method="zhang")``) for the skeleton
stage and pyastar2d's grid A* for queries. Prints a Markdown table; ``--out`` also writes it to a file.

    python benchmarks/bench_planning.py [--quick] [--out table.md]
"""

from __future__ import annotations

import argparse
from functools import partial
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from peers import pyastar2d_path  # benchmarks/peers.py, beside this script
from skimage.morphology import skeletonize
from timing import emit, median_ms  # benchmarks/timing.py, beside this script

from companion.maps.dungeon import DungeonParams, generate_dungeons
from companion.maps.grid import OccupancyGrid
from companion.maps.regions import sample_queries
from companion.roadmap.build import build_roadmap
from companion.roadmap.graph import Roadmap
from companion.roadmap.grid_astar import grid_astar
from companion.roadmap.maprm import build_maprm
from companion.roadmap.polygons import obstacle_polygons
from companion.skeleton import ZhangSuenSkeletonizer, get_skeletonizer


class _PythonAStar:
    """The query search as it was before companion.roadmap.search: Roadmap._astar, pure Python."""

    def __init__(self, rm: Roadmap) -> None:
        self.rm = rm

    def path(self, s: int, g: int, *, clearance_weight: float = 0.0) -> SimpleNamespace:
        return SimpleNamespace(chain=self.rm._astar(s, g)[0])


def _before(rm: Roadmap) -> Roadmap:
    """A copy of ``rm`` whose queries join and search as before companion.roadmap.search: the joins with the
    exact segment test only, the search with the pure-Python A* (the 'before' row)."""
    old = Roadmap(rm.grid, rm.vertices_rc, rm.edges, method=rm.method)
    old.__dict__["search"] = _PythonAStar(old)  # replaces the cached compiled search
    return old


def bench_size(size: int, n_maps: int, n_queries: int, repeats: int, seed: int) -> dict[str, float]:
    params = DungeonParams() if size == 64 else DungeonParams().scaled(size)
    maps, _ = generate_dungeons(n_maps, seed=seed, params=params)
    rng = np.random.default_rng(seed)
    zs = ZhangSuenSkeletonizer()
    skelunet = get_skeletonizer("skelunet")  # ships in the package
    rows: dict[str, list[float]] = {}

    def add(key: str, value: float) -> None:
        rows.setdefault(key, []).append(value)

    for m in maps:
        grid = OccupancyGrid.from_obstacles(m)
        free = grid.free.copy()
        add("skimage zhang (peer)", median_ms(lambda free=free: skeletonize(free, method="zhang"), repeats))
        add("skelunet skeleton", median_ms(partial(skelunet.skeletonize, grid.free), repeats))
        builds = [build_roadmap(grid, zs) for _ in range(repeats)]
        for stage in ("skeleton", "graph", "regions", "repair"):
            add(f"zs {stage}", float(np.median([b.timings_ms[stage] for b in builds])))
        # The obstacle polygons are no build stage any more (Roadmap.obstacles traces them on first use).
        add("zs polygons (on first use)", median_ms(partial(obstacle_polygons, grid.occupied), repeats))
        add(
            "zs build (skeleton+graph)",
            float(np.median([b.timings_ms["skeleton"] + b.timings_ms["graph"] for b in builds])),
        )
        add("zs build with repair", float(np.median([sum(b.timings_ms.values()) for b in builds])))
        rm = builds[0]
        rm_before = _before(rm)
        rm.search.edge_clearances()  # once per roadmap (a distance transform), not per weighted query
        sk_builds = [build_roadmap(grid, skelunet) for _ in range(repeats)]
        add("skelunet build with repair", float(np.median([sum(b.timings_ms.values()) for b in sk_builds])))
        mp = build_maprm(grid, rng=np.random.default_rng(seed), n_samples=max(200, size * size // 40))
        add("maprm build with repair", float(sum(mp.timings_ms.values())))
        for s, g in sample_queries(grid.free, n_queries, rng):
            add("zs roadmap query", median_ms(partial(rm.query, s, g), repeats))
            before = median_ms(partial(rm_before.query, s, g), repeats)
            add("zs roadmap query, pure-Python A* (before)", before)
            add(
                "zs roadmap query, clearance weight 1",
                median_ms(partial(rm.query, s, g, clearance_weight=1.0), repeats),
            )
            add("maprm roadmap query", median_ms(partial(mp.query, s, g), repeats))
            add("pyastar2d grid A* (peer)", median_ms(partial(pyastar2d_path, grid.free, s, g), repeats))
            add("grid A* (ours)", median_ms(partial(grid_astar, grid.free, s, g), repeats))
    return {k: float(np.median(v)) for k, v in rows.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer maps and repeats")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    plan = {64: (20, 10, 15), 256: (5, 8, 5), 1024: (2, 6, 3)}
    if args.quick:
        plan = {64: (5, 5, 5), 256: (2, 4, 3), 1024: (1, 3, 2)}
    results = {size: bench_size(size, *cfg, seed=args.seed) for size, cfg in plan.items()}
    keys: list[str] = []
    for r in results.values():
        keys.extend(k for k in r if k not in keys)
    peers = {"skeleton": "skimage zhang (peer)", "query": "pyastar2d grid A* (peer)"}
    lines = [
        "| stage / method (median ms) | " + " | ".join(f"{s}²" for s in results) + " |",
        "|---|" + "---|" * len(results),
    ]
    for k in keys:
        cells = []
        for r in results.values():
            if k not in r:
                cells.append("–")
                continue
            peer = peers["query"] if "query" in k or "A*" in k else peers["skeleton"]
            ratio = r[k] / r[peer] if peer in r and k != peer else None
            cells.append(f"{r[k]:.3f}" + (f" ({ratio:.2f}×)" if ratio is not None else ""))
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    print("Ratios in parentheses: to skimage's Zhang-Suen (build stages) or pyastar2d (queries), same run.")
    emit(table, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
