"""The shipped models' card: ``companion/skeleton/models/model_card.json``.

One entry per shipped ONNX file, the default model first: architecture, parameter count, dataset seed and
size, loss and optimizer, epochs, training wall time and machine, and the held-out metrics measured by
``skeleton eval`` on the 2,500 test maps.
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path
from typing import Any

from companion.maps.grid import PAPER_RESOLUTION_M
from companion.skeleton.arch import get_arch
from companion.skeleton.skelunet import DEFAULT_THRESHOLD

__all__ = ["model_card_entry", "write_model_card", "machine_description"]


def machine_description() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} CPUs, {platform.system()} {platform.release()}"


def model_card_entry(
    *, onnx_file: str, checkpoint: dict, run: dict, eval_result: dict, dataset_meta: dict, notes: str
) -> dict[str, Any]:
    """One card entry from a ``best.pt`` checkpoint dict, the run's ``run.json``, ``skeleton eval --json``."""
    arch = get_arch(checkpoint["arch"])
    cfg = checkpoint["config"]
    q = eval_result.get("queries", {})
    return {
        "file": onnx_file,
        "arch": arch.name,
        "architecture": repr(arch),
        "n_parameters": arch.n_parameters,
        "input": f"map float32 (N, {len(arch.inputs)}, H', W'): planes {', '.join(arch.inputs)} of the "
        f"obstacle-padded map (companion.skeleton.features); {PAPER_RESOLUTION_M} m/cell",
        "output": "prob float32 (N, 1, h, w): skeleton probability per cell; "
        f"skeleton = prob >= {DEFAULT_THRESHOLD}",
        "target": "scikit-image skeletonize(method='zhang') of the free space",
        "dataset": {
            "seed": dataset_meta.get("seed"),
            "train": dataset_meta.get("train"),
            "test": dataset_meta.get("test"),
            "val": dataset_meta.get("val"),
            "generator": "companion.maps.indoor (64x64, families "
            + ", ".join(f"{k} {v:g}" for k, v in dataset_meta["mix"].items())
            + ")"
            if dataset_meta.get("source") == "indoor"
            else "companion.maps.dungeon (64x64)",
        },
        "training": {
            "loss": cfg["loss"],
            "pos_weight": cfg["pos_weight"],
            "optimizer": cfg["optimizer"],
            "lr": cfg["lr"],
            "lr_final": cfg["lr_final"],
            "schedule": "cosine over the planned epochs",
            "batch_size": cfg["batch_size"],
            "init": "He (Kaiming normal), zero bias",
            "seed": cfg["seed"],
            "epochs_planned": cfg["epochs"],
            "epochs_run": run.get("epochs_run"),
            "best_epoch": checkpoint.get("epoch"),
            "best_val_f1_05": checkpoint.get("val_f1_05"),
            "wall_s": run.get("wall_s"),
            "init_from": cfg.get("init_from") or None,
            "teacher": cfg.get("teacher") or None,
            "teacher_weight": cfg.get("teacher_weight") if cfg.get("teacher") else None,
            "threads": cfg["threads"],
            "device": run.get("device"),
            "machine": machine_description(),
        },
        "held_out": {
            "n_maps": eval_result.get("n_maps"),
            "pixel": eval_result.get("pixel"),
            "pixel_runtime_skeleton_05_join": eval_result.get("pixel_joined"),
            "topology_agreement": eval_result.get("topology_agreement"),
            "topology_agreement_raw_threshold": eval_result.get("topology_agreement_raw"),
            "query_success": q.get("success_rate"),
            "query_pairs": q.get("pairs"),
        },
        "paper": {
            "f1_05": 0.8792,
            "precision_05": 0.9014,
            "recall_05": 0.8643,
            "epochs": 9000,
            "batch": 4096,
        },
        "notes": notes,
    }


def write_model_card(path: Path, entries: list[dict[str, Any]]) -> Path:
    path = Path(path)
    path.write_text(json.dumps({"schema": "skelnav.model_card/1", "models": entries}, indent=2) + "\n")
    return path
