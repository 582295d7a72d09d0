"""SkelUnet: the paper's tiny U-Net that maps an occupancy map to the Zhang-Suen skeleton of its free space.

The architecture family is described by :class:`SkelUnetArch` (pure Python, no torch): a three-level U-Net
of unpadded 3×3 convolutions (stride 1, bias, ReLU), 2×2 max-pools, 2×2 stride-2 transposed convolutions,
centre-cropped skip connections, a 1×1 head and a sigmoid (shared/DESIGN.md, "SkelUnet (1,462 parameters)").
Because every convolution is unpadded, the network eats its own border: the map is padded with obstacle
(the paper: 20 cells around a 64×64 map, input 104×104) so that the output has the map's own size.

Two registered architectures:

- ``skelunet-paper``: the paper's, widths (2, 4, 6), decoder widths (3→4, 2→2), 1,462 parameters.
- ``skelunet-wide``: the same topology with wider layers and two extra bottleneck convolutions for a
  larger receptive field (the skeleton of a 30-cell room depends on all of it); see ``ARCHITECTURES``.

The runtime skeletonizer ``"skelunet"`` (:class:`SkelUnetSkeletonizer`) runs the shipped ONNX graph with
onnxruntime (``companion.skeleton.inference``); torch is imported only by :func:`build_model`, for training.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from companion.errors import InputError
from companion.skeleton.base import check_free_mask, register_skeletonizer

if TYPE_CHECKING:  # pragma: no cover
    import torch

__all__ = [
    "SkelUnetArch",
    "ARCHITECTURES",
    "get_arch",
    "build_model",
    "count_parameters",
    "layer_shapes",
    "SkelUnetSkeletonizer",
    "MODELS_DIR",
    "DEFAULT_MODEL_PATH",
]

MODELS_DIR = Path(__file__).resolve().parent / "models"
DEFAULT_MODEL_PATH = MODELS_DIR / "skelunet.onnx"


@dataclass(frozen=True)
class SkelUnetArch:
    """Widths of a three-level SkelUnet (all convolutions 3×3 unpadded unless stated).

    Attributes
    ----------
    name : registry name.
    enc : channels of the three encoder levels (two convs each), e.g. (2, 4, 6).
    up : output channels of the two transposed convs (deep → shallow), e.g. (3, 2).
    dec : channels of the two decoder levels (two convs each, deep → shallow), e.g. (4, 2).
    bottleneck_convs : extra 3×3 convs at the deepest level (width ``enc[2]``), 0 for the paper.
    """

    name: str
    enc: tuple[int, int, int]
    up: tuple[int, int]
    dec: tuple[int, int]
    bottleneck_convs: int = 0

    def __post_init__(self) -> None:
        for field, values in (("enc", self.enc), ("up", self.up), ("dec", self.dec)):
            if any(int(v) < 1 for v in values):
                raise ValueError(f"{field} widths must be >= 1, got {values}")
        if self.bottleneck_convs < 0:
            raise ValueError(f"bottleneck_convs must be >= 0, got {self.bottleneck_convs}")

    # --- size arithmetic -------------------------------------------------------------------------------
    def output_size(self, input_px: int) -> int:
        """Output side for a square input side (or -1 if the sizes do not line up)."""
        sizes = self._sizes(input_px)
        return -1 if sizes is None else sizes["out"]

    def _sizes(self, n: int) -> dict[str, int] | None:
        e1 = n - 4
        if e1 <= 0 or e1 % 2:
            return None
        e2 = e1 // 2 - 4
        if e2 <= 0 or e2 % 2:
            return None
        e3 = e2 // 2 - 4 - 2 * self.bottleneck_convs
        if e3 <= 0:
            return None
        u2 = 2 * e3
        d2 = u2 - 4
        u1 = 2 * d2
        out = u1 - 4
        if out <= 0 or u2 > e2 or u1 > e1 or (e2 - u2) % 2 or (e1 - u1) % 2:
            return None
        return {"in": n, "e1": e1, "e2": e2, "e3": e3, "u2": u2, "d2": d2, "u1": u1, "out": out}

    def padding_for(self, size_px: int) -> tuple[int, int]:
        """(before, after) obstacle padding so that a side of ``size_px`` cells comes out at ``size_px``.

        ``before`` is the architecture's border (20 for the paper's); ``after`` adds up to ``size_px``
        rounded to the next multiple of 4 (the two pools), so any side works; the extra output is cropped.
        """
        if size_px < 1:
            raise InputError(f"map side must be >= 1 cell, got {size_px}")
        border = self.border_px
        for extra in range(4):
            n = size_px + extra + 2 * border
            if self.output_size(n) == size_px + extra:
                return border, border + extra
        raise AssertionError(f"no padding found for {size_px}")  # pragma: no cover - arithmetic guarantees one

    @property
    def border_px(self) -> int:
        """Cells the network eats on each side: 20 for the paper's (104 → 64)."""
        # Out = In - 2·border for In ≡ 0 mod 4 (beyond a minimum): measure it on a large aligned input.
        for n in range(256, 264):
            out = self.output_size(n)
            if out > 0:
                return (n - out) // 2
        raise AssertionError("architecture has no valid size")  # pragma: no cover

    @property
    def n_parameters(self) -> int:
        """Number of trainable parameters (weights + biases), computed without torch."""
        e1, e2, e3 = self.enc
        u2c, u1c = self.up
        d2, d1 = self.dec

        def conv(cin: int, cout: int, k: int = 3) -> int:
            return cin * cout * k * k + cout

        n = conv(1, e1) + conv(e1, e1) + conv(e1, e2) + conv(e2, e2) + conv(e2, e3) + conv(e3, e3)
        n += self.bottleneck_convs * conv(e3, e3)
        n += conv(e3, u2c, 2) + conv(u2c + e2, d2) + conv(d2, d2)
        n += conv(d2, u1c, 2) + conv(u1c + e1, d1) + conv(d1, d1)
        n += conv(d1, 1, 1)
        return n

    def macs(self, size_px: int = 64) -> int:
        """Multiply-accumulates of one forward pass on a ``size_px`` map (for the inference budget)."""
        before, after = self.padding_for(size_px)
        s = self._sizes(size_px + before + after)
        assert s is not None
        e1, e2, e3 = self.enc
        u2c, u1c = self.up
        d2, d1 = self.dec
        total = (s["e1"] + 2) ** 2 * 9 * e1 + s["e1"] ** 2 * 9 * e1 * e1
        total += (s["e2"] + 2) ** 2 * 9 * e1 * e2 + s["e2"] ** 2 * 9 * e2 * e2
        b = s["e3"] + 2 * self.bottleneck_convs
        total += (b + 2) ** 2 * 9 * e2 * e3 + sum((b - 2 * i) ** 2 * 9 * e3 * e3 for i in range(1 + self.bottleneck_convs))
        total += s["u2"] ** 2 * e3 * u2c + (s["d2"] + 2) ** 2 * 9 * (u2c + e2) * d2 + s["d2"] ** 2 * 9 * d2 * d2
        total += s["u1"] ** 2 * d2 * u1c + (s["out"] + 2) ** 2 * 9 * (u1c + e1) * d1 + s["out"] ** 2 * 9 * d1 * d1
        total += s["out"] ** 2 * d1
        return int(total)


