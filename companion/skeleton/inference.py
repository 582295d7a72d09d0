"""SkelUnet CPU fast path: the exported ONNX graph run by onnxruntime (no torch needed).

The graph (written by ``companion.learning.export``) takes ``map`` float32 (N, C, H', W'), the feature
planes of the obstacle-padded map that the architecture names (``companion.skeleton.features``), and
returns ``prob`` float32 (N, 1, h, w), the skeleton probability of the padded map's cells (see
``padding_for``). Its metadata names the architecture, so :class:`OnnxSkelUnet` can take a free mask
of any size at 0.125 m/cell: it pads, computes the planes, runs, and crops back to the map's own size.
Resampling maps of another resolution to 0.125 m/cell is the caller's job (``companion.maps.resample``).
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from companion.errors import InputError, ModelError
from companion.skeleton.arch import get_arch
from companion.skeleton.features import model_input

__all__ = ["OnnxSkelUnet", "load_runner", "read_model_meta"]

INPUT_NAME = "map"
OUTPUT_NAME = "prob"


def read_model_meta(session: Any, path: Path) -> dict:
    meta = session.get_modelmeta().custom_metadata_map
    if "skelunet" not in meta:
        raise ModelError(f"{path} is not a SkelUnet export (no 'skelunet' metadata)")
    try:
        return json.loads(meta["skelunet"])
    except json.JSONDecodeError as exc:
        raise ModelError(f"{path}: bad SkelUnet metadata: {exc}") from exc


def _session(path: Path, threads: int) -> Any:
    import onnxruntime as ort  # imported on first use: a process that never runs the model skips it

    if not path.is_file():
        raise ModelError(f"model file not found: {path}")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
    opts.log_severity_level = 3
    try:
        return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own untyped errors for corrupt graphs
        raise ModelError(
            f"cannot load model {path}: {type(exc).__name__}: {str(exc).splitlines()[0][:200]}"
        ) from exc


class OnnxSkelUnet:
    """A loaded SkelUnet graph. ``threads``: onnxruntime intra-op threads (1 is fastest at 64²)."""

    def __init__(self, path: Path, *, threads: int = 1) -> None:
        if threads < 1:
            raise InputError(f"threads must be >= 1, got {threads}")
        self.path = Path(path)
        self.session = _session(self.path, threads)
        self.meta = read_model_meta(self.session, self.path)
        try:
            self.arch = get_arch(self.meta["arch"])
        except (KeyError, InputError) as exc:
            raise ModelError(f"{self.path}: unknown architecture in metadata: {exc}") from exc

    def probability_batch(self, obstacle: np.ndarray, *, chunk: int = 256) -> np.ndarray:
        """Probabilities float32 (N, H, W) for obstacle maps (N, H, W), 1 = obstacle (uint8/bool/float).

        Any N: the graph runs on at most ``chunk`` maps at a time, which bounds its activation memory."""
        obstacle = np.asarray(obstacle)
        if obstacle.ndim != 3 or obstacle.shape[0] == 0 or min(obstacle.shape[1:]) == 0:
            raise InputError(f"maps must have shape (N, H, W) with N, H, W >= 1, got {obstacle.shape}")
        if len(obstacle) > chunk:
            return np.concatenate(
                [self._run(obstacle[i : i + chunk]) for i in range(0, len(obstacle), chunk)]
            )
        return self._run(obstacle)

    def _run(self, obstacle: np.ndarray) -> np.ndarray:
        h, w = obstacle.shape[1:]
        y = self.session.run([OUTPUT_NAME], {INPUT_NAME: model_input(obstacle, self.arch)})[0]
        if y.shape[2:] == (h, w):
            return y[:, 0]
        return np.ascontiguousarray(y[:, 0, :h, :w])

    def probability(self, free: np.ndarray) -> np.ndarray:
        """Probabilities float32 (H, W) for one free mask bool (H, W), True = free."""
        free = np.asarray(free, dtype=bool)
        if not free.any():
            raise InputError("the map has no free space")
        return self.probability_batch((~free)[None])[0]


@lru_cache(maxsize=4)
def _cached_runner(path: str, mtime_ns: int, threads: int) -> OnnxSkelUnet:
    return OnnxSkelUnet(Path(path), threads=threads)


def load_runner(path: Path, *, threads: int = 1) -> OnnxSkelUnet:
    """An :class:`OnnxSkelUnet` for ``path``, shared between callers (reloaded if the file changes)."""
    p = Path(path).resolve()
    if not p.is_file():
        raise ModelError(f"model file not found: {p}")
    return _cached_runner(str(p), p.stat().st_mtime_ns, threads)
