"""The torch modules of the SkelUnet architectures (training only: this module imports torch).

:func:`build_model` turns a :mod:`companion.skeleton.arch` description into an ``nn.Module``;
:func:`load_trained` reads a checkpoint written by ``companion.learning.train`` back into one;
:func:`predict_prob` runs one on maps with torch (the reference the ONNX export is checked against).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from companion.errors import ModelError
from companion.skeleton.arch import Arch, FoldUnetArch, SkelUnetArch, get_arch
from companion.skeleton.features import model_input

__all__ = [
    "build_model",
    "he_init",
    "count_parameters",
    "load_checkpoint",
    "load_trained",
    "predict_prob",
    "crop_logits",
]


def build_model(arch: Arch) -> torch.nn.Module:
    """The torch module for ``arch`` (imports torch), He-initialised.

    Input (N, C, H + before + after, W + before + after) float32: the ``arch.inputs`` planes of the
    obstacle-padded map (``companion.skeleton.features.model_input``); output logits (N, 1, H', W') with
    H' = H + after - before … i.e. the map's cells (plus the ``after`` pad, which the caller crops).
    The sigmoid is applied outside (loss / export).
    """
    if isinstance(arch, FoldUnetArch):
        model = _build_fold(arch)
    else:
        model = _build_valid(arch)
    he_init(model)
    return model


def _conv_block(cin: int, cout: int, n: int, padding: int) -> torch.nn.Sequential:

    layers: list[nn.Module] = []
    for i in range(n):
        layers += [nn.Conv2d(cin if i == 0 else cout, cout, 3, padding=padding), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


def _build_fold(arch: FoldUnetArch) -> torch.nn.Module:

    w, c = arch.widths, arch.convs

    def conv(cin: int, cout: int, k: int = 3, stride: int = 1, dilation: int = 1) -> nn.Sequential:
        return nn.Sequential(
            nn.Conv2d(cin, cout, k, stride=stride, padding=dilation, dilation=dilation), nn.ReLU(inplace=True)
        )

    def top_dilation(j: int) -> int:
        return 2**j if arch.top_dilated else 1

    class SkelUnetFold(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.down = nn.ModuleList()
            for i in range(len(w)):
                first = conv(len(arch.inputs), w[0], 4, 2) if i == 0 else conv(w[i - 1], w[i], 3, 2)
                rest = [conv(w[i], w[i]) for _ in range(c[i] if i == 0 else c[i] - 1)]
                self.down.append(nn.Sequential(first, *rest))
            self.proj = nn.ModuleList(nn.Conv2d(w[i + 1], w[i], 1) for i in range(len(w) - 1))
            self.up = nn.ModuleList(
                nn.Sequential(
                    *(
                        [conv(w[0], w[0], dilation=top_dilation(j)) for j in range(arch.top_convs)]
                        if i == 0
                        else [conv(w[i], w[i])]
                    )
                )
                for i in range(len(w) - 1)
            )
            hh = arch.head_hidden
            self.head: nn.Module = (
                nn.Sequential(nn.Conv2d(w[0], hh, 1), nn.ReLU(inplace=True), nn.Conv2d(hh, 4, 1))
                if hh
                else nn.Conv2d(w[0], 4, 1)
            )

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            y = x  # zero padding reads as obstacle: every plane is 0 there
            skips = []
            for down in self.down:
                y = down(y)
                skips.append(y)
            for i in reversed(range(len(self.up))):
                y = self.up[i](F.interpolate(self.proj[i](y), scale_factor=2.0, mode="nearest") + skips[i])
            return F.pixel_shuffle(self.head(y), 2)

    return SkelUnetFold()


def _build_valid(arch: SkelUnetArch) -> torch.nn.Module:

    def block(cin: int, cout: int, n: int) -> nn.Sequential:
        return _conv_block(cin, cout, n, 0)

    def crop(x: torch.Tensor, h: int, w: int) -> torch.Tensor:
        dh = (x.shape[-2] - h) // 2
        dw = (x.shape[-1] - w) // 2
        return x[..., dh : dh + h, dw : dw + w]

    e1c, e2c, e3c = arch.enc
    u2c, u1c = arch.up
    d2c, d1c = arch.dec

    class SkelUnet(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.enc1 = block(1, e1c, 2)
            self.enc2 = block(e1c, e2c, 2)
            self.enc3 = block(e2c, e3c, 2 + arch.bottleneck_convs)
            self.pool = nn.MaxPool2d(2)
            self.up2 = nn.ConvTranspose2d(e3c, u2c, 2, stride=2)
            self.dec2 = block(u2c + e2c, d2c, 2)
            self.up1 = nn.ConvTranspose2d(d2c, u1c, 2, stride=2)
            self.dec1 = block(u1c + e1c, d1c, 2)
            self.head = nn.Conv2d(d1c, 1, 1)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            x1 = self.enc1(x)
            x2 = self.enc2(self.pool(x1))
            x3 = self.enc3(self.pool(x2))
            y = self.up2(x3)
            y = self.dec2(torch.cat([y, crop(x2, y.shape[-2], y.shape[-1])], dim=1))
            y = self.up1(y)
            y = self.dec1(torch.cat([y, crop(x1, y.shape[-2], y.shape[-1])], dim=1))
            return self.head(y)

    return SkelUnet()


def he_init(model: torch.nn.Module) -> None:
    """He (Kaiming) normal initialisation for ReLU layers, zero biases (the paper's choice)."""

    for m in model.modules():
        if isinstance(m, nn.Conv2d | nn.ConvTranspose2d):
            nn.init.kaiming_normal_(m.weight, mode="fan_in", nonlinearity="relu")
            if m.bias is not None:
                nn.init.zeros_(m.bias)


def count_parameters(model: Any) -> int:
    return int(sum(p.numel() for p in model.parameters() if p.requires_grad))


def crop_logits(logits: torch.Tensor, h: int, w: int) -> torch.Tensor:
    """The map's own (h, w) cells of a padded output (N, 1, H', W'): the ``after`` pad is cropped."""
    return logits[..., :h, :w]


def predict_prob(
    model: Any, maps: np.ndarray, arch: Arch, *, batch_size: int = 256, device: Any = None
) -> np.ndarray:
    """Skeleton probabilities float32 (N, H, W) of uint8 maps (N, H, W), 1 = obstacle, with torch."""
    dev = torch.device("cpu") if device is None else device
    h, w = maps.shape[1:]
    inputs = model_input(maps, arch)
    out = np.empty(maps.shape, dtype=np.float32)
    was_training = model.training
    model.eval()
    with torch.inference_mode():
        for i in range(0, len(maps), batch_size):
            x = torch.from_numpy(inputs[i : i + batch_size]).to(dev)
            out[i : i + batch_size] = torch.sigmoid(crop_logits(model(x), h, w))[:, 0].cpu().numpy()
    model.train(was_training)
    return out


def load_checkpoint(path: Path) -> dict:
    """The dict a ``train`` run saved (``best.pt`` / ``last.pt``); ModelError if it cannot be read."""
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except (OSError, RuntimeError, EOFError, ValueError) as exc:
        raise ModelError(f"cannot read checkpoint {path}: {exc}") from exc


def load_trained(checkpoint: Path) -> tuple[Any, Arch, dict]:
    """(model in eval mode, arch, checkpoint dict) from a ``best.pt`` / ``last.pt`` written by ``train``."""
    ck = load_checkpoint(Path(checkpoint))
    if not isinstance(ck, dict) or "arch" not in ck or "model" not in ck:
        raise ModelError(f"{checkpoint} is not a SkelUnet checkpoint")
    arch = get_arch(ck["arch"])
    model = build_model(arch)
    try:
        model.load_state_dict(ck["model"])
    except RuntimeError as exc:
        raise ModelError(f"{checkpoint}: weights do not fit {arch.name}: {exc}") from exc
    return model.eval(), arch, ck