@dataclass(frozen=True)
class S2DUnetArch:
    """SkelUnet-S2D, this project's larger variant, designed for onnxruntime's CPU kernels.

    The map (free = 1 inside the graph) is folded by ``space_to_depth`` into ``factor``² channels, a
    three-level U-Net of zero-padded 3×3 convolutions (widths ``enc``; ``bottleneck_convs`` extra convs
    at the deepest level) runs at 1/factor, 1/(2·factor) and 1/(4·factor) of the map's resolution, the
    decoder also sees the folded input again, and a 1×1 head with ``depth_to_space`` unfolds factor²
    outputs per position back to one per cell. Zero padding of the free mask *is* obstacle padding, so
    no border is eaten; a side only has to be a multiple of 4·factor (obstacle added bottom/right).
    The GEMMs get tens of channels instead of two, which is what makes it faster than the paper's net
    in onnxruntime while holding ~60× the parameters.
    """

    name: str
    enc: tuple[int, int, int]
    factor: int = 4
    bottleneck_convs: int = 2

    def __post_init__(self) -> None:
        if any(int(v) < 1 for v in self.enc):
            raise ValueError(f"enc widths must be >= 1, got {self.enc}")
        if self.factor < 1:
            raise ValueError(f"factor must be >= 1, got {self.factor}")
        if self.bottleneck_convs < 0:
            raise ValueError(f"bottleneck_convs must be >= 0, got {self.bottleneck_convs}")

    @property
    def multiple_px(self) -> int:
        return 4 * self.factor

    def padding_for(self, size_px: int) -> tuple[int, int]:
        """(before, after) obstacle padding: none before, up to the next multiple of 4·factor after."""
        if size_px < 1:
            raise InputError(f"map side must be >= 1 cell, got {size_px}")
        return 0, (-size_px) % self.multiple_px

    @property
    def n_parameters(self) -> int:
        c1, c2, c3 = self.enc
        f2 = self.factor * self.factor

        def conv(cin: int, cout: int, k: int = 3) -> int:
            return cin * cout * k * k + cout

        n = conv(f2, c1) + conv(c1, c1) + conv(c1, c2) + conv(c2, c2) + conv(c2, c3) + conv(c3, c3)
        n += self.bottleneck_convs * conv(c3, c3)
        n += conv(c3, c2, 2) + conv(2 * c2, c2) + conv(c2, c2)
        n += conv(c2, c1, 2) + conv(2 * c1 + f2, c1) + conv(c1, c1)
        n += conv(c1, f2, 1)
        return n


