"""Skeleton benchmark: SkelUnet (onnxruntime, batch 1) against scikit-image's and OpenCV's Zhang-Suen.

All methods run in the same process on the same generated dungeons at 64², 256² and 1024². The larger maps
keep the paper's scale (0.125 m/cell, rooms of 16–30 cells, corridors 7–13), as a larger building would:
they are mosaics of (size/64)² independent 64² dungeons, whose free space joins across the tile seams; each
cell is the median wall time of one call on one map,
in milliseconds, and the ratio columns divide a peer's time by SkelUnet's (> 1: the learned skeleton is
faster). "SkelUnet" is the network alone (padding, input planes, graph run, crop, on one onnxruntime
thread); "SkelUnet skeleton" is the whole runtime skeletonizer (threshold + ``join_fragments``). The last
column is the F1 of the SkelUnet skeleton against scikit-image's on those maps. Prints a Markdown table;
``--out`` also writes it to a file.

    python benchmarks/bench_skeleton.py [--quick] [--threads 1] [--out table.md]
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
from timing import median_ms  # benchmarks/timing.py, beside this script


def _mosaics(n_maps: int, size: int, seed: int) -> np.ndarray:
    """``n_maps`` maps uint8 (n, size, size), 1 = obstacle, each a grid of independent 64² dungeons."""
    from companion.maps.dungeon import generate_dungeons

    k = size // 64
    tiles, _ = generate_dungeons(n_maps * k * k, seed=seed)
    return tiles.reshape(n_maps, k, k, 64, 64).transpose(0, 1, 3, 2, 4).reshape(n_maps, size, size)


def main(argv: list[str] | None = None) -> int:
    import cv2
    from skimage.morphology import skeletonize

    from companion.skeleton.inference import OnnxSkelUnet
    from companion.skeleton.skelunet import DEFAULT_MODEL_PATH, MODELS_DIR, SkelUnetSkeletonizer

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    parser.add_argument("--threads", type=int, default=1, help="onnxruntime intra-op threads (default 1)")
    parser.add_argument("--seed", type=int, default=7, help="seed of the generated maps")
    parser.add_argument("--out", type=Path, help="also write the table here")
    args = parser.parse_args(argv)

    models = {"SkelUnet": OnnxSkelUnet(DEFAULT_MODEL_PATH, threads=args.threads)}
    paper_path = MODELS_DIR / "skelunet-paper.onnx"
    if paper_path.is_file():
        models["SkelUnet-paper"] = OnnxSkelUnet(paper_path, threads=args.threads)
    skeletonizer = SkelUnetSkeletonizer(DEFAULT_MODEL_PATH)
    rows = []
    for size in (64, 256, 1024):
        n_maps = 2 if size == 1024 else 5
        maps = _mosaics(n_maps, size, args.seed)
        if size == 64:
            repeats, warmup = (200, 20) if args.quick else (2000, 200)
        elif size == 256:
            repeats, warmup = (5, 1) if args.quick else (50, 5)
        else:
            repeats, warmup = (1, 0) if args.quick else (5, 1)
        times: dict[str, list[float]] = {}
        counts = np.zeros(3)
        for m in maps:
            free = m == 0
            free_u8 = free.astype(np.uint8) * 255
            obstacle = m[None].astype(np.float32)
            fns: dict[str, Callable[[], object]] = {
                "skimage zhang": lambda f=free: skeletonize(f, method="zhang"),
                # OpenCV treats the image border as part of the shape: pad with obstacle like skimage does.
                "OpenCV thinning": lambda f=free_u8: cv2.ximgproc.thinning(
                    cv2.copyMakeBorder(f, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0),
                    thinningType=cv2.ximgproc.THINNING_ZHANGSUEN,
                ),
            }
            for name, runner in models.items():
                fns[name] = lambda r=runner, o=obstacle: r.probability_batch(o)
            fns["SkelUnet skeleton"] = lambda f=free, s=skeletonizer: s.skeletonize(f)
            pred = skeletonizer.skeletonize(free)
            target = skeletonize(free, method="zhang")
            counts += [(pred & target).sum(), (pred & ~target).sum(), (~pred & target).sum()]
            for name, fn in fns.items():
                times.setdefault(name, []).append(median_ms(fn, repeats, warmup))
        f1 = 2 * counts[0] / max(2 * counts[0] + counts[1] + counts[2], 1)
        rows.append((size, {k: float(np.median(v)) for k, v in times.items()}, float(f1)))

    names = list(rows[0][1])
    cols = ["map", *(f"{n} (ms)" for n in names), "skimage / SkelUnet", "OpenCV / SkelUnet"]
    cols.append("skimage / SkelUnet skeleton")
    if "SkelUnet-paper" in names:
        cols.append("skimage / SkelUnet-paper")
    cols.append("F1 vs skimage")
    head = "| " + " | ".join(cols) + " |"
    lines = [
        f"bench_skeleton: median ms per call, batch 1, onnxruntime threads {args.threads}, "
        f"{os.cpu_count()} CPUs, model {DEFAULT_MODEL_PATH.name}",
        "",
        head,
        "|" + "---|" * len(cols),
    ]
    for size, t, f1 in rows:
        cells = [f"{size}²"] + [f"{t[n]:.3f}" for n in names]
        cells += [f"{t['skimage zhang'] / t['SkelUnet']:.2f}", f"{t['OpenCV thinning'] / t['SkelUnet']:.2f}"]
        cells.append(f"{t['skimage zhang'] / t['SkelUnet skeleton']:.2f}")
        if "SkelUnet-paper" in t:
            cells.append(f"{t['skimage zhang'] / t['SkelUnet-paper']:.2f}")
        cells.append(f"{f1:.4f}")
        lines.append("| " + " | ".join(cells) + " |")
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
