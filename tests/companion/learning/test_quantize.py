"""Int8 static quantisation of the shipped SkelUnet graph (companion.learning.quantize)."""

import json

import numpy as np
import onnx
import pytest

from companion.errors import InputError, ModelError
from companion.learning.metrics import pixel_scores
from companion.learning.quantize import (
    HEAD_NODE,
    QuantizeOptions,
    calibration_maps,
    main,
    quantize_skelunet,
)
from companion.skeleton.inference import OnnxSkelUnet
from companion.skeleton.skelunet import DEFAULT_MODEL_PATH


@pytest.fixture(scope="module")
def calib():
    return calibration_maps(24, seed=8888)


@pytest.fixture(scope="module")
def int8_path(tmp_path_factory, calib):
    out = tmp_path_factory.mktemp("q") / "int8.onnx"
    return quantize_skelunet(DEFAULT_MODEL_PATH, out, calib, options=QuantizeOptions(calib_batch=8))


def test_quantized_graph_is_int8_and_keeps_the_metadata(int8_path):
    model = onnx.load(str(int8_path))
    ops = {n.op_type for n in model.graph.node}
    assert {"QuantizeLinear", "DequantizeLinear"} <= ops
    meta = json.loads({p.key: p.value for p in model.metadata_props}["skelunet"])
    assert meta["arch"] == "skelunet-fast" and meta["max_wall_distance_cells"] == 25
    assert meta["quantized"]["format"] == "qdq" and meta["quantized"]["calibration_maps"] == 24
    assert not int8_path.with_suffix(".pre.onnx").exists()


def test_quantized_skeleton_stays_close_to_float(int8_path):
    maps = calibration_maps(40, seed=4242)  # maps the calibration never saw
    ref = OnnxSkelUnet(DEFAULT_MODEL_PATH).probability_batch(maps)
    q = OnnxSkelUnet(int8_path).probability_batch(maps)
    assert q.shape == ref.shape and q.dtype == np.float32
    agree = pixel_scores(q * (maps == 0), ref >= 0.5, threshold=0.5)
    assert agree.f1 > 0.93  # measured 0.96-0.97 against the float graph's own skeleton


def test_keep_float_leaves_that_conv_in_float(tmp_path, calib):
    out = quantize_skelunet(
        DEFAULT_MODEL_PATH, tmp_path / "k.onnx", calib[:8], options=QuantizeOptions(keep_float=(HEAD_NODE,))
    )
    model = onnx.load(str(out))
    head = [n for n in model.graph.node if n.name.endswith(HEAD_NODE)]
    assert len(head) == 1 and head[0].op_type == "Conv"
    weight = next(i for i in model.graph.initializer if i.name == head[0].input[1])
    assert weight.data_type == onnx.TensorProto.FLOAT


def test_bad_inputs(tmp_path, calib):
    with pytest.raises(InputError, match="quant_format"):
        QuantizeOptions(quant_format="int4")
    with pytest.raises(InputError, match="calibrate_method"):
        QuantizeOptions(calibrate_method="mse")
    with pytest.raises(InputError, match="keep_float names no node"):
        quantize_skelunet(
            DEFAULT_MODEL_PATH, tmp_path / "x.onnx", calib[:2], options=QuantizeOptions(keep_float=("nope",))
        )
    with pytest.raises(ModelError, match="not found"):
        quantize_skelunet(tmp_path / "missing.onnx", tmp_path / "x.onnx", calib[:2])
    with pytest.raises(InputError, match="calibration maps"):
        quantize_skelunet(DEFAULT_MODEL_PATH, tmp_path / "x.onnx", calib[0])
    with pytest.raises(InputError, match="calibration count"):
        calibration_maps(0, seed=1)


def test_cli_bad_input_is_exit_2(tmp_path, capsys):
    argv = ["--model", str(tmp_path / "none.onnx"), "--out", str(tmp_path / "o.onnx"), "--calib-count", "2"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "not found" in err and len(err.strip().splitlines()) == 1