Arch = SkelUnetArch | S2DUnetArch

ARCHITECTURES: dict[str, Arch] = {
    "skelunet-paper": SkelUnetArch(name="skelunet-paper", enc=(2, 4, 6), up=(3, 2), dec=(4, 2)),
    "skelunet-s2d": S2DUnetArch(name="skelunet-s2d", enc=(24, 32, 48), factor=4, bottleneck_convs=2),
}


def get_arch(name: str) -> Arch:
    arch = ARCHITECTURES.get(name)
    if arch is None:
        raise InputError(f"unknown SkelUnet architecture {name!r}; known: {', '.join(sorted(ARCHITECTURES))}")
    return arch


def layer_shapes(arch: SkelUnetArch, size_px: int = 64) -> dict[str, tuple[int, int]]:
    """(channels, side) after each stage for a ``size_px`` map; the paper's: e1 (2, 100) … out (1, 64)."""
    before, after = arch.padding_for(size_px)
    s = arch._sizes(size_px + before + after)
    assert s is not None
    return {
        "in": (1, s["in"]),
        "e1": (arch.enc[0], s["e1"]),
        "e2": (arch.enc[1], s["e2"]),
        "e3": (arch.enc[2], s["e3"]),
        "u2": (arch.up[0], s["u2"]),
        "cat2": (arch.up[0] + arch.enc[1], s["u2"]),
        "d2": (arch.dec[0], s["d2"]),
        "u1": (arch.up[1], s["u1"]),
        "cat1": (arch.up[1] + arch.enc[0], s["u1"]),
        "out": (1, s["out"]),
    }


