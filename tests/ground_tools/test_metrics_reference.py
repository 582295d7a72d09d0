"""The two reference sets: the paper authors' own Table 5 values and BARN's own metric program."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from companion.maps.io import load_map
from ground_tools.metrics import BARN_KEYS, PAPER_KEYS, navigation_metrics
from tests.shared_data import SHARED_DATA

PAPER = SHARED_DATA / "paper_metrics"
BARN = SHARED_DATA / "barn"

pytestmark = pytest.mark.skipif(not SHARED_DATA.is_dir(), reason="shared reference data not present")


def _paper_cases() -> list[dict]:
    return json.loads((PAPER / "expected.json").read_text())


def test_paper_definition_matches_the_authors_values_on_all_48_paths() -> None:
    cases = _paper_cases()
    assert len(cases) == 48
    grids = {}
    worst = dict.fromkeys(PAPER_KEYS, 0.0)
    for case in cases:
        if case["map"] not in grids:
            grids[case["map"]] = load_map(PAPER / case["map"])
        path_xy = np.load(PAPER / case["path"])  # (col, row) vertices
        got = navigation_metrics(grids[case["map"]], path_xy, "paper")
        assert tuple(got) == PAPER_KEYS
        for key in PAPER_KEYS:
            err = abs(got[key] - case[key])
            worst[key] = max(worst[key], err)
            assert err <= 1e-12, f"{case['path']} {key}: got {got[key]!r}, expected {case[key]!r}"
    print("paper max abs error:", worst)


def test_barn_definition_matches_barns_program_on_all_300_worlds() -> None:
    cspace = np.load(BARN / "barn_cspace_300x30x30.npy")
    expected = np.load(BARN / "barn_metrics_300x5_recomputed.npy")
    assert cspace.shape == (300, 30, 30) and expected.shape == (300, 5)
    paths_rc = [np.load(BARN / "path_files" / f"path_{i}.npy") for i in range(300)]
    t0 = time.perf_counter()
    got = np.array(
        [list(navigation_metrics(cspace[i], paths_rc[i][:, ::-1], "barn").values()) for i in range(300)]
    )  # the files are (row, col); the API takes (col, row)
    elapsed_s = time.perf_counter() - t0
    err = np.abs(got - expected)
    bad = np.argwhere(err > 1e-9)
    assert bad.size == 0, f"{len(bad)} values off, first world {bad[0][0]} {BARN_KEYS[bad[0][1]]}"
    print(f"barn: 1500 values, max abs error per metric {err.max(axis=0)}, {elapsed_s:.3f} s")
    assert elapsed_s < 10.0


def test_barn_keys_follow_the_reference_order() -> None:
    cspace = np.load(BARN / "barn_cspace_300x30x30.npy")
    path = np.load(BARN / "path_files" / "path_0.npy")[:, ::-1]
    assert tuple(navigation_metrics(cspace[0], path, "barn")) == BARN_KEYS
