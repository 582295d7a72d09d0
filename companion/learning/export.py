"""Export a trained SkelUnet checkpoint to ONNX (dynamic N, H, W) and check onnxruntime against torch."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from companion.errors import ModelError

__all__ = ["load_trained", "export_onnx", "verify_export"]

OPSET = 17


def load_trained(checkpoint: Path) -> tuple[Any, Any, dict]:
    """(model in eval mode, arch, checkpoint dict) from a ``best.pt`` / ``last.pt`` written by ``train``."""
    from companion.learning.train import load_checkpoint
    from companion.skeleton.skelunet import build_model, get_arch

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


def export_onnx(model: Any, arch: Any, out_path: Path, *, extra_meta: dict | None = None) -> Path:
    """Write ``model`` + sigmoid as an ONNX graph ``map`` (N, 1, H', W') → ``prob`` (N, 1, h, w)."""
    import onnx
    import torch

    from companion.skeleton.inference import INPUT_NAME, OUTPUT_NAME

    class WithSigmoid(torch.nn.Module):
        def __init__(self, inner: torch.nn.Module) -> None:
            super().__init__()
            self.inner = inner

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return torch.sigmoid(self.inner(x))

    before, after = arch.padding_for(64)
    side = 64 + before + after
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    wrapped = WithSigmoid(model.eval())
    torch.onnx.export(
        wrapped,
        (torch.ones(1, len(arch.inputs), side, side),),
        str(out_path),
        opset_version=OPSET,
        input_names=[INPUT_NAME],
        output_names=[OUTPUT_NAME],
        dynamic_axes={INPUT_NAME: {0: "n", 2: "h", 3: "w"}, OUTPUT_NAME: {0: "n", 2: "oh", 3: "ow"}},
        dynamo=False,
    )
    graph = onnx.load(str(out_path))
    meta = {"arch": arch.name, **(extra_meta or {})}
    entry = graph.metadata_props.add()
    entry.key, entry.value = "skelunet", json.dumps(meta)
    onnx.checker.check_model(graph)
    onnx.save(graph, str(out_path))
    return out_path


def verify_export(model: Any, arch: Any, onnx_path: Path, maps: np.ndarray) -> float:
    """Max |onnxruntime − torch| probability over ``maps`` uint8 (N, H, W), 1 = obstacle."""
    from companion.learning.train import predict_prob
    from companion.skeleton.inference import OnnxSkelUnet

    runner = OnnxSkelUnet(onnx_path)
    ref = predict_prob(model, maps, arch)
    got = runner.probability_batch(maps)
    return float(np.abs(ref - got).max())
