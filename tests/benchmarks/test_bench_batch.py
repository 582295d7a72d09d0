"""benchmarks/bench_batch.py run as the script it is: CSV rows, MovingAI optimal lengths, bad input."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.shared_data import SHARED_DATA

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_batch.py"
ROOM = np.ones((32, 48), np.uint8)
ROOM[2:14, 2:20] = 0
ROOM[8:11, 20:30] = 0  # a corridor to the second room
ROOM[2:20, 30:46] = 0
ROOM[24:30, 4:12] = 0  # a separate closet


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=300, check=False
    )


def test_random_queries_write_one_row_per_query_and_method(tmp_path: Path) -> None:
    maps = tmp_path / "maps"
    maps.mkdir()
    cv2.imwrite(str(maps / "a.png"), ROOM * 255)
    cv2.imwrite(str(maps / "b.png"), np.pad(ROOM, 2, constant_values=1) * 255)
    out = tmp_path / "r.csv"
    proc = _run("--maps", str(maps), "--methods", "zhang-suen,astar", "--queries", "5", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 2 * 2 * 5
    assert all(r["status"] == "ok" for r in rows)  # the sampler's pairs share a free region
    assert "solved" in proc.stdout


def test_movingai_scenarios_reach_their_optimal_lengths(tmp_path: Path) -> None:
    data = SHARED_DATA / "movingai"
    out = tmp_path / "scen.csv"
    scen = data / "random-32-32-10-random-1.scen"
    proc = _run("--maps", str(data), "--scen", str(scen), "--methods", "astar", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(out.open()))
    assert rows and all(r["status"] == "ok" for r in rows)
    for r in rows:
        assert float(r["length_px"]) == pytest.approx(float(r["optimal_px"]), abs=1e-4)


def test_bad_input_is_one_line_and_exit_2(tmp_path: Path) -> None:
    proc = _run("--maps", str(tmp_path), "--methods", "rrt", "--out", str(tmp_path / "x.csv"))
    assert proc.returncode == 2 and "unknown methods rrt" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
