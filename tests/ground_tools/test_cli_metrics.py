"""``python -m ground_tools metrics``: real map and path files, JSON and table output, one-line errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from companion.maps.io import load_map
from ground_tools.cli import load_path_file, main
from ground_tools.metrics import navigation_metrics
from tests.shared_data import REPO, SHARED_DATA

OCC = np.zeros((6, 8), dtype=np.uint8)
OCC[2, 5] = OCC[0, 0] = 1
PATH_XY = np.array([[1, 2], [3, 3], [6, 4]])  # (col, row)


@pytest.fixture
def files(tmp_path: Path) -> tuple[Path, Path]:
    map_file = tmp_path / "m.npy"
    np.save(map_file, OCC)
    path_file = tmp_path / "p.npy"
    np.save(path_file, PATH_XY)
    return map_file, path_file


def _json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert err == ""
    return json.loads(out)


@pytest.mark.parametrize("definition", ["paper", "barn"])
def test_json_matches_the_api(files, capsys, definition: str) -> None:
    map_file, path_file = files
    doc = _json(
        capsys,
        ["metrics", "--map", str(map_file), "--path", str(path_file), "--definition", definition, "--json"],
    )
    assert doc["schema"] == "skelnav.ground.metrics" and doc["version"] == 1
    assert doc["definition"] == definition and doc["n_vertices"] == 3
    assert doc["metrics"] == navigation_metrics(OCC, PATH_XY, definition)


def test_csv_with_and_without_header_and_float_cells(files, tmp_path: Path, capsys) -> None:
    map_file, path_file = files
    ref = _json(capsys, ["metrics", "--map", str(map_file), "--path", str(path_file), "--json"])["metrics"]
    for name, text in {
        "h.csv": "x,y\n1,2\n3,3\n6,4\n",
        "n.csv": "1,2\n3 , 3\n\n6,4\n",
        "f.csv": "# a comment\nX, Y\n1.0,2.0\n3.0,3.0\n6.0,4.0\n",
    }.items():
        (tmp_path / name).write_text(text)
        doc = _json(capsys, ["metrics", "--map", str(map_file), "--path", str(tmp_path / name), "--json"])
        assert doc["metrics"] == ref, name
    np.save(tmp_path / "f.npy", PATH_XY.astype(float))
    assert (
        _json(capsys, ["metrics", "--map", str(map_file), "--path", str(tmp_path / "f.npy"), "--json"])[
            "metrics"
        ]
        == ref
    )
    assert np.array_equal(load_path_file(tmp_path / "h.csv"), PATH_XY)


def test_table_output(files, capsys) -> None:
    map_file, path_file = files
    assert main(["metrics", "--map", str(map_file), "--path", str(path_file), "--definition", "barn"]) == 0
    out = capsys.readouterr().out
    assert (
        "arc / chord" in out and "tortuosity_arc_over_chord" in out and "distance_to_closest_obstacle" in out
    )


def test_undefined_values_are_null_in_json(files, tmp_path: Path, capsys) -> None:
    map_file, _ = files
    np.save(tmp_path / "one.npy", np.array([[2, 2]]))
    doc = _json(capsys, ["metrics", "--map", str(map_file), "--path", str(tmp_path / "one.npy"), "--json"])
    assert doc["metrics"]["tortuosity_chord_over_arc"] is None and doc["metrics"]["dispersion"] is None
    assert math.isfinite(doc["metrics"]["average_visibility"])


@pytest.mark.parametrize(
    ("content", "suffix", "needle"),
    [
        ("1,2\n9,9\n", ".csv", "vertex 1 X,Y = 9,9 lies outside the 8x6 map"),
        ("1,2\n3,a\n", ".csv", ":2: x,y must be numbers"),
        ("1,2,3\n", ".csv", "two columns"),
        ("x,y\n", ".csv", "no x,y rows"),
        ("1.5,2\n", ".csv", "whole cells"),
        ("1,2\n", ".txt", "must be .npy or .csv"),
        (None, ".npy", "shape (3,)"),
        ("not a numpy file", ".npy", "cannot read path file"),
        ("", ".npy", "cannot read path file"),
    ],
)
def test_bad_path_files_are_one_line_and_exit_2(
    files, tmp_path: Path, capsys, content, suffix, needle
) -> None:
    map_file, _ = files
    bad = tmp_path / f"bad{suffix}"
    if content is None:
        np.save(bad, np.arange(3))
    else:
        bad.write_text(content)
    assert main(["metrics", "--map", str(map_file), "--path", str(bad)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and needle in err, err


def test_bad_map_and_arguments_exit_2(files, tmp_path: Path, capsys) -> None:
    _, path_file = files
    assert main(["metrics", "--map", str(tmp_path / "none.png"), "--path", str(path_file)]) == 2
    assert "does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["metrics", "--map", "m.png", "--path", str(path_file), "--definition", "astar"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "invalid choice: 'astar'" in err


@pytest.mark.skipif(not SHARED_DATA.is_dir(), reason="shared reference data not present")
def test_python_dash_m_on_a_paper_map_and_a_bad_call() -> None:
    maps = SHARED_DATA / "paper_metrics"
    case = json.loads((maps / "expected.json").read_text())[0]
    cmd = [sys.executable, "-m", "ground_tools", "metrics", "--map", str(maps / case["map"])]
    done = subprocess.run(
        [*cmd, "--path", str(maps / case["path"]), "--json"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)["metrics"]
    for key, value in got.items():
        assert abs(value - case[key]) <= 1e-12
    grid = load_map(maps / case["map"])
    assert got == navigation_metrics(grid, np.load(maps / case["path"]), "paper")
    bad = subprocess.run(
        [*cmd, "--path", "missing.npy"], cwd=REPO, capture_output=True, text=True, timeout=60
    )
    assert bad.returncode == 2 and bad.stdout == "" and bad.stderr.count("\n") == 1
    assert "Traceback" not in bad.stderr and "missing.npy" in bad.stderr
