"""``dataset make``, ``skeleton``, ``skeleton eval`` and ``train`` through ``python -m companion``'s main."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.cli import EXIT_BAD_INPUT, main
from companion.maps.dungeon import write_dungeon_set


@pytest.fixture(scope="module")
def map_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("maps")
    write_dungeon_set(d, 4, seed=99)
    return d


def test_dataset_make(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ds"
    assert (
        main(["dataset", "make", "--count", "10", "--seed", "3", "--out", str(out), "--nav-count", "3"]) == 0
    )
    assert "train 8, test 2" in capsys.readouterr().out
    assert (out / "dataset.npz").is_file() and len(list((out / "nav").glob("*.png"))) == 3
    indoor = tmp_path / "indoor"
    argv = ["dataset", "make", "--count", "10", "--seed", "3", "--out", str(indoor), "--source", "indoor"]
    assert main([*argv, "--nav-count", "0", "--no-progress"]) == 0
    assert json.loads((indoor / "dataset.json").read_text())["source"] == "indoor"


@pytest.mark.parametrize("method", ["skelunet", "zhang-suen", "medial-axis"])
def test_skeleton_writes_mask_of_map_size(map_dir: Path, tmp_path: Path, method: str) -> None:
    src = map_dir / "dungeon_00000.png"
    out = tmp_path / "mask.png"
    assert main(["skeleton", "--map", str(src), "--method", method, "--out", str(out)]) == 0
    mask = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    obstacle = cv2.imread(str(src), cv2.IMREAD_GRAYSCALE) > 127
    assert mask.shape == obstacle.shape and set(np.unique(mask)) <= {0, 255}
    assert (mask > 0).any() and not ((mask > 0) & obstacle).any()


def test_skeleton_eval_json(map_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["skeleton", "eval", "--maps", str(map_dir), "--json", "--query-maps", "2"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["n_maps"] == 4 and set(res["pixel"]) == {"0.5", "0.99"}
    assert 0.0 <= res["topology_agreement"] <= 1.0
    assert res["queries"]["pairs"] == 8 and res["queries"]["success_rate"]["astar"] > 0
    # --glob picks some of the folder's maps (dungeon_00000.png … dungeon_00003.png).
    assert main(["skeleton", "eval", "--maps", str(map_dir), "--glob", "*_0000[12].png", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_maps"] == 2
    assert main(["skeleton", "eval", "--maps", str(map_dir), "--glob", "*_maze.png"]) == EXIT_BAD_INPUT
    assert "no map files matching" in capsys.readouterr().err


def test_skeleton_eval_reads_every_map_format(capsys: pytest.CaptureFixture[str]) -> None:
    """The shared MovingAI grids and ROS maps (resampled to 0.125 m/cell) through ``--glob``."""
    from tests.shared_data import SHARED_DATA

    for folder, pattern, n in (("movingai", "room-*.map", 1), ("ros_maps", "*/*.yaml", 5)):
        argv = ["skeleton", "eval", "--maps", str(SHARED_DATA / folder), "--glob", pattern, "--json"]
        assert main([*argv, "--pairs-per-map", "0"]) == 0
        res = json.loads(capsys.readouterr().out)
        assert res["n_maps"] == n and 0.0 < res["pixel"]["0.5"]["f1"] <= 1.0


def test_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad_model = tmp_path / "bad.onnx"
    bad_model.write_bytes(b"\x00garbage")
    cases = [
        ["skeleton", "--map", str(tmp_path / "missing.png"), "--out", str(tmp_path / "m.png")],
        ["skeleton", "eval", "--maps", str(tmp_path / "nothing")],
        ["skeleton", "eval", "--maps", str(tmp_path), "--model", str(bad_model)],
        ["train", "--config", str(tmp_path / "none.toml")],
        ["skeleton", "--method", "zhang-suen"],
    ]
    blocked = tmp_path / "blocked.png"
    cv2.imwrite(str(blocked), np.full((16, 16), 255, dtype=np.uint8))
    cases.append(["skeleton", "--map", str(blocked), "--out", str(tmp_path / "m.png")])
    for argv in cases:
        assert main(argv) == EXIT_BAD_INPUT, argv
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err, err


def test_skeleton_notes_the_zhang_suen_fallback(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A hall wider than the training rooms: the mask is written and stderr says which skeleton it got."""
    hall = np.ones((80, 80), dtype=np.uint8)
    hall[2:78, 2:78] = 0
    src, out = tmp_path / "hall.png", tmp_path / "mask.png"
    cv2.imwrite(str(src), hall * 255)  # 255 = obstacle, as the dataset's PNGs
    assert main(["skeleton", "--map", str(src), "--method", "skelunet", "--out", str(out)]) == 0
    assert "1 free region(s) outside the model's training range" in capsys.readouterr().err
    assert cv2.imread(str(out), cv2.IMREAD_GRAYSCALE).any()
