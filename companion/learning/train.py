"""SkelUnet training: the paper's losses and optimizers, checkpoints with resume, a CSV + PNG curve.

Everything random is seeded once, in :func:`seed_everything`, from ``TrainConfig.seed``: the He
initialisation, the batch order (a ``torch.Generator`` whose state is checkpointed) and nothing else.
The data are kept in memory as uint8 tensors, padded once as the architecture needs; the validation
maps' F1 at 0.5 is measured every ``eval_every_epochs`` and the best weights are kept (``best.pt``).
"""

from __future__ import annotations

import csv
import functools
import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any, ParamSpec

import numpy as np
import torch
from torch.nn import functional as F
from tqdm import tqdm

from companion.errors import InputError
from companion.learning.config import TrainConfig
from companion.learning.metrics import pixel_scores
from companion.learning.model import (
    build_model,
    count_parameters,
    crop_logits,
    load_checkpoint,
    load_trained,
    predict_prob,
)
from companion.skeleton.arch import get_arch
from companion.skeleton.features import model_input, training_range
from companion.skeleton.inference import OnnxSkelUnet

__all__ = ["seed_everything", "pick_device", "make_loss", "train", "TrainResult"]

CURVE_FIELDS = [
    "epoch",
    "lr",
    "train_loss",
    "val_f1_05",
    "val_f1_099",
    "val_precision_05",
    "val_recall_05",
    "wall_s",
]


def seed_everything(seed: int) -> torch.Generator:
    """The one place torch is seeded; returns the generator that orders the batches."""
    torch.manual_seed(seed)
    gen = torch.Generator()
    gen.manual_seed(seed)
    return gen


def pick_device(name: str) -> torch.device:

    if name == "cuda" and not torch.cuda.is_available():
        raise InputError("train.device is 'cuda' but no CUDA device is available")
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    return torch.device(name)


