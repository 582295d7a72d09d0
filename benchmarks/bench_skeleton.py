"""Skeleton benchmark: SkelUnet (onnxruntime, batch 1) against scikit-image's and OpenCV's Zhang-Suen.

All methods run in the same process on the same generated dungeons at 64² and on 256² to 2048² mosaics. The
larger maps keep the paper's scale (0.125 m/cell, rooms of 16–30 cells, corridors 7–13), as a larger
building would: they are mosaics of (size/64)² independent 64² dungeons (1024²: 16 × 16 tiles), whose free
space joins across the tile seams: the network's own regime (no region is wider than its validity range, so
nothing falls back to Zhang-Suen; the ``fallback`` column counts such regions and must read 0).

Timing: every method is called once per round, the methods interleaved, so that load from other processes
on a shared machine hits all of them alike; each cell is the median over rounds and maps, in milliseconds.
Each thread count is one row per size: onnxruntime's intra-op threads and OpenCV's threads both set to it
(scikit-image is single-threaded). "network" is the SkelUnet graph alone (padding, input planes, graph run,
crop); "join" is ``join_fragments`` on the network's probabilities, given the free regions as the
runtime skeleton's validity check labels them (their labelling, one OpenCV pass, counts in "skeleton"
only: ~2 ms at 1024²; ``bench_scale.py`` times the join both ways); "skeleton" is the whole runtime
skeletonizer (network + validity check + threshold + join). Ratio columns divide a peer's time by
SkelUnet's (> 1: SkelUnet is faster). F1 is the runtime skeleton's against scikit-image's on those maps.
``--model PATH`` (repeatable) adds candidate graphs: their network time, its ratio to the default's, and
their runtime skeleton's F1. Prints Markdown tables; ``--out`` also writes them to a file.

    python benchmarks/bench_skeleton.py [--quick] [--threads 1 2] [--model runs/quant/int8.onnx] [--out t.md]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from timing import emit  # benchmarks/timing.py, beside this script

SIZES = (64, 256, 512, 1024, 2048)


def _mosaics(n_maps: int, size: int, seed: int) -> np.ndarray:
    """``n_maps`` maps uint8 (n, size, size), 1 = obstacle, each a grid of independent 64² dungeons."""
    from companion.maps.dungeon import generate_dungeons

    k = size // 64
    tiles, _ = generate_dungeons(n_maps * k * k, seed=seed)
    return tiles.reshape(n_maps, k, k, 64, 64).transpose(0, 1, 3, 2, 4).reshape(n_maps, size, size)


def _interleaved_ms(fns: dict[str, Callable[[], object]], rounds: int, warmup: int) -> dict[str, list[float]]:
    """Wall times in ms of each of ``fns``, called in turn ``rounds`` times after ``warmup`` untimed turns."""
    for _ in range(warmup):
        for fn in fns.values():
            fn()
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            t = time.perf_counter()
            fn()
            times[name].append((time.perf_counter() - t) * 1e3)
    return times


def _f1(pred: np.ndarray, target: np.ndarray) -> np.ndarray:
    return np.array([(pred & target).sum(), (pred & ~target).sum(), (~pred & target).sum()], dtype=float)


def main(argv: list[str] | None = None) -> int:
    import cv2
    from skimage.morphology import skeletonize

    from companion.skeleton.inference import OnnxSkelUnet
    from companion.skeleton.join import join_fragments
    from companion.skeleton.skelunet import DEFAULT_MODEL_PATH, DEFAULT_THRESHOLD, SkelUnetSkeletonizer

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer rounds (a smoke run)")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="thread counts (default 1 2)")
    parser.add_argument(
        "--sizes", type=int, nargs="+", default=list(SIZES), help="map sides (multiples of 64)"
    )
    parser.add_argument("--model", type=Path, action="append", default=[], help="candidate graph to time too")
    parser.add_argument("--seed", type=int, default=7, help="seed of the generated maps")
    parser.add_argument("--out", type=Path, help="also write the tables here")
    args = parser.parse_args(argv)
    if any(t < 1 for t in args.threads) or any(s < 64 or s % 64 for s in args.sizes):
        parser.error("threads must be >= 1 and sizes positive multiples of 64")

    rows, cand_rows = [], []
    for size in args.sizes:
        n_maps = 2 if size >= 1024 else 5
        maps = _mosaics(n_maps, size, args.seed)
        if size <= 64:
            rounds, warmup = (100, 10) if args.quick else (1000, 100)
        elif size <= 256:
            rounds, warmup = (5, 1) if args.quick else (40, 4)
        else:
            rounds, warmup = (1, 1) if args.quick else (6, 1)
        for threads in args.threads:
            cv2.setNumThreads(threads)
            skel = SkelUnetSkeletonizer(DEFAULT_MODEL_PATH, device="cpu", threads=threads)
            cands = {p.name: OnnxSkelUnet(p, threads=threads, device="cpu") for p in args.model}
            times: dict[str, list[float]] = {}
            counts = np.zeros(3)
            cand_counts = {name: np.zeros(3) for name in cands}
            fallback = 0
            for m in maps:
                free = m == 0
                free_u8 = free.astype(np.uint8) * 255
                obstacle = m[None]
                prob = skel.runner.probability_batch(obstacle)[0]
                raw = (prob >= DEFAULT_THRESHOLD) & free
                # The free regions, as the runtime skeleton's validity check labels them and hands the join.
                n_regions, labels = cv2.connectedComponents(free.view(np.uint8), connectivity=8)
                regions = (labels, n_regions - 1)
                fns: dict[str, Callable[[], object]] = {
                    "skimage": lambda f=free: skeletonize(f, method="zhang"),
                    # OpenCV treats the image border as part of the shape: pad with obstacle as skimage does.
                    "OpenCV": lambda f=free_u8: cv2.ximgproc.thinning(
                        cv2.copyMakeBorder(f, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0),
                        thinningType=cv2.ximgproc.THINNING_ZHANGSUEN,
                    ),
                    "network": lambda o=obstacle, s=skel: s.runner.probability_batch(o),
                    "join": lambda r=raw, p=prob, f=free, g=regions: join_fragments(r, p, f, regions=g),
                    "skeleton": lambda f=free, s=skel: s.skeletonize(f),
                }
                for name, runner in cands.items():
                    fns[name] = lambda r=runner, o=obstacle: r.probability_batch(o)
                target = skeletonize(free, method="zhang")
                counts += _f1(skel.skeletonize(free), target)
                fallback += skel.fallback_regions
                for name, runner in cands.items():
                    cprob = runner.probability_batch(obstacle)[0]
                    cand_counts[name] += _f1(join_fragments((cprob >= 0.5) & free, cprob, free), target)
                for name, v in _interleaved_ms(fns, rounds, warmup).items():
                    times.setdefault(name, []).extend(v)
            med = {k: float(np.median(v)) for k, v in times.items()}
            f1 = 2 * counts[0] / max(2 * counts[0] + counts[1] + counts[2], 1)
            rows.append((size, threads, med, float(f1), fallback))
            for name, c in cand_counts.items():
                cf1 = 2 * c[0] / max(2 * c[0] + c[1] + c[2], 1)
                cand_rows.append((size, threads, name, med[name], med[name] / med["network"], float(cf1)))

    lines = [
        f"bench_skeleton: median ms per call, batch 1, {os.cpu_count()} CPUs, "
        f"model {DEFAULT_MODEL_PATH.name}, methods interleaved",
        "",
        "| map | threads | skimage zhang | OpenCV thinning | SkelUnet network | join | SkelUnet skeleton | "
        "skimage / network | OpenCV / network | skimage / skeleton | OpenCV / skeleton | F1 vs skimage | "
        "fallback |",
        "|" + "---|" * 13,
    ]
    for size, threads, t, f1, fallback in rows:
        cells = [f"{size}²", str(threads)]
        cells += [f"{t[n]:.3f}" for n in ("skimage", "OpenCV", "network", "join", "skeleton")]
        cells += [f"{t[p] / t[n]:.2f}" for n in ("network", "skeleton") for p in ("skimage", "OpenCV")]
        cells += [f"{f1:.4f}", str(fallback)]
        lines.append("| " + " | ".join(cells) + " |")
    if cand_rows:
        lines += [
            "",
            "| map | threads | candidate | network (ms) | / default network | runtime F1 vs skimage |",
        ]
        lines.append("|" + "---|" * 6)
        for size, threads, name, ms, ratio, f1 in cand_rows:
            lines.append(f"| {size}² | {threads} | {name} | {ms:.3f} | {ratio:.3f} | {f1:.4f} |")
    emit("\n".join(lines), args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
