"""Planning at scale: roadmap builds on nav2-sized maps, the SkelUnet fragment join, grid A*.

Prints Markdown tables of medians with ratios to peers measured in the same run:

* roadmap build per stage (skeleton, graph, regions, repair) of ``skelunet`` and ``zhang-suen``
  (``make_planner(method).prepare(grid)``) against scikit-image's Zhang-Suen
  (``skeletonize(method="zhang")``) of the same grid, on two stand-ins of navigation2's maps (the depot,
  604 × 307 at 0.05 m, and the warehouse, 1674 × 1006 at 0.03 m; the nav2 maps themselves are not shipped:
  the stand-ins tile the project's indoor maps and upsample them to that size and cell; the warehouse
  also with a scan's noise, 0.5 % of its cells flipped each way), on the shared
  ROS and MovingAI maps at native size, on two 512² grids like MovingAI's benchmark sets (random 20 %
  obstacles, a maze with 2-wide corridors), on a 768² open field of discs (its large region wider than the
  network's range: Zhang-Suen there, the network only around what is in range), and on a 1024² map tiled
  from 16 × 16 paper-style dungeons (the network's own regime);
* the fragment join (``join_fragments``) against the network's forward pass on a 1024² map tiled from
  16 × 16 paper-style 64² dungeons, labelling the free regions itself and given them (as the runtime
  skeleton calls it, with the regions its validity check labelled);
* grid A* (``grid_astar``) against pyastar2d (C++) and the pure-Python A* this project used before, on
  dungeons of 64², 256² and 1024².

    python benchmarks/bench_scale.py [--quick] [--repeats N] [--threads N] [--only build|join|astar] [--large]
        [--out F]

``--threads`` sets onnxruntime's intra-op threads for the SkelUnet network and OpenCV's threads (labelling,
distance transforms); scikit-image and the rest of the builds run on one thread either way.
"""

from __future__ import annotations

import argparse
import heapq
import math
import sys
import time
from functools import partial
from pathlib import Path

import cv2
import numpy as np
from peers import pyastar2d_path  # benchmarks/peers.py, beside this script
from skimage.morphology import skeletonize
from timing import emit, median_ms  # benchmarks/timing.py, beside this script

from companion.maps.dungeon import DungeonParams, generate_dungeons
from companion.maps.grid import OccupancyGrid
from companion.maps.indoor import generate_indoor_map
from companion.maps.io import load_map
from companion.maps.maze import generate_maze
from companion.maps.regions import PATH_CONNECTIVITY, free_regions
from companion.roadmap.grid_astar import grid_astar
from companion.roadmap.planners import PlannerOptions, make_planner

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
STAGES = ("skeleton", "graph", "regions", "repair")
PAPER_M = 0.125


def nav2_stand_in(shape: tuple[int, int], resolution_m: float, seed: int) -> OccupancyGrid:
    """A map of ``shape`` cells at ``resolution_m`` with indoor character: 64² indoor maps (house,
    warehouse, clutter, dungeon) at the paper's 0.125 m tiled over the same extent, doors cut between
    neighbouring tiles, upsampled (nearest) to ``resolution_m`` and cropped to ``shape``."""
    import cv2

    rng = np.random.default_rng(seed)
    h_m, w_m = shape[0] * resolution_m, shape[1] * resolution_m
    th, tw = math.ceil(h_m / PAPER_M / 64), math.ceil(w_m / PAPER_M / 64)
    fams = ("house", "warehouse", "clutter", "dungeon")
    tiles = [
        [generate_indoor_map(fams[int(rng.integers(len(fams)))], rng) for _ in range(tw)] for _ in range(th)
    ]
    coarse = np.block(tiles)
    for i in range(th):  # doors 8 cells wide through the tile seams, so the map holds a few big regions
        for j in range(tw):
            r, c = i * 64 + 28, j * 64 + 28
            if j + 1 < tw:
                coarse[r : r + 8, (j + 1) * 64 - 12 : (j + 1) * 64 + 12] = 0
            if i + 1 < th:
                coarse[(i + 1) * 64 - 12 : (i + 1) * 64 + 12, c : c + 8] = 0
    coarse[0] = coarse[-1] = coarse[:, 0] = coarse[:, -1] = 1
    f = PAPER_M / resolution_m
    fine = cv2.resize(coarse, (round(coarse.shape[1] * f), round(coarse.shape[0] * f)), interpolation=0)
    return OccupancyGrid.from_obstacles(fine[: shape[0], : shape[1]], resolution_m=resolution_m)


