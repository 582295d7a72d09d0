"""``train`` end to end on a tiny dataset: checkpoints, curve CSV + PNG, resume, and ``--grid-search``."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

pytest.importorskip("torch")

from companion.cli import main  # noqa: E402
from companion.learning.dataset import make_dataset  # noqa: E402

CONFIG = Path(__file__).resolve().parents[3] / "configs" / "skelunet.toml"


def _tiny_config(tmp_path: Path) -> Path:
    make_dataset(tmp_path / "ds", count=20, seed=1, nav_count=2, val_count=4)
    text = CONFIG.read_text()
    for old, new in (
        ('dir_path = "runs/data/s2026"', f'dir_path = "{tmp_path / "ds"}"'),
        ('arch = "skelunet-wide"', 'arch = "skelunet-paper"'),
        ("epochs = 52", "epochs = 1"),
        ('out_dir = "runs/train/wide"', f'out_dir = "{tmp_path / "run"}"'),
        ('out_dir = "runs/grid"', f'out_dir = "{tmp_path / "grid"}"'),
        ('losses = ["mse", "bce", "ws"]', 'losses = ["ws"]'),
        ('optimizers = ["adam", "sgd"]', 'optimizers = ["sgd"]'),
        ("lrs = [1e-3, 1e-4, 1e-5]", "lrs = [1e-3]"),
        ("epochs = 2", "epochs = 1"),
        ("batch_size = 32", "batch_size = 8"),
    ):
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "tiny.toml"
    path.write_text(text)
    return path


def test_train_checkpoints_curve_and_resume(tmp_path: Path) -> None:
    cfg = _tiny_config(tmp_path)
    run = tmp_path / "run"
    assert main(["train", "--config", str(cfg)]) == 0
    for name in ("last.pt", "best.pt", "curve.csv", "curve.png", "run.json"):
        assert (run / name).is_file(), name
    assert main(["train", "--config", str(cfg), "--epochs", "2"]) == 0  # resumes at epoch 2
    with open(run / "curve.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["epoch"] for r in rows] == ["1", "2"] and float(rows[1]["val_f1_05"]) >= 0.0


def test_grid_search(tmp_path: Path) -> None:
    cfg = _tiny_config(tmp_path)
    assert main(["train", "--config", str(cfg), "--grid-search"]) == 0
    with open(tmp_path / "grid" / "grid.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["loss"], r["optimizer"], float(r["lr"])) for r in rows] == [("ws", "sgd", 1e-3)]
