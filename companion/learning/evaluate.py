"""Evaluation of a SkelUnet model on a folder of maps (``skeleton eval``).

For every map the Zhang-Suen target is computed here (scikit-image), the model's probabilities come from
the ONNX fast path, and three things are measured:

1. pixel scores of the raw probabilities at each threshold (per-map mean TP, FP, TN, FN; precision,
   recall, F1), as in the paper's tables, and of the runtime skeleton (threshold 0.5 + the fragment
   join of ``companion.skeleton.join.join_fragments``, row ``0.5+join``);
2. topology agreement: the share of maps whose predicted skeleton has, in every free region, as many
   connected components as the target, for the runtime skeleton and for the raw threshold;
3. query success: on random start/goal pairs of free cells, the share that the SkelUnet roadmap
   (``companion.roadmap.build_roadmap``, k = 6, with and without repair) answers, against grid A*
   and the Zhang-Suen roadmap.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from companion.errors import InputError, MapFormatError, NoPathError
from companion.learning.metrics import pixel_scores, topology_agrees
from companion.maps.grid import PAPER_RESOLUTION_M, OccupancyGrid
from companion.maps.io import MAP_SUFFIXES, load_map
from companion.maps.regions import sample_queries
from companion.maps.resample import resample
from companion.roadmap.build import build_roadmap
from companion.roadmap.graph import DEFAULT_K
from companion.roadmap.grid_astar import grid_astar
from companion.skeleton.classic import zhang_suen
from companion.skeleton.join import join_fragments
from companion.skeleton.skelunet import DEFAULT_THRESHOLD

__all__ = ["EvalOptions", "load_map_folder", "evaluate_maps", "format_report"]


@dataclass(frozen=True)
class EvalOptions:
    """``thresholds``: pixel-score thresholds; ``threshold``: the one used for topology and queries;
    ``pairs_per_map``: random start/goal pairs per map (0 = skip the query test); ``query_maps``: at
    most this many maps get queries (0 = all); ``seed`` seeds the pairs."""

    thresholds: tuple[float, ...] = (DEFAULT_THRESHOLD, 0.99)
    threshold: float = field(
        default=DEFAULT_THRESHOLD,
        metadata={"help": "threshold for topology and queries (scores are printed at 0.5 and 0.99 too)"},
    )
    pairs_per_map: int = field(
        default=4, metadata={"help": "random start/goal pairs per map sharing a free region (0 = no queries)"}
    )
    query_maps: int = field(default=250, metadata={"help": "at most this many maps get queries (0 = all)"})
    seed: int = field(default=0, metadata={"help": "seed of the start/goal pairs"})
    k: int = DEFAULT_K

    def __post_init__(self) -> None:
        for t in (*self.thresholds, self.threshold):
            if not 0.0 < t < 1.0:
                raise InputError(f"thresholds must lie in (0, 1), got {t}")
        if self.pairs_per_map < 0 or self.query_maps < 0:
            raise InputError(
                f"pairs_per_map and query_maps must be >= 0, got {self.pairs_per_map}, {self.query_maps}"
            )
        if self.k < 1:
            raise InputError(f"k must be >= 1, got {self.k}")


def load_map_folder(folder: Path, pattern: str = "*.png") -> tuple[list[str], list[np.ndarray]]:
    """(names, free masks bool (H, W)) of the map files in ``folder`` matching ``pattern`` (any format
    ``load_map`` reads: PNG, ROS YAML as ``'*/*.yaml'``, MovingAI ``.map``, ``.npy``), sorted by name,
    resampled to the paper's 0.125 m/cell."""
    folder = Path(folder)
    if not folder.is_dir():
        raise MapFormatError(f"not a folder of maps: {folder}")
    paths = sorted(p for p in folder.glob(pattern) if p.is_file() and p.suffix.lower() in MAP_SUFFIXES)
    if not paths:
        raise MapFormatError(f"no map files matching {pattern!r} in {folder}")
    frees = []
    for p in paths:
        grid = load_map(p)
        if abs(grid.resolution_m - PAPER_RESOLUTION_M) > 1e-12:
            grid = resample(grid, PAPER_RESOLUTION_M)
        frees.append(np.asarray(grid.free, dtype=bool))
    return [str(p.relative_to(folder)) for p in paths], frees


class _FixedSkeleton:
    """A Skeletonizer that returns a precomputed skeleton (the model already ran)."""

    def __init__(self, name: str, skeleton: np.ndarray) -> None:
        self.name = name
        self._skeleton = skeleton

    def skeletonize(self, free: np.ndarray) -> np.ndarray:
        return self._skeleton


