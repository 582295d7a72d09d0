"""MovingAI ``.map`` and ``.scen`` files."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from companion.errors import MapFormatError
from companion.maps import MovingAIScenario, load_movingai_map, load_scenarios
from tests.shared_data import SHARED_DATA

MAPS = sorted((SHARED_DATA / "movingai").glob("*.map"))
SCENS = sorted((SHARED_DATA / "movingai").glob("*.scen"))


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.parametrize("map_path", MAPS, ids=[p.stem for p in MAPS])
def test_every_reference_map_loads(map_path: Path) -> None:
    lines = map_path.read_text().splitlines()
    height, width = int(lines[1].split()[1]), int(lines[2].split()[1])
    grid = load_movingai_map(map_path)
    assert grid.shape == (height, width)
    body = np.array([list(row) for row in lines[4 : 4 + height]])
    np.testing.assert_array_equal(grid.free, np.isin(body, list(".GS")))


def test_terrain_characters_and_orientation(tmp_path: Path) -> None:
    path = _write(tmp_path / "t.map", "type octile\nheight 2\nwidth 4\nmap\n.GS@\nOTW.\n")
    grid = load_movingai_map(path, resolution_m=1.0, origin_m=(5.0, 6.0))
    assert grid.free.tolist() == [[True, True, True, False], [False, False, False, True]]
    assert grid.resolution_m == 1.0 and grid.origin_m == (5.0, 6.0)


def test_crlf_line_endings_are_accepted(tmp_path: Path) -> None:
    path = tmp_path / "crlf.map"
    path.write_bytes(b"type octile\r\nheight 1\r\nwidth 2\r\nmap\r\n.@\r\n")
    assert load_movingai_map(path).free.tolist() == [[True, False]]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("type grid\nheight 1\nwidth 1\nmap\n.\n", "line 1: expected 'type octile'"),
        ("type octile\nwidth 1\nheight 1\nmap\n.\n", "line 2: expected 'height"),
        ("type octile\nheight 1\nwidth x\nmap\n.\n", "line 3: expected 'width"),
        ("type octile\nheight 1\nwidth 1\nmaps\n.\n", "line 4: expected 'map'"),
        ("type octile\nheight 2\nwidth 1\nmap\n.\n", "height 2 but 1 map rows"),
        ("type octile\nheight 1\nwidth 2\nmap\n.\n", "line 5: map row has 1 characters"),
        ("type octile\nheight 1\nwidth 2\nmap\n.x\n", "unknown terrain character"),
        ("\n\n", "only blank lines"),
    ],
)
def test_malformed_maps(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(MapFormatError, match=message) as info:
        load_movingai_map(_write(tmp_path / "bad.map", text))
    assert "bad.map" in str(info.value)


def test_missing_and_binary_files(tmp_path: Path) -> None:
    with pytest.raises(MapFormatError, match="does not exist"):
        load_movingai_map(tmp_path / "none.map")
    (tmp_path / "b.map").write_bytes(b"\xff\xfe")
    with pytest.raises(MapFormatError, match="not an ASCII"):
        load_movingai_map(tmp_path / "b.map")


def test_reference_scenarios_parse(data_dir: Path) -> None:
    scens = load_scenarios(data_dir / "movingai/random-32-32-10-random-1.scen")
    assert len(scens) == 461
    assert scens[0] == MovingAIScenario(3, "random-32-32-10.map", 32, 32, 11, 6, 7, 18, 13.65685425)
    assert scens[0].start_rc == (6, 11) and scens[0].goal_rc == (18, 7)
    with pytest.raises(dataclasses.FrozenInstanceError):
        scens[0].bucket = 4  # type: ignore[misc]
    assert len(load_scenarios(data_dir / "movingai/random-64-64-20-random-1.scen")) == 1000


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("version 2\n", "expected 'version 1'"),
        ("version 1\n", "no scenarios"),
        ("version 1\n0\tm.map\t8\t8\t1\t1\t2\n", "9 tab-separated fields"),
        ("version 1\n0\tm.map\t8\t8\t1\tx\t2\t2\t1.0\n", "bad number"),
        ("version 1\n0\tm.map\t8\t8\t1\t9\t2\t2\t1.0\n", "start 1,9 lies outside"),
        ("version 1\n0\tm.map\t8\t8\t1\t1\t2\t2\tnan\n", "optimal length"),
    ],
)
def test_malformed_scenarios(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(MapFormatError, match=message) as info:
        load_scenarios(_write(tmp_path / "bad.scen", text))
    assert "bad.scen" in str(info.value)