def build_model(arch: Arch) -> torch.nn.Module:
    """The torch module for ``arch`` (imports torch), He-initialised.

    Input (N, 1, H + before + after, W + before + after) float32, 1 = obstacle, padded with obstacle per
    ``arch.padding_for``; output logits (N, 1, H', W') with H' = H + after - before … i.e. the map's cells
    (plus the ``after`` pad, which the caller crops). The sigmoid is applied outside (loss / export).
    """
    if isinstance(arch, S2DUnetArch):
        model = _build_s2d(arch)
    else:
        model = _build_valid(arch)
    he_init(model)
    return model


def _conv_block(cin: int, cout: int, n: int, padding: int) -> torch.nn.Sequential:
    from torch import nn

    layers: list[nn.Module] = []
    for i in range(n):
        layers += [nn.Conv2d(cin if i == 0 else cout, cout, 3, padding=padding), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


def _build_s2d(arch: S2DUnetArch) -> torch.nn.Module:
    import torch
    from torch import nn
    from torch.nn import functional as F

    c1, c2, c3 = arch.enc
    f = arch.factor
    f2 = f * f

    class SkelUnetS2D(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.enc1 = _conv_block(f2, c1, 2, 1)
            self.enc2 = _conv_block(c1, c2, 2, 1)
            self.enc3 = _conv_block(c2, c3, 2 + arch.bottleneck_convs, 1)
            self.pool = nn.MaxPool2d(2)
            self.up2 = nn.ConvTranspose2d(c3, c2, 2, stride=2)
            self.dec2 = _conv_block(2 * c2, c2, 2, 1)
            self.up1 = nn.ConvTranspose2d(c2, c1, 2, stride=2)
            self.dec1 = _conv_block(2 * c1 + f2, c1, 2, 1)
            self.head = nn.Conv2d(c1, f2, 1)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            x0 = F.pixel_unshuffle(1.0 - x, f)
            x1 = self.enc1(x0)
            x2 = self.enc2(self.pool(x1))
            x3 = self.enc3(self.pool(x2))
            y = self.dec2(torch.cat([self.up2(x3), x2], dim=1))
            y = self.dec1(torch.cat([self.up1(y), x1, x0], dim=1))
            return F.pixel_shuffle(self.head(y), f)

    return SkelUnetS2D()


def _build_valid(arch: SkelUnetArch) -> torch.nn.Module:
    import torch
    from torch import nn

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
    from torch import nn

    for m in model.modules():
        if isinstance(m, nn.Conv2d | nn.ConvTranspose2d):
            nn.init.kaiming_normal_(m.weight, mode="fan_in", nonlinearity="relu")
            if m.bias is not None:
                nn.init.zeros_(m.bias)


def count_parameters(model: Any) -> int:
    return int(sum(p.numel() for p in model.parameters() if p.requires_grad))


class SkelUnetSkeletonizer:
    """The ``"skelunet"`` skeletonizer: the shipped ONNX model run by onnxruntime.

    ``skeletonize(free)``: bool (H, W), True = free, at 0.125 m/cell → bool (H, W) skeleton ⊂ free.
    """

    name = "skelunet"

    def __init__(self, model_path: Path | None = None, *, threshold: float = 0.5) -> None:
        from companion.skeleton.inference import OnnxSkelUnet

        if not 0.0 < threshold < 1.0:
            raise InputError(f"threshold must lie in (0, 1), got {threshold}")
        self.threshold = float(threshold)
        self.runner = OnnxSkelUnet(DEFAULT_MODEL_PATH if model_path is None else Path(model_path))

    def probability(self, free: np.ndarray) -> np.ndarray:
        """Skeleton probability, float32 (H, W) in [0, 1]."""
        return self.runner.probability(check_free_mask(free))

    def skeletonize(self, free: np.ndarray) -> np.ndarray:
        free = check_free_mask(free)
        return (self.runner.probability(free) >= self.threshold) & free


register_skeletonizer("skelunet", SkelUnetSkeletonizer)
