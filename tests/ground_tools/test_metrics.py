"""navigation_metrics on tiny hand-built maps, every value computed by hand (see docs/metrics.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.maps.grid import OccupancyGrid
from ground_tools.metrics import BARN_KEYS, PAPER_KEYS, navigation_metrics, occupancy_mask

SQ2 = math.sqrt(2.0)


def _grid(h: int, w: int, *obstacles_rc: tuple[int, int]) -> np.ndarray:
    occ = np.zeros((h, w), dtype=np.uint8)
    for r, c in obstacles_rc:
        occ[r, c] = 1
    return occ


# 5 x 5, one obstacle at (row 2, col 4); the vertex at (row 2, col 1), i.e. X,Y = 1,2.
#   rays (paper, ending ON the stopping cell): E 3 (the obstacle), W 1, N 2, S 2 (edge cells),
#   NE 2*sqrt2, NW sqrt2, SW sqrt2, SE 2*sqrt2 (edge cells)
#   rays (BARN, free cells crossed, the vertex included): E 3, W 2, N 3, S 3, NE 3s2, NW 2s2, SW 2s2, SE 3s2
RAY_MAP = _grid(5, 5, (2, 4))
RAY_VERTEX = np.array([[1, 2]])


def test_paper_rays_end_on_the_obstacle_or_on_the_last_cell_inside_the_map() -> None:
    m = navigation_metrics(RAY_MAP, RAY_VERTEX, "paper")
    assert m["average_visibility"] == pytest.approx((3 + 1 + 2 + 2 + 6 * SQ2) / 8, abs=1e-12)
    # E+W = 4, N+S = 4, NE+SW = NW+SE = 3*sqrt2 = 4.24
    assert m["characteristic_dimension"] == pytest.approx(4.0, abs=1e-12)
    assert m["distance_to_closest_obstacle"] == pytest.approx(3.0, abs=1e-12)


def test_barn_rays_count_free_cells_from_the_cell_itself() -> None:
    m = navigation_metrics(RAY_MAP, RAY_VERTEX, "barn")
    assert m["average_visibility"] == pytest.approx((3 + 2 + 3 + 3 + 10 * SQ2) / 8, abs=1e-12)
    # beyond the cell: E 2 + W 1 = 3, N 2 + S 2 = 4, NE 2s2 + SW s2, NW s2 + SE 2s2
    assert m["characteristic_dimension"] == pytest.approx(3.0, abs=1e-12)
    assert m["distance_to_closest_obstacle"] == pytest.approx(3.0, abs=1e-12)


def test_distance_to_closest_obstacle_is_euclidean_and_averaged_over_vertices() -> None:
    occ = _grid(5, 5, (2, 4), (0, 0))
    # vertex (2, 1): obstacles at 3 and sqrt(5); vertex (4, 4) (X,Y = 4,4): 2 to (2, 4)
    for definition in ("paper", "barn"):
        m = navigation_metrics(occ, np.array([[1, 2], [4, 4]]), definition)
        assert m["distance_to_closest_obstacle"] == pytest.approx((math.sqrt(5) + 2) / 2, abs=1e-12)


def test_a_map_without_obstacles() -> None:
    free = _grid(7, 5)
    assert navigation_metrics(free, np.array([[2, 3]]), "paper")["distance_to_closest_obstacle"] == math.inf
    # BARN's search gives up with (rows - 1) / 2
    assert navigation_metrics(free, np.array([[2, 3]]), "barn")["distance_to_closest_obstacle"] == 3.0


def test_a_vertex_on_an_obstacle() -> None:
    occ = _grid(3, 3, (1, 1))
    p = navigation_metrics(occ, np.array([[1, 1]]), "paper")
    assert p["distance_to_closest_obstacle"] == p["average_visibility"] == p["characteristic_dimension"] == 0
    b = navigation_metrics(occ, np.array([[1, 1]]), "barn")
    assert (b["distance_to_closest_obstacle"], b["average_visibility"]) == (0, 0)
    assert (b["characteristic_dimension"], b["dispersion"]) == (-1, -1)  # BARN's marker for an obstacle cell


# Paper dispersion beams from (6, 6), range 6: j = 0 ends at (12, 6), j = 1 at (12, 8), j = 15 at (12, 4).
def test_paper_dispersion_does_not_wrap_and_divides_by_arc_length() -> None:
    occ = _grid(13, 13, (12, 6))
    # vertex X,Y = 6,6: only beam 0 hits -> one change (0 -> 1); the 15 -> 0 change is not counted.
    # vertex X,Y = 6,5 (row 5): its beams end on rows <= 11, no hit. Arc length 1.
    m = navigation_metrics(occ, np.array([[6, 6], [6, 5]]), "paper")
    assert m["dispersion"] == 1.0
    # the same changes over an arc of 3 cells
    m = navigation_metrics(occ, np.array([[6, 6], [6, 5], [6, 3]]), "paper")
    assert m["dispersion"] == pytest.approx(1 / 3, abs=1e-12)


def test_paper_dispersion_beam_only_at_the_end_of_the_circle() -> None:
    occ = _grid(13, 13, (12, 4))  # beam 15's endpoint only: one change (14 -> 15), no wrap to 0
    assert navigation_metrics(occ, np.array([[6, 6], [6, 5]]), "paper")["dispersion"] == 1.0


def test_paper_dispersion_endpoints_are_clamped_into_the_map() -> None:
    # 5 x 5, obstacle (4, 2). Vertex (2, 2): beam 0 ends at (8, 2), clamped to (4, 2) -> hit; beams 1
    # and 15 end at (4, 4) and (4, 0), free; no other beam reaches (4, 2): one change (0 -> 1).
    # Vertex (3, 2), i.e. X,Y = 2,3: the same, one change. Arc length 1.
    occ = _grid(5, 5, (4, 2))
    m = navigation_metrics(occ, np.array([[2, 2], [2, 3]]), "paper")
    assert m["dispersion"] == 2.0


def test_paper_dispersion_rounds_half_to_even() -> None:
    # With a range of 0.5 cells, beam 4 (east, sin = 1 exactly) ends at column round(c + 0.5).
    # c = 2: 2.5 -> 2 (half to even; half-up would give 3 and hit (2, 3)). Every other beam stays on
    # the vertex, so nothing changes.
    occ = _grid(5, 5, (2, 3))
    m = navigation_metrics(occ, np.array([[2, 2], [2, 1]]), "paper", dispersion_range_cells=0.5)
    assert m["dispersion"] == 0.0
    # c = 3: 3.5 -> 4 hits (2, 4): beams 3 -> 4 and 4 -> 5 change. Second vertex (1, 3): beam 4 at
    # (1, 4), beam 0 at row round(1.5) = 2 -> (2, 3) free. Arc 1.
    occ = _grid(5, 5, (2, 4))
    m = navigation_metrics(occ, np.array([[3, 2], [3, 1]]), "paper", dispersion_range_cells=0.5)
    assert m["dispersion"] == 2.0


def test_barn_dispersion_counts_the_wrap_around() -> None:
    occ = _grid(13, 13, (6, 9))  # east, 3 cells out: direction 0 sees a wall, no other does
    assert navigation_metrics(occ, np.array([[6, 6]]), "barn")["dispersion"] == 2.0
    occ = _grid(13, 13, (6, 10))  # 4 cells out: beyond the radius of 3
    assert navigation_metrics(occ, np.array([[6, 6]]), "barn")["dispersion"] == 0.0


def test_barn_dispersion_in_between_directions_reach_as_barns_program_does() -> None:
    # A step costs 2 only where a component is +2: (2, 1) takes 2 steps, (-2, 1) takes 3.
    occ = _grid(13, 13, (12, 9))  # (6, 6) + 3 * (2, 1): not reached
    assert navigation_metrics(occ, np.array([[6, 6]]), "barn")["dispersion"] == 0.0
    occ = _grid(13, 13, (0, 9))  # (6, 6) + 3 * (-2, 1): reached
    assert navigation_metrics(occ, np.array([[6, 6]]), "barn")["dispersion"] == 2.0


def test_barn_dispersion_leaving_the_map_is_no_wall() -> None:
    # Vertex (1, 0) on a 3 x 7 map, obstacle (1, 2) two cells east: direction 0 sees it; the walks that
    # leave the map see nothing, although the paper's clamped beams would.
    occ = _grid(3, 7, (1, 2))
    assert navigation_metrics(occ, np.array([[0, 1]]), "barn")["dispersion"] == 2.0


def test_tortuosity_goes_opposite_ways() -> None:
    occ = _grid(6, 6)
    path = np.array([[0, 0], [3, 0], [3, 4]])  # arc 3 + 4 = 7, chord 5
    assert navigation_metrics(occ, path, "paper")["tortuosity_chord_over_arc"] == pytest.approx(5 / 7)
    assert navigation_metrics(occ, path, "barn")["tortuosity_arc_over_chord"] == pytest.approx(7 / 5)
    straight = np.array([[0, 0], [2, 2], [5, 5]])
    assert navigation_metrics(occ, straight, "paper")["tortuosity_chord_over_arc"] == pytest.approx(1.0)
    assert navigation_metrics(occ, straight, "barn")["tortuosity_arc_over_chord"] == pytest.approx(1.0)


def test_degenerate_paths_give_nan_or_inf() -> None:
    occ = _grid(6, 6, (0, 5))
    one = navigation_metrics(occ, np.array([[2, 2]]), "paper")
    assert math.isnan(one["tortuosity_chord_over_arc"]) and math.isnan(one["dispersion"])
    assert math.isnan(navigation_metrics(occ, np.array([[2, 2]]), "barn")["tortuosity_arc_over_chord"])
    loop = np.array([[2, 2], [3, 2], [2, 2]])  # back to the start: chord 0, arc 2
    assert navigation_metrics(occ, loop, "paper")["tortuosity_chord_over_arc"] == 0.0
    assert navigation_metrics(occ, loop, "barn")["tortuosity_arc_over_chord"] == math.inf


def test_keys_name_the_direction_of_tortuosity() -> None:
    occ = _grid(4, 4)
    assert tuple(navigation_metrics(occ, np.array([[0, 0], [1, 1]]), "paper")) == PAPER_KEYS
    assert tuple(navigation_metrics(occ, np.array([[0, 0], [1, 1]]), "barn")) == BARN_KEYS


def test_occupancy_grid_input_counts_unknown_as_obstacle() -> None:
    occ = _grid(5, 5, (2, 4), (0, 0))
    grid = OccupancyGrid.from_obstacles(occ)
    assert np.array_equal(occupancy_mask(grid), occ != 0)
    path = np.array([[1, 2], [3, 3]])
    for definition in ("paper", "barn"):
        assert navigation_metrics(grid, path, definition) == navigation_metrics(occ, path, definition)
        assert navigation_metrics(occ.astype(bool), path.astype(float), definition) == navigation_metrics(
            occ, path, definition
        )


@pytest.mark.parametrize(
    ("grid", "path", "kwargs", "needle"),
    [
        (_grid(4, 4), np.array([1, 2]), {}, "shape (2,)"),
        (_grid(4, 4), np.zeros((0, 2)), {}, "shape (0, 2)"),
        (_grid(4, 4), np.array([[1, 2, 3]]), {}, "shape (1, 3)"),
        (_grid(4, 4), np.array([[1, 1], [4, 0]]), {}, "vertex 1 X,Y = 4,0 lies outside the 4x4 map"),
        (_grid(4, 4), np.array([[1, -1]]), {}, "X,Y = 1,-1"),
        (_grid(4, 4), np.array([[1.5, 1.0]]), {}, "X,Y = 1.5,1"),
        (_grid(4, 4), np.array([[np.nan, 1.0]]), {}, "nan"),
        (_grid(4, 4), np.array([[1, 1]]), {"definition": "BARN"}, "'BARN'"),
        (_grid(4, 4), np.array([[1, 1]]), {"dispersion_range_cells": 0.0}, "got 0.0"),
        (np.zeros((4, 4), dtype=float), np.array([[1, 1]]), {}, "float64"),
        (np.zeros(4, dtype=int), np.array([[1, 1]]), {}, "shape (4,)"),
        (np.zeros((0, 3), dtype=int), np.array([[1, 1]]), {}, "shape (0, 3)"),
    ],
)
def test_bad_input_is_a_value_error_naming_the_value(grid, path, kwargs, needle) -> None:
    with pytest.raises(ValueError, match=None) as info:
        navigation_metrics(grid, path, **kwargs)
    assert needle in str(info.value)
