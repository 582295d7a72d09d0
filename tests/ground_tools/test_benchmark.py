"""``python -m ground_tools benchmark``, planning only: real map files and planners; CSV rows checked against
independent recomputations, summary statistics against numpy, the query file and bad input."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.maps.dungeon import generate_dungeons
from companion.maps.io import load_map
from companion.maps.regions import PATH_CONNECTIVITY, free_regions
from companion.roadmap.planners import PlannerOptions, make_planner
from ground_tools.benchmark import BenchmarkConfig, densify_cells, run_benchmark
from ground_tools.cli import main
from ground_tools.metrics import BARN_KEYS, PAPER_KEYS, navigation_metrics
from tests.shared_data import REPO, SHARED_DATA

PAPER_MAPS = SHARED_DATA / "paper_metrics" / "maps"


def _read(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _num(text: str) -> float:
    return float(text) if text != "" else math.nan


def _round_half_away(x: Fraction) -> int:
    return int(math.floor(abs(x) + Fraction(1, 2))) * (1 if x >= 0 else -1)


def _densify_reference(xy: np.ndarray) -> list[tuple[int, int]]:
    """The documented densification, written again with exact fractions, one cell at a time."""
    cells = [(int(xy[0, 0]), int(xy[0, 1]))]
    for (x0, y0), (x1, y1) in zip(xy[:-1].tolist(), xy[1:].tolist(), strict=True):
        n = max(abs(x1 - x0), abs(y1 - y0))
        for k in range(1, n + 1):
            t = Fraction(k, n)
            cells.append((x0 + _round_half_away((x1 - x0) * t), y0 + _round_half_away((y1 - y0) * t)))
    return cells


@pytest.fixture(scope="module")
def dungeon_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Six generated dungeon maps as PNG files (255 = obstacle), one .npy among them."""
    d = tmp_path_factory.mktemp("maps")
    maps, _ = generate_dungeons(6, seed=77)
    for i, m in enumerate(maps[:5]):
        cv2.imwrite(str(d / f"m{i}.png"), m * 255)
    np.save(d / "m5.npy", maps[5])
    return d


