"""The torch SkelUnet modules: the paper's 1,462 parameters, shapes by hooks, any input size, He init."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from companion.learning.model import build_model, count_parameters  # noqa: E402
from companion.skeleton.arch import ARCHITECTURES, FoldUnetArch  # noqa: E402
from companion.skeleton.features import model_input  # noqa: E402

PAPER = ARCHITECTURES["skelunet-paper"]


def test_paper_has_1462_parameters() -> None:
    assert PAPER.n_parameters == 1462
    assert count_parameters(build_model(PAPER)) == 1462


def test_paper_module_shapes_by_hooks() -> None:
    model = build_model(PAPER).eval()
    seen: dict[str, tuple[int, ...]] = {}
    for name in ("enc1", "enc2", "enc3", "up2", "dec2", "up1", "dec1", "head"):
        getattr(model, name).register_forward_hook(
            lambda m, i, o, n=name: seen.__setitem__(n, tuple(o.shape[1:]))
        )
    with torch.no_grad():
        out = model(torch.ones(1, 1, 104, 104))
    assert tuple(out.shape) == (1, 1, 64, 64)
    assert seen == {
        "enc1": (2, 100, 100),
        "enc2": (4, 46, 46),
        "enc3": (6, 19, 19),
        "up2": (3, 38, 38),
        "dec2": (4, 34, 34),
        "up1": (2, 68, 68),
        "dec1": (2, 64, 64),
        "head": (1, 64, 64),
    }
    convs = [m for m in model.modules() if isinstance(m, torch.nn.Conv2d)]
    assert all(
        m.kernel_size in ((3, 3), (1, 1)) and m.padding == (0, 0) and m.stride == (1, 1) for m in convs
    )


@pytest.mark.parametrize("name", sorted(ARCHITECTURES))
@pytest.mark.parametrize("size", [(64, 64), (61, 57), (100, 37)])
def test_fully_convolutional_any_size(name: str, size: tuple[int, int]) -> None:
    arch = ARCHITECTURES[name]
    model = build_model(arch).eval()
    assert count_parameters(model) == arch.n_parameters
    (bh, ah), (bw, aw) = arch.padding_for(size[0]), arch.padding_for(size[1])
    obstacle = (np.random.default_rng(0).random((1, *size)) < 0.3).astype(np.uint8)
    x = torch.from_numpy(model_input(obstacle, arch))
    assert x.shape == (1, len(arch.inputs), size[0] + bh + ah, size[1] + bw + aw)
    with torch.no_grad():
        out = model(x)
    assert out.shape[-2:] == (size[0] + ah - bh, size[1] + aw - bw)


def test_he_initialisation() -> None:
    torch.manual_seed(0)
    model = build_model(ARCHITECTURES["skelunet-fast"])
    conv = [m for m in model.modules() if isinstance(m, torch.nn.Conv2d) and m.weight.numel() > 500][0]
    fan_in = conv.weight[0].numel()
    assert float(conv.weight.detach().std()) == pytest.approx(np.sqrt(2.0 / fan_in), rel=0.15)
    assert float(conv.bias.detach().abs().max()) == 0.0


def test_fold_arch_counts_and_sizes() -> None:
    # Not the registered one (the parametrized tests cover that): a linear head, a level-0 down conv.
    arch = FoldUnetArch(name="fold", widths=(16, 32, 32), convs=(1, 1, 2), top_convs=3, top_dilated=True)
    model = build_model(arch).eval()
    assert count_parameters(model) == arch.n_parameters
    assert arch.padding_for(61) == (0, 3)  # multiple of 2^3 = 8
    assert arch.padding_for(64) == (0, 0)
    with torch.no_grad():
        assert model(torch.ones(1, 1, 64, 80)).shape == (1, 1, 64, 80)
    dilations = sorted({m.dilation[0] for m in model.modules() if isinstance(m, torch.nn.Conv2d)})
    assert dilations == [1, 2, 4]
    with pytest.raises(ValueError):
        FoldUnetArch(name="bad", widths=(16, 16), convs=(0, 0))
