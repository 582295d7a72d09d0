"""The benchmark peer wrapper (benchmarks/peers.py): pyastar2d on our grids, its documented differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.peers import pyastar2d_path
from companion.errors import InputError, NoPathError
from companion.roadmap.grid_astar import grid_astar, octile_length

SQRT2 = math.sqrt(2.0)


def grid(*rows: str) -> np.ndarray:
    """'.' free, '#' blocked."""
    return np.array([[ch == "." for ch in row] for row in rows], dtype=bool)


def test_the_peer_cuts_corners_where_grid_astar_does_not() -> None:
    free = grid(".#", "#.")
    with pytest.raises(NoPathError):
        grid_astar(free, (0, 0), (1, 1))
    path, length = pyastar2d_path(free, (0, 0), (1, 1))
    assert path.tolist() == [[0, 0], [1, 1]] and length == pytest.approx(SQRT2)


def test_the_peer_refuses_cells_off_the_grid() -> None:
    with pytest.raises(InputError, match="outside"):
        pyastar2d_path(grid(".."), (0, 0), (0, 5))


def test_pyastar2d_wrapper_gives_a_valid_8_connected_path() -> None:
    free = np.random.default_rng(5).random((40, 40)) < 0.75
    free[0, :] = free[:, 39] = True  # a free border row and column keep start and goal connected
    ours_path, ours = grid_astar(free, (0, 0), (39, 39))
    path, length = pyastar2d_path(free, (0, 0), (39, 39))
    assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (39, 39)
    assert free[path[:, 0], path[:, 1]].all()
    assert (np.abs(np.diff(path, axis=0)).max(axis=1) == 1).all()
    assert length == pytest.approx(octile_length(path))
    # pyastar2d minimises steps (diagonal cost 1): never more steps than our path
    assert len(path) <= len(ours_path) and ours > 0
    with pytest.raises(NoPathError, match="start"):
        pyastar2d_path(grid("#."), (0, 0), (0, 1))
    with pytest.raises(NoPathError, match="no path"):
        pyastar2d_path(grid(".#."), (0, 0), (0, 2))
