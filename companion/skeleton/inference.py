"""SkelUnet CPU fast path: the exported ONNX graph run by onnxruntime (no torch needed).

The graph (written by ``companion.learning.export``) takes ``map`` float32 (N, C, H', W'), the feature
planes of the obstacle-padded map that the architecture names (``companion.skeleton.features``), and
returns ``prob`` float32 (N, 1, h, w), the skeleton probability of the padded map's cells (see
``padding_for``). Its metadata names the architecture, so :class:`OnnxSkelUnet` can take a free mask
of any size at 0.125 m/cell: it pads, computes the planes, runs, and crops back to the map's own size.
Resampling maps of another resolution to 0.125 m/cell is the caller's job (``companion.maps.resample``).

Devices: ``device="cpu"`` runs onnxruntime's CPU provider; ``"cuda"`` its CUDA provider (an InputError if
this onnxruntime build has none); ``"auto"`` (the default, :data:`DEFAULT_DEVICE`) CUDA when
``onnxruntime.get_available_providers()`` lists it, else the CPU. TensorRT is never picked automatically:
it builds an engine for every new input shape, which costs more than the network on the first call.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from companion.errors import InputError, ModelError
from companion.maps.regions import region_boxes
from companion.skeleton.arch import FoldUnetArch, get_arch
from companion.skeleton.features import CELLS_PER_METRE, model_input

__all__ = [
    "DEFAULT_DEVICE",
    "DEVICES",
    "OnnxSkelUnet",
    "load_runner",
    "read_model_meta",
    "select_providers",
]

INPUT_NAME = "map"
OUTPUT_NAME = "prob"
DEVICES = ("auto", "cpu", "cuda")
DEFAULT_DEVICE = "auto"  # the one home of the default: PlannerOptions and the skeletonizer read it
CPU_PROVIDER = "CPUExecutionProvider"
CUDA_PROVIDER = "CUDAExecutionProvider"


def select_providers(device: str, available: list[str] | tuple[str, ...]) -> tuple[str, list[str]]:
    """(the device used, ``"cpu"`` or ``"cuda"``; onnxruntime providers in priority order) for ``device``.

    ``available``: ``onnxruntime.get_available_providers()``. ``"cuda"`` without the CUDA provider is an
    InputError naming what this onnxruntime build offers; ``"auto"`` takes CUDA when it is there."""
    if device not in DEVICES:
        raise InputError(f"device must be one of {', '.join(DEVICES)}, got {device!r}")
    has_cuda = CUDA_PROVIDER in available
    if device == "cuda" and not has_cuda:
        raise InputError(
            "device cuda: this onnxruntime has no CUDAExecutionProvider (available: "
            f"{', '.join(available) or 'none'}); install onnxruntime-gpu or use --device cpu"
        )
    if device == "cpu" or not has_cuda:
        return "cpu", [CPU_PROVIDER]
    return "cuda", [CUDA_PROVIDER, CPU_PROVIDER]


def read_model_meta(session: Any, path: Path) -> dict:
    meta = session.get_modelmeta().custom_metadata_map
    if "skelunet" not in meta:
        raise ModelError(f"{path} is not a SkelUnet export (no 'skelunet' metadata)")
    try:
        return json.loads(meta["skelunet"])
    except json.JSONDecodeError as exc:
        raise ModelError(f"{path}: bad SkelUnet metadata: {exc}") from exc


def _session(path: Path, threads: int, device: str) -> tuple[Any, str]:
    """(an onnxruntime session for ``path``, the device it runs on)."""
    import onnxruntime as ort  # imported on first use: a process that never runs the model skips it

    used, providers = select_providers(device, ort.get_available_providers())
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
        session = ort.InferenceSession(str(path), opts, providers=providers)
    except Exception as exc:  # onnxruntime raises its own untyped errors for corrupt graphs
        raise ModelError(
            f"cannot load model {path}: {type(exc).__name__}: {str(exc).splitlines()[0][:200]}"
        ) from exc
    if used == "cuda" and CUDA_PROVIDER not in session.get_providers():
        # The provider is listed but did not start (no driver, missing CUDA libraries): onnxruntime
        # falls back to the CPU with a warning. Asked for explicitly, that is an error; auto takes the CPU.
        if device == "cuda":
            raise InputError("device cuda: onnxruntime's CUDA provider failed to start (see its log)")
        used = "cpu"
    return session, used


class OnnxSkelUnet:
    """A loaded SkelUnet graph. ``threads``: onnxruntime intra-op CPU threads (1 is fastest at 64²);
    ``device``: ``"auto"``, ``"cpu"`` or ``"cuda"`` (see the module docstring); ``self.device`` is the
    one used."""

    def __init__(self, path: Path, *, threads: int = 1, device: str = DEFAULT_DEVICE) -> None:
        if threads < 1:
            raise InputError(f"threads must be >= 1, got {threads}")
        self.path = Path(path)
        self.session, self.device = _session(self.path, threads, device)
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
        return self._run_input(model_input(obstacle, self.arch), obstacle.shape[1:])

    def _run_input(self, x: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        """Probabilities (N, H, W) from the input planes ``x`` of maps (H, W) = ``shape``."""
        h, w = shape
        y = self.session.run([OUTPUT_NAME], {INPUT_NAME: x})[0]
        if y.shape[2:] == (h, w):
            return y[:, 0]
        return np.ascontiguousarray(y[:, 0, :h, :w])

    def input_planes(self, free: np.ndarray) -> np.ndarray:
        """The network's input planes for one free mask bool (H, W): float32 (1, C, H', W'), for
        :meth:`probability_of_input` (computed apart so that a caller can read them first)."""
        free = np.asarray(free, dtype=bool)
        if not free.any():
            raise InputError("the map has no free space")
        return model_input((~free)[None], self.arch)

    def wall_distance_of_input(self, planes: np.ndarray, shape: tuple[int, int]) -> np.ndarray | None:
        """Each cell's chessboard distance in cells to the nearest wall, float32 (H, W), read off the
        ``dist_chessboard`` plane of :meth:`input_planes` (clipped at ``features.CLIP_CELLS``: exact below
        it, "at least" at it), or None if the architecture has no such plane."""
        if "dist_chessboard" not in self.arch.inputs:
            return None
        plane = planes[0, self.arch.inputs.index("dist_chessboard"), : shape[0], : shape[1]]
        return plane * np.float32(CELLS_PER_METRE)  # cells / 8 in the plane: exact in float32

    def probability_of_input(
        self, planes: np.ndarray, shape: tuple[int, int], pieces: tuple[np.ndarray, int] | None = None
    ) -> np.ndarray:
        """Probabilities float32 (H, W) from :meth:`input_planes` of a map (H, W) = ``shape``.

        ``pieces``: only the cells labelled 1..count in ``pieces`` = (int (H, W), count) are wanted (e.g.
        the free regions in the network's range, renumbered), every other cell gets 0. The graph then runs
        on windows of the planes, each holding some of them and the architecture's receptive radius
        around them (aligned to its strides), which gives them the whole map's values bit for bit
        (tested): one window around each of up to ``_MAX_WINDOWS`` pieces where that is fewer cells than
        one window around all, and none where no cell is labelled."""
        if pieces is None:
            return self._run_input(planes, shape)[0]
        within = pieces[0] > 0
        out = np.zeros(shape, dtype=np.float32)
        if pieces[1] == 0 or not within.any():
            return out
        if not isinstance(self.arch, FoldUnetArch):  # the paper's valid convolutions: the whole map
            np.copyto(out, self._run_input(planes, shape)[0], where=within)
            return out
        windows, labels = _windows(pieces, planes.shape[2:], self.arch)
        for k, (r0, r1, c0, c1) in enumerate(windows.tolist()):
            h, w = min(r1, shape[0]) - r0, min(c1, shape[1]) - c0
            y = self._run_input(np.ascontiguousarray(planes[:, :, r0:r1, c0:c1]), (h, w))[0]
            box = (slice(r0, r0 + h), slice(c0, c0 + w))
            # Only the cells the window was made for: another piece's cells near its edge lack the context.
            np.copyto(out[box], y, where=within[box] if labels is None else labels[box] == k + 1)
        return out

    def probability(self, free: np.ndarray) -> np.ndarray:
        """Probabilities float32 (H, W) for one free mask bool (H, W), True = free."""
        free = np.asarray(free, dtype=bool)
        if not free.any():
            raise InputError("the map has no free space")
        return self.probability_batch((~free)[None])[0]


_MAX_WINDOWS = 16  # more pieces to cover (specks all over): one window around them all


def _windows(
    pieces: tuple[np.ndarray, int], padded: tuple[int, int], arch: FoldUnetArch
) -> tuple[np.ndarray, np.ndarray | None]:
    """Windows int64 (K, 4) (row_start, row_stop, col_start, col_stop) of the padded input planes
    (H', W') = ``padded`` that cover the cells labelled in ``pieces`` (labels (H, W) 1..count, count >= 1:
    the 8-connected pieces of the cells wanted) with ``arch``'s receptive radius around them, aligned to
    its strides, and the labels of the pieces they were made for: one window per piece (up to
    ``_MAX_WINDOWS``; piece k + 1 for window k) where their cells add up to fewer than one window around
    all of them, else that one (labels None: all the cells wanted)."""
    labels, count = pieces
    boxes = region_boxes(labels, count)[1:]
    whole = np.concatenate([boxes[:, [0, 2]].min(axis=0), boxes[:, [1, 3]].max(axis=0)])[[0, 2, 1, 3]]
    radius, step = arch.receptive_radius_px, arch.multiple_px
    windows = np.vstack([boxes, whole[None]]) if count <= _MAX_WINDOWS else whole[None]
    windows[:, [0, 2]] = np.maximum(windows[:, [0, 2]] - radius, 0) // step * step
    windows[:, 1] = np.minimum(-(-(windows[:, 1] + radius) // step) * step, padded[0])
    windows[:, 3] = np.minimum(-(-(windows[:, 3] + radius) // step) * step, padded[1])
    cells = (windows[:, 1] - windows[:, 0]) * (windows[:, 3] - windows[:, 2])
    if len(windows) > 1 and cells[:-1].sum() < cells[-1]:
        return windows[:-1], labels
    return windows[-1:], None


@lru_cache(maxsize=4)
def _cached_runner(path: str, mtime_ns: int, threads: int, device: str) -> OnnxSkelUnet:
    return OnnxSkelUnet(Path(path), threads=threads, device=device)


def load_runner(path: Path, *, threads: int = 1, device: str = DEFAULT_DEVICE) -> OnnxSkelUnet:
    """An :class:`OnnxSkelUnet` for ``path``, shared between callers (reloaded if the file changes)."""
    if device not in DEVICES:
        raise InputError(f"device must be one of {', '.join(DEVICES)}, got {device!r}")
    p = Path(path).resolve()
    if not p.is_file():
        raise ModelError(f"model file not found: {p}")
    return _cached_runner(str(p), p.stat().st_mtime_ns, threads, device)