@pytest.fixture(scope="module")
def planned(dungeon_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bench")
    cfg = BenchmarkConfig(maps_dir=dungeon_dir, out=out, queries_per_map=3, seed=11, coverage_maps=1,
                          coverage_radii_m=(1.0,), progress=False)  # fmt: skip
    run_benchmark(cfg)
    return out


def test_densify_by_hand() -> None:
    got = densify_cells(np.array([[0, 0], [3, 1], [3, 1], [1, -1]]))
    # (0,0)->(3,1): y = k/3 rounds to 0, 1 (2/3), 1; (3,1)->(1,-1): a pure diagonal.
    assert got.tolist() == [[0, 0], [1, 0], [2, 1], [3, 1], [2, 0], [1, -1]]
    assert densify_cells(np.array([[4, 2]])).tolist() == [[4, 2]]
    # A tie (2 * 1/2 = 1/2 ... ) rounds away from zero, in both directions alike.
    assert densify_cells(np.array([[0, 0], [2, 1]])).tolist() == [[0, 0], [1, 1], [2, 1]]
    assert densify_cells(np.array([[0, 0], [-2, -1]])).tolist() == [[0, 0], [-1, -1], [-2, -1]]


def test_densify_matches_the_exact_reference_and_is_8_connected() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        xy = rng.integers(-20, 20, size=(int(rng.integers(1, 7)), 2))
        got = densify_cells(xy)
        assert [tuple(c) for c in got.tolist()] == _densify_reference(xy)
        steps = np.abs(np.diff(got, axis=0)).max(axis=1) if len(got) > 1 else np.zeros(0)
        assert np.all(steps <= 1)  # 8-neighbours (0 only where the input repeats a vertex: dropped)
        assert np.all(steps == 1)


def test_rows_match_independent_recomputation(planned: Path, dungeon_dir: Path) -> None:
    rows = _read(planned / "queries.csv")
    assert len(rows) == 6 * 3 * 4
    assert {r["method"] for r in rows} == {"skelunet", "zhang-suen", "astar", "maprm"}
    checked = 0
    for r in rows[::7]:  # a spread of maps, queries and methods
        if r["success"] != "1":
            continue
        grid = load_map(dungeon_dir / r["map"])
        planner = make_planner(r["method"], PlannerOptions(seed=11))
        planner.prepare(grid)
        res = planner.plan((int(r["start_y"]), int(r["start_x"])), (int(r["goal_y"]), int(r["goal_x"])))
        xy = np.rint(res.path_rc[:, ::-1]).astype(int)
        assert int(r["n_vertices"]) == len(xy)
        assert _num(r["length_m"]) == pytest.approx(res.length_px * grid.resolution_m, rel=1e-12)
        paper = navigation_metrics(grid, xy, "paper")
        barn = navigation_metrics(grid, np.array(_densify_reference(xy)), "barn")
        for k in PAPER_KEYS:
            assert _num(r[f"paper_{k}"]) == pytest.approx(paper[k], rel=1e-12, nan_ok=True), k
        for k in BARN_KEYS:
            assert _num(r[f"barn_{k}"]) == pytest.approx(barn[k], rel=1e-12, nan_ok=True), k
        assert float(r["build_ms"]) > 0 and float(r["query_ms"]) > 0
        checked += 1
    assert checked >= 8
    # A* paths are 8-connected cell chains already: densifying leaves them as they are.
    astar = [r for r in rows if r["method"] == "astar" and r["success"] == "1"]
    assert astar and all(r["n_vertices"] == r["n_cells"] for r in astar)


def test_summary_statistics_match_numpy_on_the_csv(planned: Path) -> None:
    rows = _read(planned / "queries.csv")
    summary = {(s["method"], s["group"], s["metric"]): s for s in _read(planned / "summary.csv")}
    for m in ("skelunet", "zhang-suen", "astar", "maprm"):
        mine = [r for r in rows if r["method"] == m]
        ok = [r for r in mine if r["success"] == "1"]
        for group, key in [("paper", k) for k in PAPER_KEYS] + [("barn", k) for k in BARN_KEYS]:
            a = np.array([_num(r[f"{group}_{key}"]) for r in ok])
            a = a[np.isfinite(a)]
            s = summary[(m, group, key)]
            assert int(s["n"]) == a.size
            for stat, want in (
                ("min", a.min()),
                ("max", a.max()),
                ("mean", a.mean()),
                ("std", a.std(ddof=1)),
            ):
                assert float(s[stat]) == pytest.approx(want, rel=1e-12, abs=1e-15), (m, key, stat)
        rate = np.mean([r["success"] == "1" for r in mine])
        assert float(summary[(m, "planning", "success")]["mean"]) == pytest.approx(rate)
        build = {r["map"]: float(r["build_ms"]) for r in mine}  # one build per map
        assert int(summary[(m, "planning", "build_ms")]["n"]) == len(build) == 6
        assert float(summary[(m, "planning", "build_ms")]["mean"]) == pytest.approx(
            np.mean(list(build.values()))
        )
    md = (planned / "summary.md").read_text()
    assert "| distance_to_closest_obstacle |" in md and "8.32" in md  # the paper's column beside ours
    assert (planned / "boxplots.png").stat().st_size > 10_000
    assert (planned / "roadmaps.png").stat().st_size > 10_000
    cov = _read(planned / "coverage.csv")
    assert {c["roadmap"] for c in cov} == {"skelunet-oss", "maprm-100", "maprm-200", "maprm-500"}
    assert all(0.0 < float(c["coverage"]) <= 1.0 for c in cov)


def _two_region_map(tmp: Path) -> tuple[Path, np.ndarray]:
    """A hand-made 20x30 map: two rooms split by a wall, and a third room closed off."""
    obstacle = np.ones((20, 30), dtype=np.uint8)
    obstacle[2:9, 2:28] = 0  # room A
    obstacle[11:18, 2:12] = 0  # room B (below the wall at rows 9-10)
    obstacle[11:18, 16:28] = 0  # room C
    obstacle[9:11, 20:23] = 0  # a door A <-> C
    path = tmp / "rooms.png"
    cv2.imwrite(str(path), obstacle * 255)
    return path, obstacle


def test_queries_file_and_astar_solves_exactly_the_reachable(tmp_path: Path) -> None:
    maps = tmp_path / "maps"
    maps.mkdir()
    _two_region_map(maps)
    for name in ("m0.png", "m1.png"):  # and two paper maps, so a query file can name several maps
        (maps / name).write_bytes((PAPER_MAPS / f"dungeon_0000{name[1]}.png").read_bytes())
    qf = tmp_path / "q.csv"
    qf.write_text(
        "# start and goal as X,Y = column,row\n"
        "goal_y,map,start_x,start_y,goal_x,comment\n"  # any column order, extra columns ignored
        "5,rooms.png,3,3,26,A->A\n"
        "14,rooms.png,3,3,25,A->C through the door\n"
        "14,rooms.png,3,3,5,A->B: unreachable\n"
        "14,rooms.png,25,15,4,C->B: unreachable\n"
    )
    grid0 = load_map(maps / "m0.png")
    labels, count = free_regions(grid0.free, connectivity=PATH_CONNECTIVITY)
    free = np.argwhere(grid0.free)
    a, b = free[0], free[-1]
    with open(qf, "a") as fh:
        fh.write(f"{b[0]},m0.png,{a[1]},{a[0]},{b[1]},paper map\n")
    out = tmp_path / "out"
    rc = main(["benchmark", "--maps", str(maps), "--queries", str(qf), "--out", str(out), "--methods",
               "astar,zhang-suen", "--coverage-maps", "0", "--no-progress"])  # fmt: skip
    assert rc == 0
    rows = _read(out / "queries.csv")
    astar = [r for r in rows if r["method"] == "astar"]
    # rows come map by map (file-name order), each map's queries in file order
    assert [(r["map"], r["query"]) for r in astar] == [("m0.png", "0")] + [
        ("rooms.png", str(k)) for k in range(4)
    ]
    same = str(int(labels[tuple(a)] == labels[tuple(b)]))
    assert [r["reachable"] for r in astar] == [same, "1", "1", "0", "0"]
    assert [r["success"] for r in astar] == [r["reachable"] for r in astar]
    assert astar[1]["start_x"] == "3" and astar[1]["goal_x"] == "26" and astar[1]["goal_y"] == "5"
    summary = {(s["method"], s["group"], s["metric"]): s for s in _read(out / "summary.csv")}
    share = np.mean([r["reachable"] == "1" for r in astar])
    assert float(summary[("astar", "planning", "success")]["mean"]) == pytest.approx(share)
    zs = [r for r in rows if r["method"] == "zhang-suen"]
    assert all(r["success"] == "0" and r["reason"] for r in zs if r["reachable"] == "0")


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("map,start_x,start_y,goal_x\nrooms.png,3,3,26\n", "missing goal_y"),
        ("map,start_x,start_y,goal_x,goal_y\nnope.png,3,3,26,5\n", "not in the maps folder"),
        ("map,start_x,start_y,goal_x,goal_y\nrooms.png,3,3.5,26,5\n", "start_y must be a whole number"),
        ("map,start_x,start_y,goal_x,goal_y\nrooms.png,3,3,26,x\n", "goal_y must be a whole number"),
        ("map,start_x,start_y,goal_x,goal_y\nrooms.png,3,3,40,5\n", "outside the 30x20 map"),
        ("map,start_x,start_y,goal_x,goal_y\nrooms.png,0,0,26,5\n", "not a free cell"),
        ("map,start_x,start_y,goal_x,goal_y\nrooms.png,3,3\n", "expected 5 columns"),
        ("map,start_x,start_y,goal_x,goal_y\n", "holds no queries"),
    ],
)
def test_bad_query_files_are_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, needle: str
) -> None:
    maps = tmp_path / "maps"
    maps.mkdir()
    _two_region_map(maps)
    qf = tmp_path / "q.csv"
    qf.write_text(text)
    rc = main(["benchmark", "--maps", str(maps), "--queries", str(qf), "--out", str(tmp_path / "o"),
               "--no-progress"])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and needle in err, err
    assert f"{qf}:2" in err or "no queries" in err or "header" in err


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--methods", "astar,rrt"], "unknown or repeated rrt"),
        (["--methods", "astar,astar"], "unknown or repeated"),
        (["--count", "0"], "--count must be at least 1"),
        (["--workers", "0"], "--workers must be at least 1"),
        (["--speedup", "-5"], "--speedup must be in"),
        (["--maps", "/nonexistent/dir"], "is not a folder"),
        (["--queries", "/nonexistent.csv"], "is not a file"),
        (["--coverage-radii-m", "1,x"], "comma-separated metres"),
        (["--queries-per-map", "abc"], "invalid int value"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], needle: str
) -> None:
    try:
        rc = main(["benchmark", "--out", str(tmp_path / "o"), "--no-progress", *args])
    except SystemExit as exc:  # argparse's own errors leave through the parser's exit(2)
        rc = exc.code
    err = capsys.readouterr().err.strip()
    assert rc == 2 and needle in err, err
    assert len(err.splitlines()) == 1, err