def _probabilities(runner: Any, frees: list[np.ndarray]) -> list[np.ndarray]:
    """Model probabilities per map; maps of one shape run as one batch."""
    out: list[np.ndarray | None] = [None] * len(frees)
    by_shape: dict[tuple[int, int], list[int]] = {}
    for i, f in enumerate(frees):
        by_shape.setdefault(f.shape, []).append(i)
    for idx in by_shape.values():
        prob = runner.probability_batch(np.stack([~frees[i] for i in idx]))
        for i, p in zip(idx, prob, strict=True):
            out[i] = p * frees[i]
    return [p for p in out if p is not None]


def _query_success(
    frees: list[np.ndarray], joined: list[np.ndarray], raw: list[np.ndarray], opts: EvalOptions
) -> dict[str, Any]:

    rng = np.random.default_rng(opts.seed)
    n_maps = len(frees) if opts.query_maps == 0 else min(opts.query_maps, len(frees))
    counts = {
        "pairs": 0,
        "astar": 0,
        "skelunet_repair": 0,
        "skelunet_no_repair": 0,
        "skelunet_raw_no_repair": 0,
        "zhang_suen_repair": 0,
    }
    lengths = {"astar": 0.0, "skelunet_repair": 0.0}
    both = 0
    t0 = time.perf_counter()
    for i in range(n_maps):
        free = frees[i]
        if np.count_nonzero(free) < 2:
            continue
        grid = OccupancyGrid(free=free)
        maps = {
            "skelunet_repair": build_roadmap(
                grid, _FixedSkeleton("skelunet", joined[i]), k=opts.k, repair=True
            ),
            "skelunet_no_repair": build_roadmap(
                grid, _FixedSkeleton("skelunet", joined[i]), k=opts.k, repair=False
            ),
            "skelunet_raw_no_repair": build_roadmap(
                grid, _FixedSkeleton("skelunet", raw[i]), k=opts.k, repair=False
            ),
            "zhang_suen_repair": build_roadmap(
                grid, _FixedSkeleton("zhang-suen", zhang_suen(free)), k=opts.k, repair=True
            ),
        }
        for s, g in sample_queries(free, opts.pairs_per_map, rng):
            counts["pairs"] += 1
            a_len = None
            try:
                _, a_len = grid_astar(free, s, g)
                counts["astar"] += 1
            except NoPathError:
                pass
            for key, roadmap in maps.items():
                try:
                    res = roadmap.query(s, g)
                except NoPathError:
                    continue
                counts[key] += 1
                if key == "skelunet_repair" and a_len is not None:
                    both += 1
                    lengths["astar"] += a_len
                    lengths["skelunet_repair"] += res.length_px
    n = max(counts["pairs"], 1)
    return {
        "maps": n_maps,
        **counts,
        "success_rate": {k: counts[k] / n for k in counts if k != "pairs"},
        "mean_length_ratio_skelunet_to_astar": (lengths["skelunet_repair"] / lengths["astar"])
        if lengths["astar"] > 0
        else None,
        "pairs_both_solved": both,
        "wall_s": time.perf_counter() - t0,
    }


def evaluate_maps(frees: list[np.ndarray], runner: Any, opts: EvalOptions) -> dict[str, Any]:
    """All metrics for free masks bool (H, W) (any sizes, 0.125 m/cell) under model ``runner``
    (an ``OnnxSkelUnet``). Returns a JSON-able dict."""
    if not frees:
        raise InputError("no maps to evaluate")
    for i, f in enumerate(frees):
        if not f.any():
            raise InputError(f"map {i} has no free space")
    t0 = time.perf_counter()
    probs = _probabilities(runner, frees)
    infer_s = time.perf_counter() - t0
    targets = [zhang_suen(f) for f in frees]
    pixel: dict[str, Any] = {}
    for thr in opts.thresholds:
        scores = _scores_any(probs, targets, thr)
        pixel[f"{thr:g}"] = scores.as_dict()
    raw = [(p >= opts.threshold) & f for p, f in zip(probs, frees, strict=True)]
    t1 = time.perf_counter()
    joined = [join_fragments(s, p, f) for s, p, f in zip(raw, probs, frees, strict=True)]
    join_s = time.perf_counter() - t1
    topo_raw = [topology_agrees(s, t, f) for s, t, f in zip(raw, targets, frees, strict=True)]
    topo = [topology_agrees(s, t, f) for s, t, f in zip(joined, targets, frees, strict=True)]
    joined_scores = _scores_any([j.astype(np.float32) for j in joined], targets, 0.5)
    result: dict[str, Any] = {
        "n_maps": len(frees),
        "threshold": opts.threshold,
        "pixel": pixel,
        "pixel_joined": joined_scores.as_dict(),
        "topology_agreement": float(np.mean(topo)),
        "topology_disagreeing_maps": int(len(topo) - sum(topo)),
        "topology_agreement_raw": float(np.mean(topo_raw)),
        "topology_disagreeing_maps_raw": int(len(topo_raw) - sum(topo_raw)),
        "inference_s": infer_s,
        "join_s": join_s,
    }
    if opts.pairs_per_map > 0:
        result["queries"] = _query_success(frees, joined, raw, opts)
    return result