def with_scan_noise(grid: OccupancyGrid, fraction: float, seed: int) -> OccupancyGrid:
    """``grid`` with a scanned map's noise: ``fraction`` of the cells flipped to occupied (speckle in the
    free space) and as many to free (specks of free space inside walls and outside the building, each
    its own free region), at random."""
    rng = np.random.default_rng(seed)
    occupied = grid.occupied | (rng.random(grid.shape) < fraction)
    occupied &= ~(rng.random(grid.shape) < fraction)
    return OccupancyGrid.from_obstacles(occupied.astype(np.uint8), resolution_m=grid.resolution_m)


def random_obstacles(size: int, fraction: float, seed: int) -> OccupancyGrid:
    """A ``size``² grid, ``fraction`` of its cells occupied at random (as MovingAI's random-512-512-20)."""
    rng = np.random.default_rng(seed)
    return OccupancyGrid.from_obstacles((rng.random((size, size)) < fraction).astype(np.uint8))


def maze(size: int, corridor: int, seed: int) -> OccupancyGrid:
    """A ``size``² perfect maze with corridors ``corridor`` cells wide and walls one cell thick (as
    MovingAI's maze-512-512-2)."""
    return OccupancyGrid.from_obstacles(generate_maze(size, corridor, np.random.default_rng(seed)))


