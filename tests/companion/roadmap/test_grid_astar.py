"""Grid A* baseline: hand-computed answers, path invariants, MovingAI optimal lengths."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from companion.errors import InputError, NoPathError
from companion.maps import load_movingai_map, load_scenarios
from companion.roadmap.grid_astar import grid_astar, octile_length
from tests.shared_data import SHARED_DATA

SQRT2 = math.sqrt(2.0)
MOVINGAI = SHARED_DATA / "movingai"


def grid(*rows: str) -> np.ndarray:
    """'.' free, '#' blocked."""
    return np.array([[ch == "." for ch in row] for row in rows], dtype=bool)


def assert_valid_path(
    free: np.ndarray, path: np.ndarray, start: tuple[int, int], goal: tuple[int, int]
) -> None:
    assert path.ndim == 2 and path.shape[1] == 2 and np.issubdtype(path.dtype, np.integer)
    assert tuple(path[0]) == start and tuple(path[-1]) == goal
    assert free[path[:, 0], path[:, 1]].all(), "path enters a blocked cell"
    steps = np.diff(path, axis=0)
    assert (np.abs(steps).max(axis=1) == 1).all(), "consecutive cells must be distinct 8-neighbours"
    for (r, c), (dr, dc) in zip(path[:-1], steps, strict=True):
        if dr != 0 and dc != 0:
            assert free[r + dr, c] and free[r, c + dc], f"corner cut at {(r, c)} → {(r + dr, c + dc)}"


@pytest.mark.parametrize(
    ("free", "start", "goal", "length"),
    [
        (grid(".....", ".....", ".....", ".....", "....."), (0, 0), (4, 4), 4 * SQRT2),
        (grid(".....", ".....", "....."), (0, 0), (2, 4), 2 * SQRT2 + 2),
        (grid(".....", ".....", "....."), (1, 4), (1, 0), 4.0),
        # centre blocked: the diagonals next to it would cut its corner, so the way round costs 4
        (grid("...", ".#.", "..."), (0, 0), (2, 2), 4.0),
        # a wall with a gap at the bottom: down 3, right 2 (no diagonal past the wall's end), then from (3, 2)
        # to (0, 3) the octile 3 + (sqrt2 - 1) on open ground: 7 + sqrt2
        (grid(".#..", ".#..", ".#..", "...."), (0, 0), (0, 3), 7 + SQRT2),
        (grid("..", ".."), (1, 1), (1, 1), 0.0),
    ],
)
def test_hand_computed_lengths(
    free: np.ndarray, start: tuple[int, int], goal: tuple[int, int], length: float
) -> None:
    path, got = grid_astar(free, start, goal)
    assert got == pytest.approx(length, abs=1e-12)
    assert octile_length(path) == pytest.approx(got, abs=1e-12)
    assert_valid_path(free, path, start, goal)


def test_wall_gap_path_by_hand() -> None:
    path, length = grid_astar(grid(".#..", ".#..", ".#..", "...."), (0, 0), (0, 3))
    # (2,0)→(3,1) would need (2,1), which is wall, so the path steps down to (3,0), then along to (3,2)
    assert path[:6].tolist() == [[0, 0], [1, 0], [2, 0], [3, 0], [3, 1], [3, 2]]
    assert length == pytest.approx(7 + SQRT2)


def test_start_equals_goal() -> None:
    path, length = grid_astar(grid("."), (0, 0), (0, 0))
    assert path.tolist() == [[0, 0]] and length == 0.0


def test_no_corner_cutting_between_two_diagonal_cells() -> None:
    free = grid(".#", "#.")
    with pytest.raises(NoPathError, match="no path") as info:
        grid_astar(free, (0, 0), (1, 1))
    assert "different free regions" in info.value.reason


@pytest.mark.parametrize(
    ("start", "goal", "reason"),
    [((0, 1), (0, 0), "start"), ((0, 0), (0, 1), "goal"), ((0, 0), (0, 2), "no path")],
)
def test_no_path_reasons(start: tuple[int, int], goal: tuple[int, int], reason: str) -> None:
    free = grid(".#.", ".#.")
    with pytest.raises(NoPathError, match=reason) as info:
        grid_astar(free, start, goal)
    assert reason in info.value.reason


def test_bad_input() -> None:
    with pytest.raises(InputError, match="outside"):
        grid_astar(grid("..", ".."), (0, 0), (2, 0))
    with pytest.raises(InputError, match="outside"):
        grid_astar(grid("..", ".."), (-1, 0), (1, 1))
    with pytest.raises(InputError, match="bool"):
        grid_astar(np.ones((2, 2), np.uint8), (0, 0), (1, 1))
    with pytest.raises(InputError, match="2-D"):
        grid_astar(np.ones(4, bool), (0, 0), (1, 1))


def _reference_lengths(free: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Dijkstra (scipy) on the explicit 8-neighbour graph without corner cutting; distances (H, W)."""
    rows, cols = free.shape
    idx = np.arange(rows * cols).reshape(rows, cols)
    src: list[np.ndarray] = []
    dst: list[np.ndarray] = []
    cost: list[np.ndarray] = []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        a = free[r0:r1, c0:c1] & free[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        if dr and dc:
            a &= free[r0 + dr : r1 + dr, c0:c1] & free[r0:r1, c0 + dc : c1 + dc]
        src.append(idx[r0:r1, c0:c1][a])
        dst.append(idx[r0 + dr : r1 + dr, c0 + dc : c1 + dc][a])
        cost.append(np.full(int(a.sum()), SQRT2 if dr and dc else 1.0))
    s, d, w = np.concatenate(src), np.concatenate(dst), np.concatenate(cost)
    graph = coo_matrix((w, (s, d)), shape=(rows * cols, rows * cols)).tocsr()
    return dijkstra(graph, directed=False, indices=start[0] * cols + start[1]).reshape(rows, cols)


@pytest.mark.parametrize("seed", range(6))
def test_random_grids_match_dijkstra_and_keep_invariants(seed: int) -> None:
    rng = np.random.default_rng(seed)
    free = rng.random((24, 31)) < 0.7
    cells = np.argwhere(free)
    start = (int(cells[0][0]), int(cells[0][1]))
    ref = _reference_lengths(free, start)
    for goal in cells[rng.choice(len(cells), size=15, replace=False)]:
        g = (int(goal[0]), int(goal[1]))
        if not np.isfinite(ref[g]):
            with pytest.raises(NoPathError):
                grid_astar(free, start, g)
            continue
        path, length = grid_astar(free, start, g)
        assert length == pytest.approx(ref[g], abs=1e-9)
        assert_valid_path(free, path, start, g)


def test_every_movingai_scenario_matches_its_optimal_length() -> None:
    scen_files = sorted(MOVINGAI.glob("*.scen"))
    assert scen_files, f"MovingAI reference data is missing from {MOVINGAI}"
    n, worst = 0, 0.0
    for scen_file in scen_files:
        scenarios = load_scenarios(scen_file)
        free = load_movingai_map(MOVINGAI / scenarios[0].map_name).free
        for s in scenarios:
            assert free.shape == (s.height, s.width)
            path, length = grid_astar(free, s.start_rc, s.goal_rc)
            worst = max(worst, abs(length - s.optimal_length))
            assert length == pytest.approx(s.optimal_length, abs=1e-4), s
            n += 1
    assert n == 1461 and worst < 1e-4


def test_movingai_paths_are_valid() -> None:
    scen_file = MOVINGAI / "random-64-64-20-random-1.scen"
    assert scen_file.exists(), f"MovingAI reference data is missing: {scen_file}"
    scenarios = load_scenarios(scen_file)
    free = load_movingai_map(MOVINGAI / scenarios[0].map_name).free
    for s in scenarios[::25]:
        path, _ = grid_astar(free, s.start_rc, s.goal_rc)
        assert_valid_path(free, path, s.start_rc, s.goal_rc)
