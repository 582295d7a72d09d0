"""Export a trained SkelUnet model to ONNX (dynamic N, H, W); check onnxruntime against torch (imports torch).

A checkpoint is read back with ``companion.learning.model.load_trained``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import torch

from companion.learning.model import predict_prob
from companion.skeleton.arch import Arch
from companion.skeleton.inference import INPUT_NAME, OUTPUT_NAME, OnnxSkelUnet

__all__ = ["export_onnx", "verify_export"]

OPSET = 17


def export_onnx(model: Any, arch: Arch, out_path: Path, *, extra_meta: dict | None = None) -> Path:
    """Write ``model`` + sigmoid as an ONNX graph ``map`` (N, 1, H', W') → ``prob`` (N, 1, h, w)."""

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


def verify_export(model: Any, arch: Arch, onnx_path: Path, maps: np.ndarray) -> float:
    """Max |onnxruntime − torch| probability over ``maps`` uint8 (N, H, W), 1 = obstacle."""
    runner = OnnxSkelUnet(onnx_path)
    ref = predict_prob(model, maps, arch)
    got = runner.probability_batch(maps)
    return float(np.abs(ref - got).max())
