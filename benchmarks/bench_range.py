"""The validity range outside the training maps: the runtime skeleton with and without the narrow and
wall-share bounds, per map family.

For each family of maps the network never saw (``companion.maps.indoor``'s families at 64², mazes and
random obstacle fields at 256² like MovingAI's benchmark sets, the shared ROS and MovingAI maps at native
size and BARN's 30² grids where ``../shared/data`` exists) and for the network's own regime (dungeons,
tiled mosaics), it runs
``SkelUnetSkeletonizer`` twice: with the model's whole range (``after``) and with the too-wide bound only
(``min_region_width_cells=None, max_wall_share=None``: ``before``). It prints, per family: the maps where a
region lies outside the new bounds only, the share of the free cells in such regions, the runtime
skeleton's F1 against scikit-image's Zhang-Suen (pooled counts), and the median per map of the runtime
skeleton's time over scikit-image's (each the median of three calls, one onnxruntime thread).

    python benchmarks/bench_range.py [--count 100] [--seed 2028] [--out t.md]
"""

from __future__ import annotations

import argparse
from functools import partial
from pathlib import Path

import numpy as np
from skimage.morphology import skeletonize
from timing import median_ms  # benchmarks/timing.py, beside this script

from companion.learning.metrics import confusion_counts
from companion.maps.dungeon import generate_dungeons
from companion.maps.grid import OccupancyGrid
from companion.maps.indoor import FAMILIES, generate_indoor_map
from companion.maps.io import load_map
from companion.maps.maze import generate_maze
from companion.skeleton.skelunet import SkelUnetSkeletonizer

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
MOVINGAI = ("den312d", "ht_chantry", "random-64-64-20", "room-64-64-8", "warehouse-10-20-10-2-1")


_CALLS = 3  # timed calls per map and method (median)


def _counts(pred: np.ndarray, target: np.ndarray) -> np.ndarray:
    """TP, FP, FN of one map (``companion.learning.metrics.confusion_counts``)."""
    tp, fp, _, fn = confusion_counts(pred[None], target[None])[0]
    return np.array([tp, fp, fn], dtype=float)


def family_row(
    name: str, frees: list[np.ndarray], after: SkelUnetSkeletonizer, before: SkelUnetSkeletonizer
) -> str:
    counts = {"before": np.zeros(3), "after": np.zeros(3)}
    ratios: dict[str, list[float]] = {"before": [], "after": []}
    maps_out = cells_out = cells = 0
    for free in frees:
        target = skeletonize(free)
        peer = median_ms(partial(skeletonize, free), _CALLS)
        for tag, skel in (("before", before), ("after", after)):
            out = skel.skeletonize(free)
            counts[tag] += _counts(out, target)
            ratios[tag].append(median_ms(partial(skel.skeletonize, free), _CALLS) / peer)
        extra = int(after.outside_range(free).sum() - before.outside_range(free).sum())
        maps_out += int(extra > 0)
        cells_out += extra
        cells += int(free.sum())

    def f1(c: np.ndarray) -> float:
        return 2 * c[0] / max(2 * c[0] + c[1] + c[2], 1.0)

    share = cells_out / max(cells, 1)
    f1s = f"{f1(counts['before']):.3f} | {f1(counts['after']):.3f}"
    times = f"{np.median(ratios['before']):.2f} | {np.median(ratios['after']):.2f}"
    return f"| {name} | {len(frees)} | {maps_out} | {share:.2f} | {f1s} | {times} |"


def _grid_free(obstacle: np.ndarray) -> np.ndarray:
    return obstacle == 0


def families(count: int, seed: int) -> dict[str, list[np.ndarray]]:
    rng = np.random.default_rng(seed)
    out: dict[str, list[np.ndarray]] = {}
    for fam in FAMILIES:
        out[f"indoor {fam} 64²"] = [_grid_free(generate_indoor_map(fam, rng)) for _ in range(count)]
    seeds = (seed, seed + 1)
    out["mazes 256², corridors 1–6"] = [
        _grid_free(generate_maze(256, c, np.random.default_rng(s))) for c in range(1, 7) for s in seeds
    ]
    out["mazes 256², corridors 8–12"] = [
        _grid_free(generate_maze(256, c, np.random.default_rng(s))) for c in (8, 10, 12) for s in seeds
    ]
    out["random obstacles 256², 5–30 %"] = [
        np.random.default_rng(s).random((256, 256)) >= f for f in (0.05, 0.1, 0.2, 0.3) for s in seeds
    ]
    if SHARED.is_dir():
        grids: dict[str, OccupancyGrid] = {
            p.stem: load_map(p) for p in sorted((SHARED / "movingai").glob("*.map"))
        }
        out["shared MovingAI grids (native)"] = [grids[k].free.copy() for k in MOVINGAI if k in grids]
        ros = [load_map(p) for p in sorted((SHARED / "ros_maps").glob("*/*.yaml"))]
        out["shared ROS maps (native)"] = [g.free.copy() for g in ros if g.shape[0] * g.shape[1] >= 64 * 64]
        barn = SHARED / "barn" / "barn_grids_300x30x30.npy"
        if barn.is_file():
            out["BARN 30² grids (shared)"] = [_grid_free(b) for b in np.load(barn)[:count]]
    tiles = [generate_dungeons(t * t, seed=s)[0] for t in (4, 8, 16) for s in seeds]
    out["dungeons 64²"] = [_grid_free(m) for m in generate_dungeons(count, seed=seed)[0]]
    out["tiled dungeons 256²–1024²"] = [
        _grid_free(np.block([[m[i * t + j] for j in range(t)] for i in range(t)]))
        for m, t in zip(tiles, (4, 4, 8, 8, 16, 16), strict=True)
    ]
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=100, help="64² maps per family (default 100)")
    parser.add_argument("--seed", type=int, default=2028, help="seed of the generated maps")
    parser.add_argument("--out", type=Path, help="also write the table here")
    args = parser.parse_args(argv)
    if args.count < 1:
        parser.error("--count must be >= 1")
    after = SkelUnetSkeletonizer(threads=1)
    before = SkelUnetSkeletonizer(threads=1, min_region_width_cells=None, max_wall_share=None)
    lines = [
        "| maps | count | maps with a region outside the new bounds only | share of free cells there | "
        "runtime F1 before | after | time / scikit-image before | after |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, frees in families(args.count, args.seed).items():
        lines.append(family_row(name, frees, after, before))
        print(lines[-1] if len(lines) > 3 else "\n".join(lines), flush=True)
    if args.out is not None:
        args.out.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
