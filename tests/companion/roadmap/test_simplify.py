"""Path → fewest waypoints: every leg free and as clear as the stretch it replaces; checked against an
independent supercover walk and a brute-force fewest-hop search."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from companion.maps.dungeon import generate_dungeon
from companion.maps.grid import OccupancyGrid
from companion.maps.regions import sample_queries
from companion.roadmap.planners import make_planner
from companion.roadmap.simplify import simplify_path
from tests.companion.roadmap.supercover import supercover


def _min_clear(clear: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    h, w = clear.shape
    cells = supercover((a[1], a[0]), (b[1], b[0]))
    return min(clear[r, c] if 0 <= r < h and 0 <= c < w else 0.0 for r, c in cells)


def _leg_ok(clear: np.ndarray, path: np.ndarray, i: int, j: int) -> bool:
    need = min(_min_clear(clear, path[k], path[k + 1]) for k in range(i, j))
    return _min_clear(clear, path[i], path[j]) >= need


def _fewest_hops(clear: np.ndarray, path: np.ndarray) -> int:
    n = len(path)
    best = [0] + [n + 1] * (n - 1)
    for j in range(1, n):
        best[j] = min(best[i] + 1 for i in range(j) if _leg_ok(clear, path, i, j))
    return best[-1]


def _cases(n_maps: int, seed: int):
    rng = np.random.default_rng(seed)
    planner = make_planner("zhang-suen")
    for _ in range(n_maps):
        obstacle, _ = generate_dungeon(rng)
        grid = OccupancyGrid.from_obstacles(obstacle)
        planner.prepare(grid)
        for s, g in sample_queries(grid.free, 3, rng):
            if s != g:
                yield grid, planner.plan(s, g).path_rc


def test_waypoints_are_a_subsequence_with_safe_legs() -> None:
    count = 0
    for grid, path in _cases(12, seed=11):
        clear = ndimage.distance_transform_edt(grid.free)
        wps = simplify_path(grid.free, path)
        assert (wps[0] == path[0]).all() and (wps[-1] == path[-1]).all()
        idx = [int(np.flatnonzero((path == w).all(axis=1))[0]) for w in wps]
        assert idx == sorted(idx) and len(set(idx)) == len(idx)
        for i, j in zip(idx[:-1], idx[1:], strict=True):
            assert _min_clear(clear, path[i], path[j]) > 0  # free
            assert _leg_ok(clear, path, i, j)
        count += 1
    assert count >= 20


def test_fewest_waypoints_on_short_paths() -> None:
    checked = 0
    for grid, path in _cases(6, seed=5):
        if len(path) > 40:
            continue
        clear = ndimage.distance_transform_edt(grid.free)
        assert len(simplify_path(grid.free, path)) - 1 == _fewest_hops(clear, path)
        checked += 1
    assert checked >= 5


def test_straight_corridor_keeps_ends_only() -> None:
    free = np.zeros((7, 20), dtype=bool)
    free[2:5, 1:19] = True
    path = np.array([[3, c] for c in range(2, 18)], dtype=float)
    assert simplify_path(free, path).tolist() == [[3, 2], [3, 17]]


def test_a_corner_is_kept_where_a_shortcut_would_cut_it() -> None:
    free = np.zeros((12, 12), dtype=bool)
    free[1:4, 1:11] = True  # an L: along the top, then down the right side
    free[1:11, 8:11] = True
    path = np.array([[2, c] for c in range(2, 10)] + [[r, 9] for r in range(3, 10)], dtype=float)
    wps = simplify_path(free, path)
    assert len(wps) == 3 and wps[1].tolist() == [2, 9]


@pytest.mark.parametrize("n", [0, 1, 2])
def test_tiny_paths_unchanged(n: int) -> None:
    free = np.ones((5, 5), dtype=bool)
    path = np.array([[1, 1], [2, 3]][:n], dtype=float).reshape(-1, 2)
    assert simplify_path(free, path).tolist() == path.tolist()
