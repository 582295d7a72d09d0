"""Learning subcommands: ``dataset make``, ``train``, ``skeleton eval`` and ``skeleton``.

Handlers return an exit code and raise the project's errors for bad input (``companion.cli`` turns them
into one line on stderr). torch is imported only by ``train`` and ``export``: their modules are imported
inside those handlers, so the planning CLI and an install without the ``train`` extra never load it.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from skimage.morphology import skeletonize

from companion.cli_args import add_arguments, from_args
from companion.errors import InputError
from companion.learning.card import model_card_entry, write_model_card
from companion.learning.config import load_config
from companion.learning.dataset import NAV_COUNT, SOURCES, load_dataset, make_dataset
from companion.learning.evaluate import EvalOptions, evaluate_maps, format_report, load_map_folder
from companion.maps.dungeon import generate_dungeons
from companion.maps.grid import PAPER_RESOLUTION_M
from companion.maps.io import load_map
from companion.maps.resample import resample
from companion.skeleton.base import Skeletonizer, get_skeletonizer
from companion.skeleton.features import training_range
from companion.skeleton.inference import OnnxSkelUnet
from companion.skeleton.skelunet import DEFAULT_MODEL_PATH, SkelUnetSkeletonizer

__all__ = [
    "add_commands",
    "DatasetMakeConfig",
    "run_dataset_make",
    "run_train",
    "run_eval",
    "run_skeleton",
    "run_export",
]

SKELETON_METHODS = ("skelunet", "zhang-suen", "medial-axis")


@dataclass(frozen=True, kw_only=True)
class DatasetMakeConfig:
    """``dataset make``; its flags come from these fields."""

    count: int = field(metadata={"help": "maps in the train+test pool (the paper: 12500)"})
    seed: int = field(metadata={"help": "seed of the dungeon generator"})
    out: Path = field(metadata={"help": "output folder"})
    nav_count: int = field(default=NAV_COUNT, metadata={"help": "unseen navigation maps"})
    source: str = field(
        default="dungeon",
        metadata={
            "help": "dungeon: the paper's generator; indoor: half dungeons, half other indoor families",
            "choices": SOURCES,
        },
    )
    progress: bool = field(default=True, metadata={"help": "no progress bar", "flag": "--no-progress"})

    def __post_init__(self) -> None:
        if self.count < 2:
            raise InputError(f"--count must be >= 2, got {self.count}")


def add_commands(sub: argparse._SubParsersAction) -> None:
    ds = sub.add_parser("dataset", help="SkelUnet datasets")
    ds_sub = ds.add_subparsers(dest="dataset_command", required=True)
    mk = ds_sub.add_parser(
        "make", help="generate dungeon maps + Zhang-Suen targets (80/20 split, 250 nav maps)"
    )
    add_arguments(mk, DatasetMakeConfig)
    mk.set_defaults(func=run_dataset_make)

    tr = sub.add_parser("train", help="train SkelUnet (configs/skelunet.toml)")
    tr.add_argument("--config", type=Path, required=True, help="TOML config, e.g. configs/skelunet.toml")
    tr.add_argument("--grid-search", action="store_true", help="the paper's grid: losses × optimizers × lrs")
    tr.add_argument("--arch", help="override train.arch (skelunet-paper | skelunet-fast)")
    tr.add_argument("--epochs", type=int, help="override train.epochs (on resume: the new total)")
    tr.add_argument("--out-dir", help="override train.out_dir")
    tr.add_argument("--max-wall-s", type=float, help="override train.max_wall_s (seconds, 0 = no limit)")
    tr.add_argument("--threads", type=int, help="override train.threads (torch CPU threads)")
    tr.add_argument("--no-resume", action="store_true", help="start fresh even if out_dir holds last.pt")
    tr.set_defaults(func=run_train)

    ex = sub.add_parser("export", help="export a training checkpoint to ONNX and check it against torch")
    ex.add_argument("--checkpoint", type=Path, required=True, help="best.pt or last.pt from train")
    ex.add_argument("--out", type=Path, required=True, help="output .onnx")
    ex.add_argument(
        "--card", type=Path, help="also evaluate and write this file's entry in a model_card.json"
    )
    ex.add_argument("--eval-maps", type=Path, help="held-out map folder for the card (e.g. DATASET/test)")
    ex.add_argument("--notes", default="", help="free text for the card entry")
    ex.set_defaults(func=run_export)

    rg = sub.add_parser(
        "range", help="write a dataset's validity range (features.training_range) into an export's metadata"
    )
    rg.add_argument("--model", type=Path, required=True, help="a SkelUnet .onnx export, rewritten in place")
    rg.add_argument("--dataset", type=Path, required=True, help="the dataset folder it was trained on")
    rg.set_defaults(func=run_range)

    defaults = EvalOptions()
    sk = sub.add_parser("skeleton", help="skeleton of one map (--map), or `skeleton eval` on a folder")
    sk.add_argument("--map", type=Path, help="map file (PNG 255 = obstacle, ROS YAML, MovingAI, .npy)")
    sk.add_argument(
        "--method", choices=SKELETON_METHODS, default="skelunet", help="skeletonizer (default skelunet)"
    )
    sk.add_argument("--out", type=Path, help="output mask PNG of the map's own size (255 = skeleton)")
    sk.add_argument("--model", type=Path, help="SkelUnet .onnx (default: the shipped model)")
    sk.add_argument(
        "--threshold", type=float, default=defaults.threshold, help="SkelUnet probability threshold"
    )
    sk.set_defaults(func=run_skeleton)
    sk_sub = sk.add_subparsers(dest="skeleton_command", required=False)
    ev = sk_sub.add_parser(
        "eval", help="pixel scores, topology agreement and query success on a folder of maps"
    )
    ev.add_argument("--maps", type=Path, required=True, help="folder of maps (PNG: 255 = obstacle)")
    ev.add_argument(
        "--glob",
        default="*.png",
        help="which map files of the folder (default '*.png'): e.g. '*_maze.png' for one family of an "
        "indoor dataset, '*/*.yaml' for ROS maps, '*.map' for MovingAI grids",
    )
    ev.add_argument("--model", type=Path, help="SkelUnet .onnx (default: the shipped model)")
    add_arguments(ev, EvalOptions)
    ev.add_argument("--json", action="store_true", help="print JSON instead of the table")
    ev.set_defaults(func=run_eval)


def run_dataset_make(args: argparse.Namespace) -> int:
    cfg = from_args(DatasetMakeConfig, args)
    path = make_dataset(
        cfg.out,
        count=cfg.count,
        seed=cfg.seed,
        nav_count=cfg.nav_count,
        source=cfg.source,
        progress=cfg.progress,
    )
    meta = json.loads((path.parent / "dataset.json").read_text())
    print(f"wrote {path} (train {meta['train']}, test {meta['test']}, val {meta['val']}, nav {meta['nav']})")
    return 0


def run_train(args: argparse.Namespace) -> int:
    cfg = load_config(args.config)
    changes: dict[str, object] = {}
    if args.arch is not None:
        changes["arch"] = args.arch
    if args.epochs is not None:
        changes["epochs"] = args.epochs
    if args.out_dir is not None:
        changes["out_dir"] = args.out_dir
    if args.max_wall_s is not None:
        changes["max_wall_s"] = args.max_wall_s
    if args.threads is not None:
        changes["threads"] = args.threads
    if changes:
        cfg = cfg.with_train(**changes)
    data = load_dataset(Path(cfg.dataset.dir_path))
    if args.grid_search:
        from companion.learning.grid import grid_search  # torch: only when training

        rows = grid_search(cfg, data)
        best = max(rows, key=lambda r: r["best_val_f1_05"])
        print(
            f"grid search: best {best['loss']}/{best['optimizer']}/lr {best['lr']:g}: "
            f"val F1@0.5 {best['best_val_f1_05']:.4f}; table in {cfg.grid_search.out_dir}/grid.csv"
        )
        return 0
    from companion.learning.train import train  # torch: only when training

    result = train(cfg.train, data, dataset_meta=data.meta, resume=not args.no_resume)
    print(
        f"best val F1@0.5 {result['best_val_f1_05']:.4f} at epoch {result['best_epoch']}; "
        f"{result['epochs_run']} epochs, {result['wall_s']:.0f} s; outputs in {result['out_dir']}"
    )
    return 0


def checkpoint_range(ck: dict) -> dict:
    """The validity range a training checkpoint records (``features.training_range``; checkpoints from
    before its narrow and wall-share bounds hold the too-wide one only), for the export's metadata."""
    if ck.get("train_range") is not None:
        return dict(ck["train_range"])
    if ck.get("train_max_wall_distance_cells") is not None:
        return {"max_wall_distance_cells": int(ck["train_max_wall_distance_cells"])}
    return {}