def _scores_any(probs: list[np.ndarray], targets: list[np.ndarray], thr: float) -> Any:
    if len({p.shape for p in probs}) == 1:
        return pixel_scores(np.stack(probs), np.stack(targets), threshold=thr)
    return _scores_ragged(probs, targets, thr)


def _scores_ragged(probs: list[np.ndarray], targets: list[np.ndarray], thr: float) -> Any:
    """pixel_scores over maps of different sizes: pad each to the largest with background."""
    h = max(p.shape[0] for p in probs)
    w = max(p.shape[1] for p in probs)
    P = np.zeros((len(probs), h, w), dtype=np.float32)
    T = np.zeros((len(probs), h, w), dtype=bool)
    for i, (p, t) in enumerate(zip(probs, targets, strict=True)):
        P[i, : p.shape[0], : p.shape[1]] = p
        T[i, : t.shape[0], : t.shape[1]] = t
    scores = pixel_scores(P, T, threshold=thr)
    # TN counted the padding: report TN over each map's own cells.
    mean_cells = float(np.mean([p.size for p in probs]))
    tn = mean_cells - scores.tp - scores.fp - scores.fn
    return type(scores)(**{**scores.__dict__, "tn": tn})


def format_report(result: dict[str, Any], *, model: str, maps: str) -> str:
    """The human-readable table printed by ``skeleton eval``."""
    lines = [f"SkelUnet evaluation: {model} on {result['n_maps']} maps from {maps}", ""]
    lines.append(
        f"{'threshold':>9} {'TP':>7} {'FP':>7} {'TN':>8} {'FN':>7} {'precision':>9} {'recall':>7} "
        f"{'F1':>7} {'F1/map':>7}"
    )
    for thr, s in result["pixel"].items():
        lines.append(
            f"{thr:>9} {s['tp']:7.1f} {s['fp']:7.1f} {s['tn']:8.1f} {s['fn']:7.1f} {s['precision']:9.4f} "
            f"{s['recall']:7.4f} {s['f1']:7.4f} {s['f1_per_map']:7.4f}"
        )
    j = result["pixel_joined"]
    lines.append(
        f"{'0.5+join':>9} {j['tp']:7.1f} {j['fp']:7.1f} {j['tn']:8.1f} {j['fn']:7.1f} {j['precision']:9.4f} "
        f"{j['recall']:7.4f} {j['f1']:7.4f} {j['f1_per_map']:7.4f}"
    )
    lines.append(
        "  (paper, SkelUnet at 0.5: TP 94.3, FP 9.2, FN 14.5, precision 0.9014, recall 0.8643, F1 0.8792)"
    )
    lines.append("")
    lines.append(
        f"topology agreement at {result['threshold']:g}: {100 * result['topology_agreement']:.2f} % with the "
        f"fragment join ({result['topology_disagreeing_maps']} maps differ), "
        f"{100 * result['topology_agreement_raw']:.2f} % raw "
        f"({result['topology_disagreeing_maps_raw']} differ)"
    )
    q = result.get("queries")
    if q is not None:
        r = q["success_rate"]
        lines.append(
            f"query success on {q['pairs']} random pairs over {q['maps']} maps: "
            f"grid A* {100 * r['astar']:.2f} %, SkelUnet-OSS + repair {100 * r['skelunet_repair']:.2f} %, "
            f"without repair {100 * r['skelunet_no_repair']:.2f} %, "
            f"raw threshold without repair {100 * r['skelunet_raw_no_repair']:.2f} %, "
            f"Zhang-Suen-OSS + repair {100 * r['zhang_suen_repair']:.2f} %"
        )
        ratio = q["mean_length_ratio_skelunet_to_astar"]
        if ratio is not None:
            lines.append(f"  SkelUnet path length / A* length (pairs both solved): {ratio:.3f}")
    return "\n".join(lines)
