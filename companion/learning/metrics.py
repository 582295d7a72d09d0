"""Pixel and topology metrics of predicted skeletons against Zhang-Suen targets (pure numpy)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["PixelScores", "pixel_scores", "confusion_counts", "topology_agrees"]


@dataclass(frozen=True)
class PixelScores:
    """Per-map mean confusion counts (cells) and the scores of the paper's tables.

    ``precision``, ``recall``, ``f1`` come from the summed counts over all maps (micro average);
    ``f1_per_map`` is the mean of each map's own F1 (a map with no target and no prediction scores 1).
    """

    threshold: float
    n_maps: int
    tp: float
    fp: float
    tn: float
    fn: float
    precision: float
    recall: float
    f1: float
    f1_per_map: float

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.__dict__.items()}


def confusion_counts(pred: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Counts per map: bool (N, H, W) prediction and target → int64 (N, 4) columns TP, FP, TN, FN."""
    pred = np.asarray(pred, dtype=bool)
    target = np.asarray(target, dtype=bool)
    if pred.shape != target.shape or pred.ndim != 3:
        raise ValueError(f"pred and target must share a (N, H, W) shape, got {pred.shape}, {target.shape}")
    tp = (pred & target).sum(axis=(1, 2))
    fp = (pred & ~target).sum(axis=(1, 2))
    fn = (~pred & target).sum(axis=(1, 2))
    tn = pred[0].size - tp - fp - fn
    return np.stack([tp, fp, tn, fn], axis=1).astype(np.int64)


def pixel_scores(prob: np.ndarray, target: np.ndarray, *, threshold: float) -> PixelScores:
    """Scores of skeleton probabilities float (N, H, W) at ``threshold`` against bool targets (N, H, W)."""
    counts = confusion_counts(np.asarray(prob) >= threshold, target)
    tp, fp, tn, fn = (counts[:, i].astype(np.float64) for i in range(4))
    stp, sfp, sfn = tp.sum(), fp.sum(), fn.sum()
    precision = stp / (stp + sfp) if stp + sfp > 0 else 0.0
    recall = stp / (stp + sfn) if stp + sfn > 0 else 0.0
    f1 = 2 * stp / (2 * stp + sfp + sfn) if stp + sfp + sfn > 0 else 1.0
    denom = 2 * tp + fp + fn
    per_map = np.where(denom > 0, 2 * tp / np.maximum(denom, 1), 1.0)
    n = len(counts)
    return PixelScores(
        threshold=float(threshold),
        n_maps=n,
        tp=float(tp.mean()) if n else 0.0,
        fp=float(fp.mean()) if n else 0.0,
        tn=float(tn.mean()) if n else 0.0,
        fn=float(fn.mean()) if n else 0.0,
        precision=float(precision),
        recall=float(recall),
        f1=float(f1),
        f1_per_map=float(per_map.mean()) if n else 0.0,
    )


def topology_agrees(pred: np.ndarray, target: np.ndarray, free: np.ndarray) -> bool:
    """True when, in every free region (8-connected) of ``free``, the predicted skeleton has as many
    8-connected components as the target skeleton. All arrays bool (H, W)."""
    n_regions, regions = cv2.connectedComponents(np.asarray(free, dtype=np.uint8), connectivity=8)
    counts = []
    for mask in (pred, target):
        n, labels = cv2.connectedComponents(np.asarray(mask & free, dtype=np.uint8), connectivity=8)
        per_region = np.zeros(n_regions, dtype=np.int64)
        if n > 1:
            # Each skeleton component lies in one free region (it is 8-connected inside free space).
            comp_region = np.zeros(n, dtype=np.int64)
            comp_region[labels.ravel()] = regions.ravel()
            np.add.at(per_region, comp_region[1:], 1)
        counts.append(per_region[1:])
    return bool(np.array_equal(counts[0], counts[1]))
