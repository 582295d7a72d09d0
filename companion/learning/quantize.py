"""Int8 static quantisation of a SkelUnet ONNX graph (build time only: onnx + onnxruntime.quantization).

:func:`quantize_skelunet` calibrates onnxruntime's static quantiser on the model's own input planes
(``companion.skeleton.features.model_input``) of freshly generated training-style maps
(``companion.maps.dungeon.generate_dungeons``), writes a QDQ (or QOperator) graph, and copies the
SkelUnet metadata (architecture, validity range) into it, so
:class:`companion.skeleton.inference.OnnxSkelUnet` runs it like any other export. Nothing here is
imported at run time. Measured candidates and why none is the default: docs/skelunet.md.

    python -m companion.learning.quantize --model companion/skeleton/models/skelunet.onnx \
        --out runs/quant/skelunet-int8.onnx --calib-count 200 --calib-seed 8888
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from companion.errors import InputError, ModelError

__all__ = ["HEAD_NODE", "QuantizeOptions", "calibration_maps", "quantize_skelunet", "main"]

FORMATS = ("qdq", "qoperator")
CALIBRATION_METHODS = ("minmax", "entropy", "percentile")
HEAD_NODE = "head/head.2/Conv"  # skelunet-fast's last convolution: its output is the logit


@dataclass(frozen=True, kw_only=True)
class QuantizeOptions:
    """``quant_format``: ``qdq`` (QuantizeLinear/DequantizeLinear pairs) or ``qoperator`` (QLinearConv);
    ``per_channel``: one weight scale per output channel; ``activation_symmetric``: int8 activations
    with zero point 0 (else uint8, asymmetric); ``calibrate_method``: how activation ranges are chosen;
    ``calib_batch``: maps per calibration batch; ``keep_float``: nodes left in float32, each named by
    the end of its ONNX node name (``"head/head.2/Conv"``: the last convolution, whose output, the
    logit, decides the 0.5 threshold); ``op_types``: the operator types quantised (empty: onnxruntime's
    default set)."""

    quant_format: str = "qdq"
    per_channel: bool = True
    activation_symmetric: bool = False
    calibrate_method: str = "minmax"
    calib_batch: int = field(default=50)
    keep_float: tuple[str, ...] = ()
    op_types: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.quant_format not in FORMATS:
            raise InputError(f"quant_format must be one of {FORMATS}, got {self.quant_format!r}")
        if self.calibrate_method not in CALIBRATION_METHODS:
            raise InputError(
                f"calibrate_method must be one of {CALIBRATION_METHODS}, got {self.calibrate_method!r}"
            )
        if self.calib_batch < 1:
            raise InputError(f"calib_batch must be >= 1, got {self.calib_batch}")


def calibration_maps(count: int, seed: int) -> np.ndarray:
    """``count`` training-style 64² dungeons uint8 (count, 64, 64), 1 = obstacle, from ``seed``."""
    from companion.maps.dungeon import generate_dungeons

    if count < 1:
        raise InputError(f"calibration count must be >= 1, got {count}")
    maps, _ = generate_dungeons(count, seed=seed)
    return maps


class _Reader:
    """A ``CalibrationDataReader``: the model's input planes of ``maps``, ``batch`` maps at a time."""

    def __init__(self, maps: np.ndarray, arch: Any, batch: int) -> None:
        from companion.skeleton.features import model_input

        self._batches: Iterator[np.ndarray] = iter(
            [model_input(maps[i : i + batch], arch) for i in range(0, len(maps), batch)]
        )

    def get_next(self) -> dict[str, np.ndarray] | None:
        x = next(self._batches, None)
        return None if x is None else {"map": x}


