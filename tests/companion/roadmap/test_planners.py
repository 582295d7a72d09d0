import numpy as np
import pytest

from companion.errors import InputError, NoPathError
from companion.maps.dungeon import generate_dungeons
from companion.maps.grid import OccupancyGrid
from companion.maps.regions import PATH_CONNECTIVITY, free_regions, sample_queries
from companion.roadmap.graph import Roadmap
from companion.roadmap.planners import METHODS, Planner, PlannerOptions, PlanResult, make_planner
from tests.companion.roadmap.supercover import supercover, walk_collides


@pytest.mark.parametrize("method", METHODS)
def test_every_planner_follows_the_protocol(method, tmp_path):
    """The one protocol test: attributes, prepare (with and without a roadmap file), replanning."""
    maps, _ = generate_dungeons(2, seed=8)
    grid, other = (OccupancyGrid.from_obstacles(m) for m in maps)
    planner = make_planner(method, PlannerOptions(maprm_samples=200))
    assert isinstance(planner, Planner)
    assert planner.name == method and planner.method_id == method and planner.roadmap is None
    with pytest.raises(RuntimeError, match="prepare"):
        planner.plan((0, 0), (1, 1))
    timings = planner.prepare(grid)
    assert all(isinstance(k, str) and v >= 0.0 for k, v in timings.items())
    has_roadmap = method != "astar"
    assert isinstance(planner.roadmap, Roadmap) == has_roadmap
    # One prepared planner answers many queries (the daemon replans on it).
    for s, g in sample_queries(grid.free, 5, np.random.default_rng(2)):
        res = planner.plan(s, g)
        assert isinstance(res, PlanResult) and res.method == method
        assert tuple(res.path_rc[0]) == s and tuple(res.path_rc[-1]) == g
    planner.prepare(other)  # prepared again: it now plans on the other map
    if not has_roadmap:
        assert planner.grid is other
        return
    assert planner.roadmap.grid is other
    rm_file = tmp_path / f"{method}.npz"
    built = make_planner(method, PlannerOptions(maprm_samples=200))
    assert "graph" in built.prepare(grid, roadmap_file=rm_file) and rm_file.is_file()
    loaded = make_planner(method, PlannerOptions(maprm_samples=200))
    assert set(loaded.prepare(grid, roadmap_file=rm_file)) == {"roadmap_load"}
    np.testing.assert_array_equal(loaded.roadmap.vertices_rc, built.roadmap.vertices_rc)
    np.testing.assert_array_equal(loaded.roadmap.edges, built.roadmap.edges)
    with pytest.raises(InputError, match="another map"):
        make_planner(method).prepare(other, roadmap_file=rm_file)
    foreign = "maprm" if method != "maprm" else "zhang-suen"
    with pytest.raises(InputError, match="was built with"):
        make_planner(foreign).prepare(grid, roadmap_file=rm_file)


@pytest.mark.parametrize("method", METHODS)
def test_every_planner_keeps_the_invariants(method):
    maps, _ = generate_dungeons(5, seed=31)
    rng = np.random.default_rng(4)
    astar = make_planner("astar")
    for m in maps:
        grid = OccupancyGrid.from_obstacles(m)
        labels, _ = free_regions(grid.free, connectivity=PATH_CONNECTIVITY)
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
    from companion.roadmap.simplify import clearance_field_px as edt

    rng = np.random.default_rng(6)
    shortened = 0
    for m in generate_dungeons(4, seed=12)[0]:
        grid = OccupancyGrid.from_obstacles(m)
        dist = edt(grid.free)
        planner = make_planner("zhang-suen", PlannerOptions(smooth_clearance_px=clearance_px))
        planner.prepare(grid)
        for s, g in sample_queries(grid.free, 5, rng):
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
