"""``range``: a dataset's validity range written into an export's metadata, the graph left as it is."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from companion.cli import main
from companion.learning.dataset import load_dataset, make_dataset
from companion.maps.dungeon import generate_dungeons
from companion.skeleton.features import training_range
from companion.skeleton.inference import OnnxSkelUnet
from companion.skeleton.skelunet import DEFAULT_MODEL_PATH


def test_range_rewrites_the_metadata_and_keeps_the_graph(tmp_path: Path, capsys) -> None:
    make_dataset(tmp_path / "ds", count=20, seed=3, nav_count=2, val_count=4)
    model = tmp_path / "m.onnx"
    shutil.copy(DEFAULT_MODEL_PATH, model)
    maps, _ = generate_dungeons(4, seed=9)
    before = OnnxSkelUnet(model).probability_batch(maps)
    assert main(["range", "--model", str(model), "--dataset", str(tmp_path / "ds")]) == 0
    seen = training_range(load_dataset(tmp_path / "ds").train_maps)
    runner = OnnxSkelUnet(model)
    assert {key: runner.meta[key] for key in seen} == seen
    assert runner.meta["arch"] == "skelunet-fast"
    assert np.array_equal(runner.probability_batch(maps), before)
    assert "validity range" in capsys.readouterr().out


def test_range_refuses_a_file_that_is_not_an_export(tmp_path: Path, capsys) -> None:
    make_dataset(tmp_path / "ds", count=20, seed=3, nav_count=2, val_count=4)
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a graph")
    assert main(["range", "--model", str(junk), "--dataset", str(tmp_path / "ds")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "junk.onnx" in err[0]
    assert junk.read_bytes() == b"not a graph"