def test_a_folder_without_maps_and_the_subprocess_form(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    p = subprocess.run(
        [sys.executable, "-m", "ground_tools", "benchmark", "--maps", str(tmp_path / "empty"), "--out",
         str(tmp_path / "o")],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [
        f"error: no map files (.png .bmp .yaml .yml .map .npy) in {tmp_path / 'empty'}"
    ]


def test_generated_maps_are_written_and_repeatable(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        cfg = BenchmarkConfig(out=out, count=4, methods=("astar",), coverage_maps=0, progress=False)
        run_benchmark(cfg)
    assert sorted(p.name for p in (a / "maps").glob("*.png")) == [f"dungeon_{i:05d}.png" for i in range(4)]
    assert (a / "queries.csv").read_text() != ""
    ra, rb = _read(a / "queries.csv"), _read(b / "queries.csv")
    keys = ("map", "start_x", "start_y", "goal_x", "goal_y", "length_m", "paper_dispersion")
    assert [[r[k] for k in keys] for r in ra] == [[r[k] for k in keys] for r in rb]
    # Rerunning on the written maps gives the same queries and paths.
    c = tmp_path / "c"
    run_benchmark(BenchmarkConfig(out=c, maps_dir=a / "maps", methods=("astar",), coverage_maps=0,
                                  progress=False))  # fmt: skip
    assert [[r[k] for k in keys] for r in _read(c / "queries.csv")] == [[r[k] for k in keys] for r in ra]


def test_shared_paper_maps_with_two_workers(tmp_path: Path) -> None:
    out = tmp_path / "o"
    cfg = BenchmarkConfig(maps_dir=PAPER_MAPS, out=out, workers=2, coverage_maps=0, progress=False)
    result = run_benchmark(cfg)
    rows = _read(out / "queries.csv")
    assert result["maps"] == 24 and len(rows) == 24 * 4
    one = BenchmarkConfig(maps_dir=PAPER_MAPS, out=tmp_path / "p", workers=1, coverage_maps=0, progress=False)
    run_benchmark(one)
    keys = [k for k in rows[0] if not k.endswith("_ms")]
    assert [[r[k] for k in keys] for r in rows] == [
        [r[k] for k in keys] for r in _read(tmp_path / "p" / "queries.csv")
    ]