def quantize_skelunet(
    model_path: Path, out_path: Path, calib: np.ndarray, *, options: QuantizeOptions | None = None
) -> Path:
    """Write an int8 static-quantised copy of the SkelUnet graph ``model_path`` to ``out_path``.

    Parameters
    ----------
    model_path : Path
        A float32 SkelUnet export (``companion.learning.export``).
    out_path : Path
        Where the quantised graph goes (its folder is created).
    calib : ndarray, uint8 (N, H, W)
        Calibration obstacle maps, 1 = obstacle (e.g. :func:`calibration_maps`).
    options : QuantizeOptions, optional
        Format and calibration choices.

    Returns
    -------
    Path
        ``out_path``.
    """
    import onnx
    from onnxruntime.quantization import (
        CalibrationMethod,
        QuantFormat,
        QuantType,
        quantize_static,
    )
    from onnxruntime.quantization.shape_inference import quant_pre_process

    from companion.skeleton.arch import get_arch

    opts = QuantizeOptions() if options is None else options
    model_path, out_path = Path(model_path), Path(out_path)
    if not model_path.is_file():
        raise ModelError(f"model file not found: {model_path}")
    calib = np.asarray(calib)
    if calib.ndim != 3 or len(calib) == 0:
        raise InputError(f"calibration maps must have shape (N, H, W) with N >= 1, got {calib.shape}")
    src = onnx.load(str(model_path))
    meta = {p.key: p.value for p in src.metadata_props}
    if "skelunet" not in meta:
        raise ModelError(f"{model_path} is not a SkelUnet export (no 'skelunet' metadata)")
    arch = get_arch(json.loads(meta["skelunet"])["arch"])
    names = [n.name for n in src.graph.node]
    excluded = [n for n in names if any(n.endswith(k) for k in opts.keep_float)]
    missing = [k for k in opts.keep_float if not any(n.endswith(k) for n in names)]
    if missing:
        raise InputError(f"keep_float names no node of {model_path.name}: {missing}")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    pre = out_path.with_suffix(".pre.onnx")
    quant_pre_process(str(model_path), str(pre), skip_symbolic_shape=True)
    try:
        quantize_static(
            str(pre),
            str(out_path),
            _Reader(calib, arch, opts.calib_batch),
            quant_format=QuantFormat.QDQ if opts.quant_format == "qdq" else QuantFormat.QOperator,
            per_channel=opts.per_channel,
            activation_type=QuantType.QInt8 if opts.activation_symmetric else QuantType.QUInt8,
            weight_type=QuantType.QInt8,
            calibrate_method={
                "minmax": CalibrationMethod.MinMax,
                "entropy": CalibrationMethod.Entropy,
                "percentile": CalibrationMethod.Percentile,
            }[opts.calibrate_method],
            nodes_to_exclude=excluded,
            op_types_to_quantize=list(opts.op_types) or None,
            extra_options={"ActivationSymmetric": opts.activation_symmetric},
        )
    finally:
        pre.unlink(missing_ok=True)
    q = onnx.load(str(out_path))
    del q.metadata_props[:]
    record = json.loads(meta["skelunet"])
    record["quantized"] = {
        "format": opts.quant_format,
        "per_channel": opts.per_channel,
        "activation": "int8 symmetric" if opts.activation_symmetric else "uint8 asymmetric",
        "calibrate_method": opts.calibrate_method,
        "calibration_maps": int(len(calib)),
        "kept_float": excluded,
        "op_types": list(opts.op_types),
        "from": model_path.name,
    }
    meta["skelunet"] = json.dumps(record)
    for key, value in meta.items():
        q.metadata_props.add(key=key, value=value)
    onnx.save(q, str(out_path))
    return out_path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, required=True, help="float32 SkelUnet .onnx")
    parser.add_argument("--out", type=Path, required=True, help="output int8 .onnx")
    parser.add_argument("--calib-count", type=int, default=200, help="calibration dungeons (default 200)")
    parser.add_argument("--calib-seed", type=int, default=8888, help="their seed (default 8888)")
    parser.add_argument("--format", choices=FORMATS, default="qdq")
    parser.add_argument("--per-tensor", action="store_true", help="one weight scale per tensor")
    parser.add_argument("--symmetric", action="store_true", help="int8 symmetric activations")
    parser.add_argument("--calibrate-method", choices=CALIBRATION_METHODS, default="minmax")
    parser.add_argument(
        "--keep-float", nargs="*", default=[], help="node-name endings left in float32 (head/head.2/Conv)"
    )
    parser.add_argument("--op-types", nargs="*", default=[], help="operator types to quantise (Conv ...)")
    args = parser.parse_args(argv)
    try:
        opts = QuantizeOptions(
            quant_format=args.format,
            per_channel=not args.per_tensor,
            activation_symmetric=args.symmetric,
            calibrate_method=args.calibrate_method,
            keep_float=tuple(args.keep_float),
            op_types=tuple(args.op_types),
        )
        quantize_skelunet(
            args.model, args.out, calibration_maps(args.calib_count, args.calib_seed), options=opts
        )
    except (InputError, ModelError) as exc:
        print(f"quantize: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
