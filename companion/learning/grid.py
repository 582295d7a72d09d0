"""The paper's grid search: every loss × optimizer × learning rate, a short constant-lr run each."""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path
from typing import Any

from companion.learning.config import SkelUnetConfig
from companion.learning.train import train

__all__ = ["grid_search"]

FIELDS = ["loss", "optimizer", "lr", "epochs", "best_val_f1_05", "best_epoch", "wall_s", "out_dir"]


def grid_search(cfg: SkelUnetConfig, data: Any, *, progress: bool = True) -> list[dict]:
    """Train one run per (loss, optimizer, lr) of ``cfg.grid_search`` (``epochs`` each, lr constant, the
    rest from ``cfg.train``), each in ``<grid out_dir>/<loss>_<optimizer>_<lr>``, resuming finished or
    interrupted runs; writes ``grid.csv`` and returns its rows."""
    g = cfg.grid_search
    out = Path(g.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for loss in g.losses:
        for optimizer in g.optimizers:
            for lr in g.lrs:
                run_dir = out / f"{loss}_{optimizer}_{lr:g}"
                tc = replace(
                    cfg.train,
                    loss=loss,
                    optimizer=optimizer,
                    lr=lr,
                    lr_final=lr,
                    epochs=g.epochs,
                    out_dir=str(run_dir),
                    max_wall_s=0.0,
                )
                res = train(tc, data, dataset_meta=data.meta, resume=True, progress=progress)
                rows.append(
                    {
                        "loss": loss,
                        "optimizer": optimizer,
                        "lr": lr,
                        "epochs": g.epochs,
                        "best_val_f1_05": res["best_val_f1_05"],
                        "best_epoch": res["best_epoch"],
                        "wall_s": res["wall_s"],
                        "out_dir": str(run_dir),
                    }
                )
                with open(out / "grid.csv", "w", newline="") as fh:
                    writer = csv.DictWriter(fh, fieldnames=FIELDS)
                    writer.writeheader()
                    writer.writerows(rows)
    return rows