def open_discs(size: int, seed: int) -> OccupancyGrid:
    """A ``size``² open field with ``size // 12`` disc obstacles of radius 8 to ``size // 10`` cells (the
    open character of MovingAI's game maps): its large region is wider than the network's range, so it
    gets Zhang-Suen, and pockets between overlapping discs may be in range."""
    rng = np.random.default_rng(seed)
    occupied = np.zeros((size, size), np.uint8)
    for _ in range(size // 12):
        col, row = rng.integers(0, size, 2)
        cv2.circle(occupied, (int(col), int(row)), int(rng.integers(8, size // 10)), 1, -1)
    return OccupancyGrid.from_obstacles(occupied)


def shared_maps() -> dict[str, OccupancyGrid]:
    """The shared ROS maps and MovingAI maps at native size (those with at least 64² cells)."""
    out: dict[str, OccupancyGrid] = {}
    for p in sorted((SHARED / "ros_maps").glob("*/*.yaml")) + sorted((SHARED / "movingai").glob("*.map")):
        g = load_map(p)
        if g.shape[0] * g.shape[1] >= 64 * 64:
            out[p.parent.name if p.suffix == ".yaml" else p.stem] = g
    return out


def bench_build(grid: OccupancyGrid, repeats: int, threads: int) -> dict[str, float]:
    """Each repeat times the peer and both builds in turn (interleaved), so that a burst of load from
    other processes hits the rows alike."""
    row: dict[str, float] = {}
    free = grid.free.copy()
    planners = {
        tag: make_planner(method, PlannerOptions(skelunet_threads=threads))
        for method, tag in (("skelunet", "oss"), ("zhang-suen", "zs"))
    }
    skeletonize(free, method="zhang")
    for planner in planners.values():
        planner.prepare(grid)  # warm-up: model load, caches
    peer: list[float] = []
    runs: dict[str, list[dict[str, float]]] = {tag: [] for tag in planners}
    for _ in range(repeats):
        t = time.perf_counter()
        skeletonize(free, method="zhang")
        peer.append((time.perf_counter() - t) * 1e3)
        for tag, planner in planners.items():
            runs[tag].append(planner.prepare(grid))
    row["skimage zhang (peer)"] = float(np.median(peer))
    for tag, done in runs.items():
        for stage in STAGES:
            row[f"{tag} {stage}"] = float(np.median([r.get(stage, 0.0) for r in done]))
        row[f"{tag} build"] = float(np.median([sum(r.get(s, 0.0) for s in STAGES) for r in done]))
    return row


def tiled_dungeons(tiles: int, seed: int) -> OccupancyGrid:
    maps, _ = generate_dungeons(tiles * tiles, seed=seed)
    rows = [np.concatenate(list(maps[i * tiles : (i + 1) * tiles]), axis=1) for i in range(tiles)]
    return OccupancyGrid.from_obstacles(np.concatenate(rows, axis=0))


def bench_join(repeats: int, seed: int, threads: int) -> dict[str, float]:
    from companion.skeleton.join import join_fragments
    from companion.skeleton.skelunet import SkelUnetSkeletonizer

    grid = tiled_dungeons(16, seed)
    sk = SkelUnetSkeletonizer(threads=threads)
    free = grid.free
    prob = sk.probability(free)
    skel = (prob >= sk.threshold) & free
    # The runtime skeleton hands the join the free regions its validity check labelled (OpenCV, 8-connected).
    n, labels = cv2.connectedComponents(np.ascontiguousarray(free).view(np.uint8), connectivity=8)
    fns = {"network forward (1024²)": partial(sk.probability, free)}
    fns["join_fragments (1024²), labelling the free regions itself"] = partial(
        join_fragments, skel, prob, free
    )
    fns["join_fragments (1024²), given them (as the runtime skeleton calls it)"] = partial(
        join_fragments, skel, prob, free, regions=(labels, n - 1)
    )
    times: dict[str, list[float]] = {name: [] for name in fns}
    for fn in fns.values():
        fn()  # warm-up
    for _ in range(max(repeats, 5)):  # interleaved, as the builds
        for name, fn in fns.items():
            t = time.perf_counter()
            fn()
            times[name].append((time.perf_counter() - t) * 1e3)
    return {name: float(np.median(v)) for name, v in times.items()}


def python_astar(free: np.ndarray, s: tuple[int, int], t: tuple[int, int]) -> float:
    """The pure-Python A* the project shipped before (octile, no corner cutting): its length in cells."""
    rows, cols = free.shape
    w = cols + 2
    padded = np.zeros((rows + 2, w), dtype=np.uint8)
    padded[1:-1, 1:-1] = free
    free_flat = padded.tobytes()
    open_ok = bytearray(free_flat)
    gr, gc = t[0] + 1, t[1] + 1
    dr = np.abs(np.arange(rows + 2, dtype=np.float64) - gr)[:, None]
    dc = np.abs(np.arange(w, dtype=np.float64) - gc)[None, :]
    h = (np.maximum(dr, dc) + (math.sqrt(2) - 1.0) * np.minimum(dr, dc)).ravel().tolist()
    g = [math.inf] * ((rows + 2) * w)
    start, goal = (s[0] + 1) * w + s[1] + 1, gr * w + gc
    diag = ((-w - 1, -w, -1), (-w + 1, -w, 1), (w - 1, w, -1), (w + 1, w, 1))
    g[start] = 0.0
    heap = [(h[start], -0.0, start)]
    while heap:
        _, neg_g, u = heapq.heappop(heap)
        if not open_ok[u]:
            continue
        if u == goal:
            return g[u]
        open_ok[u] = 0
        nv = -neg_g + 1.0
        for d in (-w, w, -1, 1):
            v = u + d
            if open_ok[v] and nv < g[v]:
                g[v] = nv
                heapq.heappush(heap, (nv + h[v], -nv, v))
        nv = -neg_g + math.sqrt(2)
        for d, a, b in diag:
            v = u + d
            if open_ok[v] and free_flat[u + a] and free_flat[u + b] and nv < g[v]:
                g[v] = nv
                heapq.heappush(heap, (nv + h[v], -nv, v))
    return math.inf


def bench_astar(size: int, n_queries: int, repeats: int, seed: int) -> dict[str, float]:
    params = DungeonParams() if size == 64 else DungeonParams().scaled(size)
    maps, _ = generate_dungeons(3, seed=seed, params=params)
    rng = np.random.default_rng(seed)
    acc: dict[str, list[float]] = {}
    for m in maps:
        grid = OccupancyGrid.from_obstacles(m)
        labels, _ = free_regions(grid.free, connectivity=PATH_CONNECTIVITY)
        biggest = np.argmax(np.bincount(labels.ravel())[1:]) + 1
        cells = np.argwhere(labels == biggest)
        for a, b in cells[rng.integers(0, len(cells), size=(n_queries, 2))]:
            s, t = (int(a[0]), int(a[1])), (int(b[0]), int(b[1]))
            acc.setdefault("pyastar2d (peer)", []).append(
                median_ms(partial(pyastar2d_path, grid.free, s, t), repeats)
            )
            acc.setdefault("grid_astar", []).append(median_ms(partial(grid_astar, grid.free, s, t), repeats))
            acc.setdefault("pure-Python A* (before)", []).append(
                median_ms(partial(python_astar, grid.free, s, t), 1)
            )
    return {k: float(np.median(v)) for k, v in acc.items()}


def table(title: str, results: dict[str, dict[str, float]], peer: str) -> str:
    keys: list[str] = []
    for r in results.values():
        keys.extend(k for k in r if k not in keys)
    lines = [f"| {title} | " + " | ".join(results) + " |", "|---|" + "---|" * len(results)]
    for k in keys:
        cells = []
        for r in results.values():
            if k not in r:
                cells.append("–")
                continue
            ratio = f" ({r[k] / r[peer]:.2f}×)" if peer in r and k != peer and r[peer] > 0 else ""
            cells.append(f"{r[k]:.1f}{ratio}")
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repeats, no shared maps")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per build and join (median)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", choices=("build", "join", "astar"), help="run one section")
    ap.add_argument(
        "--threads", type=int, default=1, help="onnxruntime's and OpenCV's threads (default 1; the rest: one)"
    )
    ap.add_argument(
        "--large",
        action="store_true",
        help="also a 3000² stand-in at 0.05 m (a 150 m building; ~1 min a repeat), clean and with scan noise",
    )
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    if args.threads < 1:
        ap.error("--threads must be at least 1")
    cv2.setNumThreads(args.threads)
    reps = 1 if args.quick else args.repeats
    out = []
    if args.only in (None, "build"):
        grids = {
            "depot-like 604×307": nav2_stand_in((307, 604), 0.05, args.seed),
            "warehouse-like 1674×1006": nav2_stand_in((1006, 1674), 0.03, args.seed + 1),
        }
        # The same with 0.5 % of the cells flipped each way, as a scan leaves them (thousands of specks).
        noisy = with_scan_noise(grids["warehouse-like 1674×1006"], 0.005, args.seed)
        grids["warehouse-like, scan noise"] = noisy
        if not args.quick:
            grids.update(shared_maps())
            # Grids unlike any training map, at the size of MovingAI's benchmark sets.
            grids["random 512² (20 %)"] = random_obstacles(512, 0.2, args.seed)
            grids["maze 512² (2-wide)"] = maze(512, 2, args.seed)
            grids["open 768² (discs)"] = open_discs(768, args.seed)
        # The network's own regime (paper-scale rooms, no region falls back to Zhang-Suen).
        grids["tiled 16×16 dungeons 1024²"] = tiled_dungeons(16, args.seed)
        if args.large:
            large = nav2_stand_in((3000, 3000), 0.05, args.seed + 5)
            grids["large 3000² at 0.05 m"] = large
            grids["large, scan noise"] = with_scan_noise(large, 0.005, args.seed + 6)
        builds = {}
        for name, g in grids.items():
            print(f"build {name} {g.shape}", file=sys.stderr, flush=True)
            builds[name] = bench_build(g, reps, args.threads)
        out.append(table("roadmap build (median ms)", builds, "skimage zhang (peer)"))
    if args.only in (None, "join"):
        out.append(
            table(
                "join vs network (median ms)",
                {"tiled 16×16 dungeons": bench_join(reps, args.seed, args.threads)},
                "network forward (1024²)",
            )
        )
    if args.only in (None, "astar"):
        plan = (
            {64: (10, 5), 256: (6, 3), 1024: (3, 1)}
            if not args.quick
            else {64: (4, 3), 256: (3, 1), 1024: (2, 1)}
        )
        res = {f"{s}²": bench_astar(s, q, r, args.seed) for s, (q, r) in plan.items()}
        out.append(table("grid A* query (median ms)", res, "pyastar2d (peer)"))
    head = f"Ratios in parentheses: to the peer row, measured in the same run; {args.threads} thread(s) for "
    head += "onnxruntime and OpenCV.\n\n"
    emit(head + "\n\n".join(out), args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
