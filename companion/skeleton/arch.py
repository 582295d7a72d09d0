"""SkelUnet architectures: pure size and parameter arithmetic, no torch and no onnxruntime.

The architecture family is described by :class:`SkelUnetArch`: a three-level U-Net of unpadded 3×3
convolutions (stride 1, bias, ReLU), 2×2 max-pools, 2×2 stride-2 transposed convolutions, centre-cropped
skip connections, a 1×1 head and a sigmoid (shared/DESIGN.md, "SkelUnet (1,462 parameters)"). Because every
convolution is unpadded, the network eats its own border: the map is padded with obstacle (the paper: 20
cells around a 64×64 map, input 104×104) so that the output has the map's own size.

Two registered architectures:

- ``skelunet-paper``: the paper's, widths (2, 4, 6), decoder widths (3→4, 2→2), 1,462 parameters.
- ``skelunet-fast``: this project's variant (:class:`FoldUnetArch`, shipped): a U-Net laid out for
  onnxruntime's CPU kernels, folded to half resolution by its stem, that sees the map with two distance
  transforms of its free space (``companion.skeleton.features``), 28,420 parameters (batch-1 speed).

The torch modules for these architectures are built by ``companion.learning.model`` (training only); the
runtime runs their ONNX export (``companion.skeleton.inference``, ``companion.skeleton.skelunet``).
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.errors import InputError
from companion.skeleton.features import check_inputs

__all__ = ["SkelUnetArch", "FoldUnetArch", "Arch", "ARCHITECTURES", "get_arch", "layer_shapes"]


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

    @property
    def inputs(self) -> tuple[str, ...]:
        """The paper's network sees the map itself, 1 = obstacle (companion.skeleton.features)."""
        return ("obstacle",)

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
        raise AssertionError(
            f"no padding found for {size_px}"
        )  # pragma: no cover - arithmetic guarantees one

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
        total += (b + 2) ** 2 * 9 * e2 * e3 + sum(
            (b - 2 * i) ** 2 * 9 * e3 * e3 for i in range(1 + self.bottleneck_convs)
        )
        total += (
            s["u2"] ** 2 * e3 * u2c + (s["d2"] + 2) ** 2 * 9 * (u2c + e2) * d2 + s["d2"] ** 2 * 9 * d2 * d2
        )
        total += (
            s["u1"] ** 2 * d2 * u1c + (s["out"] + 2) ** 2 * 9 * (u1c + e1) * d1 + s["out"] ** 2 * 9 * d1 * d1
        )
        total += s["out"] ** 2 * d1
        return int(total)


@dataclass(frozen=True)
class FoldUnetArch:
    """A U-Net laid out for onnxruntime's CPU kernels (batch-1 speed), on the free mask.

    A 4×4 stride-2 stem folds the map to half resolution (it sees every cell, nothing is dropped);
    every later level halves again with a stride-2 3×3 convolution. On the way up each level adds a
    1×1-projected, nearest-upsampled coarser level to its skip (an add, not a concat, so the tensors stay
    in onnxruntime's blocked layout) and applies one 3×3 convolution. A 1×1 head gives the four cells of
    each 2×2 block (depth-to-space). All convolutions are zero-padded on the free mask, so padding is
    obstacle, as Zhang-Suen assumes outside the image. ``widths`` should be multiples of 16 (AVX-512
    block size): smaller ones cost as much. ``convs``: 3×3 convolutions per level on the way down (level 0
    gets the stem plus ``convs[0]``; level i > 0 gets ``convs[i]`` >= 1, the first with stride 2).
    A side only has to be a multiple of 2^levels (obstacle added bottom/right).
    """

    name: str
    widths: tuple[int, ...]
    convs: tuple[int, ...]
    top_convs: int = 1  # 3×3 convolutions at level 0 on the way up (1 at the other levels)
    head_hidden: int = 0  # hidden 1×1 layer of the head (0: a linear 1×1 head)
    top_dilated: bool = False  # level-0 up convs dilated 1, 2, 4, … (wider context at the same cost)
    inputs: tuple[str, ...] = ("free",)  # input planes (companion.skeleton.features)

    def __post_init__(self) -> None:
        check_inputs(self.inputs)
        if self.top_convs < 1 or self.head_hidden < 0:
            raise ValueError(f"top_convs >= 1, head_hidden >= 0, got {self.top_convs}, {self.head_hidden}")
        if len(self.widths) < 2 or len(self.convs) != len(self.widths) or min(self.widths) < 1:
            raise ValueError(f"need >= 2 levels, one conv count per level, got {self.widths}, {self.convs}")
        if self.convs[0] < 0 or any(c < 1 for c in self.convs[1:]):
            raise ValueError(f"convs: level 0 >= 0, later levels >= 1, got {self.convs}")

    @property
    def multiple_px(self) -> int:
        return 2 ** len(self.widths)

    @property
    def receptive_radius_px(self) -> int:
        """An upper bound in map cells on how far from an output cell an input cell can change it (every
        3×3 convolution adds its dilation times its level's stride, a stride-2 one and a nearest upsampling
        the coarser stride, the 4×4 stem and the depth-to-space head 2 each): a window of the map that holds
        this many cells around the cells wanted gives them the whole map's output (50 for skelunet-fast,
        which measures bit-identical from 40)."""
        w, c = self.widths, self.convs
        stride = [2 ** (i + 1) for i in range(len(w))]  # of each level, in map cells
        radius = 2 + c[0] * stride[0]  # the stem, the further level-0 convolutions
        for i in range(1, len(w)):
            radius += stride[i] + (c[i] - 1) * stride[i]  # the stride-2 convolution, the rest
        for i in reversed(range(len(w) - 1)):
            dilations = [2**j if self.top_dilated else 1 for j in range(self.top_convs)] if i == 0 else [1]
            radius += stride[i + 1] + sum(dilations) * stride[i]  # the upsampling, the convolutions
        return radius + 2

    def padding_for(self, size_px: int) -> tuple[int, int]:
        """(before, after) obstacle padding: none before, up to the next multiple of ``multiple_px`` after."""
        if size_px < 1:
            raise InputError(f"map side must be >= 1 cell, got {size_px}")
        return 0, (-size_px) % self.multiple_px

    @property
    def n_parameters(self) -> int:
        w, c = self.widths, self.convs

        def conv(cin: int, cout: int, k: int = 3) -> int:
            return cin * cout * k * k + cout

        n = conv(len(self.inputs), w[0], 4) + c[0] * conv(w[0], w[0])
        for i in range(1, len(w)):
            n += conv(w[i - 1], w[i]) + (c[i] - 1) * conv(w[i], w[i])
        for i in range(len(w) - 1):
            n += conv(w[i + 1], w[i], 1) + (self.top_convs if i == 0 else 1) * conv(w[i], w[i])
        if self.head_hidden:
            return n + conv(w[0], self.head_hidden, 1) + conv(self.head_hidden, 4, 1)
        return n + conv(w[0], 4, 1)


Arch = SkelUnetArch | FoldUnetArch

ARCHITECTURES: dict[str, Arch] = {
    "skelunet-paper": SkelUnetArch(name="skelunet-paper", enc=(2, 4, 6), up=(3, 2), dec=(4, 2)),
    "skelunet-fast": FoldUnetArch(
        name="skelunet-fast",
        widths=(16, 16, 32),
        convs=(0, 2, 2),
        top_convs=2,
        head_hidden=64,
        top_dilated=True,
        inputs=("free", "dist_l1", "dist_chessboard"),
    ),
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
