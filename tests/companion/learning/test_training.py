"""Training: a few steps lower the loss; the paper's losses; config validation; export matches torch."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from companion.errors import InputError  # noqa: E402
from companion.learning.config import load_config  # noqa: E402
from companion.learning.dataset import zhang_suen_targets  # noqa: E402
from companion.learning.model import build_model  # noqa: E402
from companion.learning.train import make_loss, seed_everything  # noqa: E402
from companion.maps.dungeon import generate_dungeons  # noqa: E402
from companion.skeleton.arch import ARCHITECTURES  # noqa: E402
from companion.skeleton.features import model_input  # noqa: E402

CONFIG = Path(__file__).resolve().parents[3] / "configs" / "skelunet.toml"


def test_config_loads_and_validates(tmp_path: Path) -> None:
    cfg = load_config(CONFIG)
    assert cfg.train.loss in ("mse", "bce", "ws") and cfg.dataset.count == 12500
    text = CONFIG.read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('loss = "bce"', 'loss = "hinge"'))
    with pytest.raises(InputError, match="train.loss"):
        load_config(bad)
    bad.write_text(text.replace("ws_c1 = 0.8", "ws_c1 = 0.8\nextra = 1"))
    with pytest.raises(InputError, match="unknown key train.extra"):
        load_config(bad)
    with pytest.raises(InputError, match="not found"):
        load_config(tmp_path / "missing.toml")


def test_ws_loss_matches_formula() -> None:
    cfg = replace(load_config(CONFIG).train, loss="ws", ws_c1=0.8)
    loss = make_loss(cfg, torch.device("cpu"))
    logits = torch.tensor([[0.0, 2.0], [-1.0, 0.5]])
    t = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    y = torch.sigmoid(logits)
    expected = ((1 - t) * (t - y) ** 2 / 0.8 + t * (t - y) ** 2 / 0.2).mean()
    assert float(loss(logits, t)) == pytest.approx(float(expected))


def test_f1_loss_is_one_minus_the_soft_f1_of_the_batch() -> None:
    loss = make_loss(replace(load_config(CONFIG).train, loss="f1"), torch.device("cpu"))
    logits = torch.tensor([[[0.0, 2.0], [-1.0, 0.5]], [[3.0, -2.0], [0.0, 0.0]]])
    t = torch.tensor([[[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [0.0, 0.0]]])
    y = torch.sigmoid(logits)
    expected = 1 - 2 * (y * t).sum() / (y.sum() + t.sum())
    assert float(loss(logits, t)) == pytest.approx(float(expected))
    # confident and right → near 0; confident and wrong → near 1; it falls as the prediction improves
    assert float(loss(torch.where(t > 0, 20.0, -20.0), t)) < 1e-6
    assert float(loss(torch.where(t > 0, -20.0, 20.0), t)) > 1 - 1e-6
    assert float(loss(torch.where(t > 0, 1.0, -1.0), t)) < float(loss(torch.zeros_like(t), t))


@pytest.mark.parametrize("arch_name", sorted(ARCHITECTURES))
def test_a_few_steps_lower_the_loss(arch_name: str) -> None:
    maps, _ = generate_dungeons(64, seed=11)
    targets = zhang_suen_targets(maps)
    arch = ARCHITECTURES[arch_name]
    torch.set_num_threads(1)
    seed_everything(0)
    model = build_model(arch)
    cfg = replace(load_config(CONFIG).train, loss="bce")
    loss_fn = make_loss(cfg, torch.device("cpu"))
    x = torch.from_numpy(model_input(maps, arch))
    t = torch.from_numpy(targets)[:, None].float()
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    with torch.no_grad():
        before = float(loss_fn(model(x), t))
    for _ in range(20):
        loss = loss_fn(model(x), t)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        after = float(loss_fn(model(x), t))
    assert after < 0.95 * before


def test_export_matches_torch(tmp_path: Path) -> None:
    pytest.importorskip("onnx")
    from companion.learning.export import export_onnx, verify_export

    seed_everything(1)
    maps, _ = generate_dungeons(4, seed=3)
    for name in sorted(ARCHITECTURES):
        arch = ARCHITECTURES[name]
        model = build_model(arch).eval()
        path = export_onnx(model, arch, tmp_path / f"{name}.onnx")
        assert verify_export(model, arch, path, maps) < 1e-5
        odd = np.ascontiguousarray(maps[:, :61, :50])
        assert verify_export(model, arch, path, odd) < 1e-5
