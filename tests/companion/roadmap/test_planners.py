import numpy as np
import pytest

from companion.errors import InputError, NoPathError
from companion.maps.dungeon import generate_dungeons
from companion.maps.grid import OccupancyGrid
from companion.roadmap.graph import free_regions
from companion.roadmap.planners import METHODS, PlannerOptions, make_planner
from tests.companion.roadmap.supercover import supercover, walk_collides


@pytest.mark.parametrize("method", [m for m in METHODS])
def test_every_planner_keeps_the_invariants(method):
    maps, _ = generate_dungeons(5, seed=31)
    rng = np.random.default_rng(4)
    astar = make_planner("astar")
    for m in maps:
        grid = OccupancyGrid.from_obstacles(m)
        labels, _ = free_regions(grid.free)
        planner = make_planner(method, PlannerOptions(maprm_samples=300))
        planner.prepare(grid)
        astar.prepare(grid)
        cells = np.argwhere(grid.free)
        for _ in range(10):
            s, g = (tuple(int(v) for v in cells[i]) for i in rng.integers(0, len(cells), 2))
            if labels[s] != labels[g]:
                with pytest.raises(NoPathError):
                    planner.plan(s, g)
                continue
            res = planner.plan(s, g)
            p = res.path_rc
            assert tuple(p[0]) == s and tuple(p[-1]) == g
            for a, b in zip(p[:-1], p[1:], strict=True):
                assert not walk_collides(grid.occupied, (a[1], a[0]), (b[1], b[0]))
            # Grid A* is optimal on the 8-connected grid; any-angle roadmap paths can beat it by up to
            # the octile/Euclidean ratio (1.0824), never more.
            assert res.length_px >= astar.plan(s, g).length_px / 1.0824 - 1e-6


def test_maprm_is_deterministic_from_the_seed():
    grid = OccupancyGrid.from_obstacles(generate_dungeons(1, seed=3)[0][0])
    a = make_planner("maprm", PlannerOptions(seed=5))
    b = make_planner("maprm", PlannerOptions(seed=5))
    a.prepare(grid)
    b.prepare(grid)
    np.testing.assert_array_equal(a.roadmap.vertices_rc, b.roadmap.vertices_rc)


@pytest.mark.parametrize("clearance_px", [0.0, 2.0, 4.0])
def test_smoothing_shortens_and_keeps_clearance(clearance_px):
    from companion.roadmap.smoothing import clearance_px as edt

    rng = np.random.default_rng(6)
    shortened = 0
    for m in generate_dungeons(4, seed=12)[0]:
        grid = OccupancyGrid.from_obstacles(m)
        dist = edt(grid.free)
        planner = make_planner("zhang-suen", PlannerOptions(smooth_clearance_px=clearance_px))
        planner.prepare(grid)
        labels, _ = free_regions(grid.free)
        cells = np.argwhere(labels == np.argmax(np.bincount(labels.ravel())[1:]) + 1)
        for _ in range(5):
            s, g = (tuple(int(v) for v in cells[i]) for i in rng.integers(0, len(cells), 2))
            res = planner.plan(s, g)
            sm = res.smoothed_rc
            assert tuple(sm[0]) == s and tuple(sm[-1]) == g
            assert res.smoothed_length_px <= res.length_px + 1e-9
            shortened += res.smoothed_length_px < res.length_px - 1e-6
            original = {(tuple(a), tuple(b)) for a, b in zip(res.path_rc[:-1], res.path_rc[1:], strict=True)}
            for a, b in zip(sm[:-1], sm[1:], strict=True):
                assert not walk_collides(grid.occupied, (a[1], a[0]), (b[1], b[0]))
                if (tuple(a), tuple(b)) in original:
                    continue  # kept from the original path
                touched = supercover((a[1], a[0]), (b[1], b[0]))
                assert min(dist[r, c] for r, c in touched) >= clearance_px
    assert shortened > 0


def test_bad_options():
    with pytest.raises(InputError, match="k must be"):
        PlannerOptions(k=0)
    with pytest.raises(InputError, match="unknown method"):
        make_planner("rrt")