def make_loss(cfg: TrainConfig, device: torch.device) -> Any:
    """loss(logits, target) for the configured loss; the paper's three are means over cells.

    - ``mse``: mean (t − y)², y = sigmoid(logits);
    - ``bce``: binary cross-entropy on the logits, skeleton cells weighted by ``pos_weight``;
    - ``ws``: the paper's mean((1−t)(t−y)²/c1 + t(t−y)²/(1−c1));
    - ``f1``: 1 − soft F1 of the whole batch, 1 − 2Σyt / (Σy + Σt): the held-out score's own form (counts
      summed over maps), with probabilities for decisions. It spends no capacity on making easy cells
      confident, which a 1,462-parameter network runs short of; a fine-tuning loss (from a BCE start).
    """
    if cfg.loss == "bce":
        pos_weight = torch.tensor([cfg.pos_weight], device=device)

        def bce(logits: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
            return F.binary_cross_entropy_with_logits(logits, t, pos_weight=pos_weight)

        return bce
    if cfg.loss == "mse":

        def mse(logits: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
            return (torch.sigmoid(logits) - t).square().mean()

        return mse
    if cfg.loss == "f1":

        def soft_f1(logits: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
            y = torch.sigmoid(logits)
            return 1.0 - 2.0 * (y * t).sum() / (y.sum() + t.sum()).clamp_min(1e-6)

        return soft_f1
    c1 = cfg.ws_c1

    def ws(logits: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        d2 = (t - torch.sigmoid(logits)).square()
        return ((1 - t) * d2 / c1 + t * d2 / (1 - c1)).mean()

    return ws


class TrainResult(dict):
    """Summary of a run: best epoch, best validation F1, epochs run, wall time, paths."""


def _lr_at(cfg: TrainConfig, epoch: int) -> float:
    """Cosine from lr (epoch 0) to lr_final (last epoch)."""
    if cfg.epochs <= 1 or cfg.lr_final == cfg.lr:
        return cfg.lr
    frac = min(1.0, epoch / (cfg.epochs - 1))
    return cfg.lr_final + 0.5 * (cfg.lr - cfg.lr_final) * (1 + math.cos(math.pi * frac))


def _make_optimizer(cfg: TrainConfig, params: Any) -> Any:

    if cfg.optimizer == "adam":
        return torch.optim.Adam(params, lr=cfg.lr)
    return torch.optim.SGD(params, lr=cfg.lr, momentum=cfg.momentum)


_P = ParamSpec("_P")


def _subnormals_flushed(fn: Callable[_P, TrainResult]) -> Callable[_P, TrainResult]:
    """Run ``fn`` with subnormal floats flushed to zero, and turn that off again afterwards.

    Subnormal floats take a slow path on x86: a converged small net's gradients and Adam moments fall
    into that range, and an epoch of skelunet-paper slowed from 12 to 30 s; flushed to zero, a step is
    2.4x faster on such weights (a no-op for the GPU). The flag is the whole process's (it sets the
    CPU's FTZ/DAZ modes), so it is turned off again afterwards: left on, scipy's cKDTree build recursed
    without end on later planning in the same process (a segfault in the test suite).
    """

    @functools.wraps(fn)
    def run(*args: _P.args, **kwargs: _P.kwargs) -> TrainResult:
        torch.set_flush_denormal(True)
        try:
            return fn(*args, **kwargs)
        finally:
            torch.set_flush_denormal(False)  # torch's default (it has no getter to restore a caller's)

    return run


@_subnormals_flushed
def train(
    cfg: TrainConfig,
    data: Any,
    *,
    dataset_meta: dict | None = None,
    resume: bool = True,
    progress: bool = True,
) -> TrainResult:
    """Train on ``data`` (a ``DatasetSplits``) per ``cfg``; writes into ``cfg.out_dir``:

    ``last.pt`` (everything needed to resume), ``best.pt`` (best validation F1 weights + arch + config),
    ``curve.csv``, ``curve.png``, ``run.json``. With ``resume`` and an existing ``last.pt`` of the same
    architecture, training continues from its epoch. Runs with subnormal floats flushed.
    """
    torch.set_num_threads(cfg.threads)
    arch = get_arch(cfg.arch)
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    gen = seed_everything(cfg.seed)
    device = pick_device(cfg.device)
    # channels-last: oneDNN's convolutions on these 1-32-channel tensors run 1.35-4.6x faster in it on
    # this CPU (benchmarks/bench_train_step.py: one Adam step, both architectures, batch 32 and 128)
    model = build_model(arch).to(device)
    model = model.to(memory_format=torch.channels_last)  # type: ignore[call-overload]  # (missing from the stubs)
    opt = _make_optimizer(cfg, model.parameters())
    loss_fn = make_loss(cfg, device)

    maps = torch.from_numpy(model_input(data.train_maps, arch))
    targets = torch.from_numpy(np.ascontiguousarray(data.train_targets))[:, None]
    if cfg.teacher:
        soft = OnnxSkelUnet(Path(cfg.teacher)).probability_batch(data.train_maps)
        mixed = (1.0 - cfg.teacher_weight) * data.train_targets + cfg.teacher_weight * soft
        targets = torch.from_numpy(mixed.astype(np.float16))[:, None]
    h, w = data.train_targets.shape[1:]
    # The free space the model has seen (how wide, how narrow, how close to walls): exported with it, the
    # runtime's validity range.
    seen_range = training_range(data.train_maps)
    if device.type == "cuda":
        maps, targets = maps.to(device), targets.to(device)
    n = len(maps)
    if n == 0:
        raise InputError("the training split is empty")

    start_epoch, best_f1, best_epoch, wall_before = 0, -1.0, -1, 0.0
    history: list[dict] = []
    last_path = out / "last.pt"
    if resume and last_path.is_file():
        ck = load_checkpoint(last_path)
        if ck["arch"] != arch.name:
            raise InputError(
                f"{last_path} holds {ck['arch']}, config asks for {arch.name}; use another out_dir"
            )
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        gen.set_state(ck["generator"])
        start_epoch, best_f1, best_epoch = ck["epoch"], ck["best_f1"], ck["best_epoch"]
        wall_before, history = ck["wall_s"], ck["history"]
    elif cfg.init_from:
        init_model, init_arch, _ = load_trained(Path(cfg.init_from))
        if init_arch.name != arch.name:
            raise InputError(f"{cfg.init_from} holds {init_arch.name}, config asks for {arch.name}")
        model.load_state_dict(init_model.state_dict())

    t0 = time.perf_counter()
    epoch = start_epoch
    stopped_early = False
    for epoch in range(start_epoch, cfg.epochs):
        lr = _lr_at(cfg, epoch)
        for group in opt.param_groups:
            group["lr"] = lr
        model.train()
        order = torch.randperm(n, generator=gen)
        steps = range(0, n, cfg.batch_size)
        bar: Any = steps
        if progress:
            bar = tqdm(
                steps, desc=f"epoch {epoch + 1}/{cfg.epochs}", unit="batch", mininterval=5.0, leave=False
            )
        loss_sum, loss_n = 0.0, 0
        for i in bar:
            idx = order[i : i + cfg.batch_size]
            x = maps[idx].to(device, torch.float32, non_blocking=True)
            x = x.contiguous(memory_format=torch.channels_last)
            t = targets[idx].to(device, torch.float32, non_blocking=True)
            loss = loss_fn(crop_logits(model(x), h, w), t)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            loss_sum += float(loss.detach()) * len(idx)
            loss_n += len(idx)
            if progress and (i // cfg.batch_size) % 20 == 0:
                bar.set_postfix(loss=f"{loss_sum / loss_n:.4f}", lr=f"{lr:.2e}", refresh=False)
        row: dict[str, Any] = {"epoch": epoch + 1, "lr": lr, "train_loss": loss_sum / max(loss_n, 1)}
        if (epoch + 1) % cfg.eval_every_epochs == 0 or epoch + 1 == cfg.epochs:
            prob = predict_prob(model, data.val_maps, arch, device=device)
            s05 = pixel_scores(prob, data.val_targets, threshold=0.5)
            s99 = pixel_scores(prob, data.val_targets, threshold=0.99)
            row.update(
                val_f1_05=s05.f1, val_f1_099=s99.f1, val_precision_05=s05.precision, val_recall_05=s05.recall
            )
            if s05.f1 > best_f1:
                best_f1, best_epoch = s05.f1, epoch + 1
                torch.save(
                    {
                        "arch": arch.name,
                        "model": model.state_dict(),
                        "epoch": epoch + 1,
                        "val_f1_05": s05.f1,
                        "config": asdict(cfg),
                        "train_range": seen_range,
                    },
                    out / "best.pt",
                )
        wall = wall_before + time.perf_counter() - t0
        row["wall_s"] = wall
        history.append(row)
        torch.save(
            {
                "arch": arch.name,
                "model": model.state_dict(),
                "optimizer": opt.state_dict(),
                "generator": gen.get_state(),
                "epoch": epoch + 1,
                "best_f1": best_f1,
                "best_epoch": best_epoch,
                "wall_s": wall,
                "history": history,
                "config": asdict(cfg),
                "train_range": seen_range,
            },
            out / "last.pt.tmp",
        )
        (out / "last.pt.tmp").replace(last_path)
        _write_curve(out, history)
        if (epoch + 1) % 10 == 0:
            _plot_curve(out, history)
        if progress:
            print(
                f"epoch {epoch + 1}: loss {row['train_loss']:.5f} lr {lr:.2e} "
                f"val F1@0.5 {row.get('val_f1_05', float('nan')):.4f} "
                f"@0.99 {row.get('val_f1_099', float('nan')):.4f} "
                f"best {best_f1:.4f}@{best_epoch} wall {wall:.0f}s",
                flush=True,
            )
        if cfg.max_wall_s > 0 and wall >= cfg.max_wall_s:
            stopped_early = epoch + 1 < cfg.epochs
            break
    _plot_curve(out, history)
    result = TrainResult(
        arch=arch.name,
        n_parameters=count_parameters(model),
        best_epoch=best_epoch,
        best_val_f1_05=best_f1,
        epochs_run=len(history),
        wall_s=history[-1]["wall_s"] if history else 0.0,
        stopped_early=stopped_early,
        device=str(device),
        threads=cfg.threads,
        out_dir=str(out),
        dataset=dataset_meta or {},
    )
    (out / "run.json").write_text(json.dumps(dict(result), indent=2))
    return result


def _write_curve(out: Path, history: list[dict]) -> None:
    with open(out / "curve.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CURVE_FIELDS, extrasaction="ignore")
        writer.writeheader()
        for row in history:
            writer.writerow({k: row.get(k, "") for k in CURVE_FIELDS})


def _plot_curve(out: Path, history: list[dict]) -> None:
    if not history:
        return
    import matplotlib  # loaded only when a curve is drawn; headless backend before pyplot

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = [r["epoch"] for r in history]
    fig, ax1 = plt.subplots(figsize=(7, 4))
    ax1.plot(ep, [r["train_loss"] for r in history], color="tab:blue", label="train loss")
    ax1.set_xlabel("epoch")
    ax1.set_ylabel("train loss", color="tab:blue")
    ax1.set_yscale("log")
    ax2 = ax1.twinx()
    ev = [r for r in history if "val_f1_05" in r]
    ax2.plot([r["epoch"] for r in ev], [r["val_f1_05"] for r in ev], color="tab:red", label="val F1 @0.5")
    ax2.plot(
        [r["epoch"] for r in ev], [r["val_f1_099"] for r in ev], color="tab:orange", label="val F1 @0.99"
    )
    ax2.axhline(0.8792, color="gray", linestyle="--", linewidth=0.8, label="paper F1 0.8792")
    ax2.set_ylabel("F1")
    ax2.set_ylim(0, 1)
    fig.legend(loc="lower center", ncol=4, fontsize=8)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.savefig(out / "curve.png", dpi=110)
    plt.close(fig)