def run_range(args: argparse.Namespace) -> int:
    """Write the validity range of a dataset's training split into an export's metadata (the graph is
    left as it is): for exports made before the range had all its bounds."""
    import onnx  # build time only

    data = load_dataset(args.dataset)
    seen = training_range(data.train_maps)
    path = Path(args.model)
    OnnxSkelUnet(path)  # a SkelUnet export, or a one-line ModelError
    graph = onnx.load(str(path))
    entry = next(e for e in graph.metadata_props if e.key == "skelunet")
    meta = json.loads(entry.value)
    meta.update(seen)
    entry.value = json.dumps(meta)
    onnx.save(graph, str(path))
    print(f"{path}: validity range {json.dumps(seen)} (from {args.dataset}, {len(data.train_maps)} maps)")
    return 0


def run_export(args: argparse.Namespace) -> int:
    from companion.learning.export import (  # torch: only when training
        export_onnx,
        verify_export,
    )
    from companion.learning.model import load_trained  # torch: only when training

    if args.card is not None and args.eval_maps is None:
        raise InputError("--card needs --eval-maps (the held-out maps to measure)")
    model, arch, ck = load_trained(args.checkpoint)
    meta = {"epoch": ck.get("epoch"), "val_f1_05": ck.get("val_f1_05")}
    meta.update(checkpoint_range(ck))  # the runtime's validity range
    path = export_onnx(model, arch, args.out, extra_meta=meta)
    maps, _ = generate_dungeons(32, seed=12345)
    err = verify_export(model, arch, path, maps)
    print(f"wrote {path} ({path.stat().st_size} bytes); max |onnxruntime - torch| = {err:.2e}")
    if args.card is not None:
        _write_card_entry(args, path, ck)
    return 0


