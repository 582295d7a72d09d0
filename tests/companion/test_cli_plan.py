import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.cli import main
from tests.shared_data import SHARED_DATA

ROOM = np.ones((32, 48), np.uint8)
ROOM[2:14, 2:20] = 0
ROOM[8:11, 20:30] = 0  # a corridor to the second room
ROOM[2:20, 30:46] = 0
ROOM[24:30, 4:12] = 0  # a separate closet


@pytest.fixture()
def map_png(tmp_path):
    path = tmp_path / "room.png"
    cv2.imwrite(str(path), ROOM * 255)
    return path


def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("method", ["zhang-suen", "astar", "maprm"])
def test_plan_json(map_png, capsys, method):
    code, out, _ = _run(
        ["plan", "--map", str(map_png), "--start", "5,5", "--goal", "40,15", "--method", method, "--json"],
        capsys,
    )
    assert code == 0
    rep = json.loads(out)
    assert rep["status"] == "ok" and rep["method"] == method
    assert rep["path_px"][0] == [5, 5] and rep["path_px"][-1] == [40, 15]
    assert len(rep["path_m"]) == len(rep["path_px"])
    # 0.125 m cells, origin at the bottom-left corner: cell (x=5, y=5) centre is at (0.6875, 3.3125) m.
    assert rep["path_m"][0] == pytest.approx([0.6875, (32 - 5 - 0.5) * 0.125])
    assert rep["length_m"] == pytest.approx(rep["length_px"] * 0.125)
    assert rep["length_m"] >= np.hypot(35, 10) * 0.125 / 1.0001
    assert isinstance(rep["timings_ms"], dict) and rep["timings_ms"]
    assert {"vertices", "edges"} <= rep.keys()
    for x, y in rep["path_px"]:
        assert ROOM[y, x] == 0


def test_plan_in_metres_and_plot(map_png, tmp_path, capsys):
    plot = tmp_path / "plan.png"
    code, out, _ = _run(
        [
            "plan",
            "--map",
            str(map_png),
            "--start-m",
            "0.7,3.3",
            "--goal-m",
            "5.0,2.3",
            "--method",
            "zhang-suen",
            "--json",
            "--plot",
            str(plot),
        ],
        capsys,
    )
    assert code == 0
    rep = json.loads(out)
    assert rep["path_px"][0] == [5, 5]
    img = cv2.imread(str(plot))
    assert img is not None and img.shape[0] > 100


def test_no_path_exit_3(map_png, capsys):
    code, out, err = _run(
        [
            "plan",
            "--map",
            str(map_png),
            "--start",
            "5,5",
            "--goal",
            "6,26",
            "--method",
            "zhang-suen",
            "--json",
        ],
        capsys,
    )
    assert code == 3
    assert json.loads(out)["status"] == "no_path"
    assert "different free regions" in err
    code, _, err = _run(
        ["plan", "--map", str(map_png), "--start", "0,0", "--goal", "6,26", "--method", "astar"], capsys
    )
    assert code == 3 and "obstacle" in err


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--start", "5,5", "--goal", "99,5"], "outside"),
        (["--start", "5;5", "--goal", "6,6"], "X,Y"),
        (["--start", "nan,5", "--goal", "6,6"], "finite"),
        (["--goal", "6,6"], "exactly one"),
    ],
)
def test_bad_input_exit_2(map_png, capsys, args, needle):
    code, _, err = _run(["plan", "--map", str(map_png), "--method", "astar", *args], capsys)
    assert code == 2 and needle in err and "Traceback" not in err


def test_missing_and_corrupt_files_exit_2(tmp_path, capsys):
    code, _, err = _run(
        ["plan", "--map", str(tmp_path / "nope.png"), "--start", "1,1", "--goal", "2,2"], capsys
    )
    assert code == 2 and err.count("\n") == 1
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG garbage")
    code, _, err = _run(
        ["plan", "--map", str(bad), "--start", "1,1", "--goal", "2,2", "--method", "astar"], capsys
    )
    assert code == 2 and err.count("\n") == 1


def test_subprocess_one_line_no_traceback(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "companion",
            "plan",
            "--map",
            str(tmp_path / "x.yaml"),
            "--start",
            "1,1",
            "--goal",
            "2,2",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=Path(__file__).resolve().parents[2],
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_roadmap_file_is_written_then_reused(map_png, tmp_path, capsys):
    rm_file = tmp_path / "room.npz"
    argv = [
        "plan",
        "--map",
        str(map_png),
        "--start",
        "5,5",
        "--goal",
        "40,15",
        "--method",
        "zhang-suen",
        "--json",
        "--roadmap",
        str(rm_file),
    ]
    code, out, _ = _run(argv, capsys)
    assert code == 0 and rm_file.exists()
    first = json.loads(out)
    code, out, _ = _run(argv, capsys)
    second = json.loads(out)
    assert code == 0 and "roadmap_load" in second["timings_ms"] and "skeleton" not in second["timings_ms"]
    assert second["path_px"] == first["path_px"]
    other = ["plan", "--map", str(map_png), "--start", "5,5", "--goal", "40,15", "--method", "maprm"]
    code, _, err = _run([*other, "--roadmap", str(rm_file)], capsys)
    assert code == 2 and "built with 'zhang-suen'" in err


def test_negative_world_points_parse(capsys):
    yaml = SHARED_DATA / "ros_maps" / "turtlebot3_world" / "turtlebot3_world.yaml"
    code, out, err = _run(
        [
            "plan",
            "--map",
            str(yaml),
            "--start-m",
            "-1.5,0",
            "--goal-m",
            "1.5,0.5",
            "--method",
            "zhang-suen",
            "--json",
        ],
        capsys,
    )
    assert code == 0, err
    rep = json.loads(out)
    assert rep["path_m"][0] == pytest.approx([-1.5, 0.0], abs=0.05)
    assert rep["path_m"][-1] == pytest.approx([1.5, 0.5], abs=0.05)


def test_plan_with_another_skelunet_model(map_png, tmp_path, capsys):
    """``--model`` swaps the SkelUnet graph; a saved roadmap records which model built it."""
    from companion.skeleton.skelunet import MODELS_DIR

    other = MODELS_DIR / "skelunet-paper.onnx"
    rm_file = tmp_path / "rm.npz"
    query = ["plan", "--map", str(map_png), "--start", "5,5", "--goal", "40,15", "--json"]
    code, out, _ = _run([*query, "--model", str(other), "--roadmap", str(rm_file)], capsys)
    assert code == 0 and json.loads(out)["path_px"][-1] == [40, 15]
    from companion.roadmap.graph import Roadmap

    assert Roadmap.load(rm_file).method == "skelunet@skelunet-paper.onnx"
    code, _, err = _run([*query, "--roadmap", str(rm_file)], capsys)  # the shipped model: not this roadmap
    assert code == 2 and "skelunet@skelunet-paper.onnx" in err
    shipped = tmp_path / "shipped.npz"
    assert _run([*query, "--roadmap", str(shipped)], capsys)[0] == 0
    a, b = Roadmap.load(rm_file), Roadmap.load(shipped)
    assert b.method == "skelunet" and not np.array_equal(a.vertices_rc, b.vertices_rc)  # the model ran
    code, _, err = _run([*query, "--model", str(tmp_path / "none.onnx")], capsys)
    assert code == 2 and "not found" in err
    code, _, err = _run([*query, "--model", str(other), "--method", "astar"], capsys)
    assert code == 2 and "--model is for --method skelunet" in err
