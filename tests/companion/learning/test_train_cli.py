"""``train`` end to end on a tiny dataset: checkpoints, curve CSV + PNG, resume, and ``--grid-search``."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pytest

pytest.importorskip("torch")

from companion.cli import main  # noqa: E402
from companion.learning.dataset import make_dataset  # noqa: E402

CONFIG = Path(__file__).resolve().parents[3] / "configs" / "skelunet.toml"


def _tiny_config(tmp_path: Path) -> Path:
    make_dataset(tmp_path / "ds", count=20, seed=1, nav_count=2, val_count=4)
    text = re.sub(r"(?m)^epochs = \d+", "epochs = 1", CONFIG.read_text())  # train and grid_search
    text = re.sub(r'(?m)^out_dir = "runs/train/[^"]*"', f'out_dir = "{tmp_path / "run"}"', text)
    for old, new in (
        ('dir_path = "runs/data/s2026"', f'dir_path = "{tmp_path / "ds"}"'),
        ('arch = "skelunet-fast"', 'arch = "skelunet-paper"'),
        ('out_dir = "runs/grid"', f'out_dir = "{tmp_path / "grid"}"'),
        ('losses = ["mse", "bce", "ws"]', 'losses = ["ws"]'),
        ('optimizers = ["adam", "sgd"]', 'optimizers = ["sgd"]'),
        ("lrs = [1e-3, 1e-4, 1e-5]", "lrs = [1e-3]"),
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
    from companion.learning.dataset import load_dataset
    from companion.learning.model import load_checkpoint
    from companion.skeleton.features import training_range, wall_distance_cells
    from companion.skeleton.inference import OnnxSkelUnet

    train_maps = load_dataset(tmp_path / "ds" / "dataset.npz").train_maps
    widest = max(int(wall_distance_cells(m == 0).max()) for m in train_maps)
    assert widest > 0
    seen = training_range(train_maps)
    assert seen["max_wall_distance_cells"] == widest and 1 <= seen["min_region_width_cells"] <= widest
    assert 0.0 < seen["max_wall_share"] <= 1.0
    for name in ("last.pt", "best.pt"):  # the range the export records for the runtime check
        assert load_checkpoint(run / name)["train_range"] == seen
    assert main(["export", "--checkpoint", str(run / "best.pt"), "--out", str(tmp_path / "m.onnx")]) == 0
    meta = OnnxSkelUnet(tmp_path / "m.onnx").meta
    assert {key: meta[key] for key in seen} == seen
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


def test_init_from_and_teacher(tmp_path: Path) -> None:
    """A second run starts from the first run's weights and trains on targets mixed with a teacher's."""
    import numpy as np
    import torch
    from torch.nn import functional as F

    from companion.learning.config import load_config
    from companion.learning.dataset import load_dataset
    from companion.learning.export import export_onnx
    from companion.learning.model import load_trained
    from companion.learning.train import train
    from companion.skeleton.features import model_input
    from companion.skeleton.inference import OnnxSkelUnet

    cfg = load_config(_tiny_config(tmp_path))
    assert main(["train", "--config", str(tmp_path / "tiny.toml")]) == 0
    first, arch, _ = load_trained(tmp_path / "run" / "best.pt")
    teacher = export_onnx(first, arch, tmp_path / "teacher.onnx")
    data = load_dataset(tmp_path / "ds")
    runner = OnnxSkelUnet(teacher)
    soft = runner.probability_batch(data.train_maps)
    assert np.allclose(runner.probability_batch(data.train_maps, chunk=7), soft)  # chunked = one batch

    frozen = cfg.with_train(
        out_dir=str(tmp_path / "second"),
        init_from=str(tmp_path / "run" / "best.pt"),
        teacher=str(teacher),
        teacher_weight=0.75,
        lr=1e-12,
        lr_final=1e-12,
    ).train
    train(frozen, data, progress=False)
    second, _, ck = load_trained(tmp_path / "second" / "best.pt")
    assert ck["config"]["teacher"] == str(teacher)
    for a, b in zip(first.state_dict().values(), second.state_dict().values(), strict=True):
        assert torch.allclose(a, b, atol=1e-6)  # lr ~0: the run kept the weights it started from
    # With the weights fixed, the epoch's training loss is the loss against the mixed targets.
    mixed = torch.from_numpy(0.25 * data.train_targets + 0.75 * soft)[:, None]
    with torch.no_grad():
        logits = first(torch.from_numpy(model_input(data.train_maps, arch)))
    h, w = data.train_targets.shape[1:]
    expected = F.binary_cross_entropy_with_logits(
        logits[..., :h, :w], mixed, pos_weight=torch.tensor([frozen.pos_weight])
    )
    with open(tmp_path / "second" / "curve.csv") as fh:
        loss = float(next(csv.DictReader(fh))["train_loss"])
    hard = F.binary_cross_entropy_with_logits(
        logits[..., :h, :w],
        torch.from_numpy(data.train_targets)[:, None].float(),
        pos_weight=torch.tensor([frozen.pos_weight]),
    )
    assert loss == pytest.approx(float(expected), rel=2e-3)
    assert abs(float(hard) - float(expected)) > 10 * 2e-3 * float(expected)  # the mix is not a no-op


def test_init_from_and_teacher_are_checked(tmp_path: Path) -> None:
    from companion.errors import InputError
    from companion.learning.config import load_config

    cfg = load_config(_tiny_config(tmp_path))
    with pytest.raises(InputError, match="train.teacher: no such file"):
        cfg.with_train(teacher=str(tmp_path / "none.onnx"))
    with pytest.raises(InputError, match="teacher_weight"):
        cfg.with_train(teacher_weight=1.5)


def test_train_leaves_subnormal_floats_alone_afterwards(tmp_path: Path) -> None:
    """Regression: train() flushed subnormal floats for the whole process and left it so; a roadmap built
    later in the same process then crashed in scipy's cKDTree (endless recursion under FTZ/DAZ)."""
    import numpy as np
    import torch

    cfg = _tiny_config(tmp_path)
    assert main(["train", "--config", str(cfg)]) == 0
    assert torch.tensor(1e-40, dtype=torch.float32).item() != 0.0  # a subnormal float32 survives again
    from tests.companion.roadmap import test_costs

    test_costs.test_edge_clearance_is_the_least_distance_over_touched_cells()  # the KD-tree that crashed
    assert np.finfo(np.float32).smallest_subnormal * 2 > 0