def _write_card_entry(args: argparse.Namespace, onnx_path: Path, ck: dict) -> None:

    run_path = Path(args.checkpoint).parent / "run.json"
    run = json.loads(run_path.read_text()) if run_path.is_file() else {}
    _, frees = load_map_folder(args.eval_maps)
    result = evaluate_maps(frees, OnnxSkelUnet(onnx_path), EvalOptions())
    print(format_report(result, model=str(onnx_path), maps=str(args.eval_maps)))
    entry = model_card_entry(
        onnx_file=onnx_path.name,
        checkpoint=ck,
        run=run,
        eval_result=result,
        dataset_meta=run.get("dataset", {}),
        notes=args.notes,
    )
    card = json.loads(args.card.read_text()) if args.card.is_file() else {"models": []}
    entries = [e for e in card.get("models", []) if e.get("file") != onnx_path.name] + [entry]
    entries.sort(key=lambda e: e.get("file") != DEFAULT_MODEL_PATH.name)
    write_model_card(args.card, entries)
    print(f"updated {args.card}")


def _model_path(path: Path | None) -> Path:

    return DEFAULT_MODEL_PATH if path is None else Path(path)


def run_eval(args: argparse.Namespace) -> int:
    thresholds = tuple(sorted({*EvalOptions().thresholds, float(args.threshold)}))
    opts = from_args(EvalOptions, args, thresholds=thresholds)
    runner = OnnxSkelUnet(_model_path(args.model))
    _, frees = load_map_folder(args.maps, args.glob)
    result = evaluate_maps(frees, runner, opts)
    result["model"] = str(runner.path)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(format_report(result, model=str(runner.path), maps=str(args.maps)))
    return 0


def run_skeleton(args: argparse.Namespace) -> int:
    if args.map is None or args.out is None:
        raise InputError("skeleton needs --map FILE and --out mask.png (or the `eval` subcommand)")

    grid = load_map(args.map)
    if not grid.free.any():
        raise InputError(f"map {args.map} has no free space")
    if args.method == "skelunet":
        skel: Skeletonizer = SkelUnetSkeletonizer(_model_path(args.model), threshold=args.threshold)
    else:
        skel = get_skeletonizer(args.method)
    work = grid if abs(grid.resolution_m - PAPER_RESOLUTION_M) < 1e-12 else resample(grid, PAPER_RESOLUTION_M)
    mask = np.asarray(skel.skeletonize(work.free), dtype=np.bool_)
    if work is not grid:
        h, w = grid.shape
        up = cv2.resize(mask.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST).astype(bool)
        # Nearest-neighbour upsampling thickens the lines: thin them back to one cell inside free space.
        mask = np.asarray(skeletonize(up & grid.free), dtype=bool) & grid.free
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(args.out), mask.astype(np.uint8) * 255):
        raise InputError(f"cannot write {args.out}")
    print(
        f"wrote {args.out}: {int(mask.sum())} skeleton cells on a "
        f"{grid.shape[1]}x{grid.shape[0]} map ({args.method})",
        file=sys.stdout,
    )
    fallback = getattr(skel, "fallback_regions", 0)
    if fallback:
        print(
            f"note: {fallback} free region(s) outside the model's training range (wider, narrower or "
            "more cluttered than its training maps) got the Zhang-Suen skeleton "
            "(docs/skelunet.md, validity range)",
            file=sys.stderr,
        )
    return 0
