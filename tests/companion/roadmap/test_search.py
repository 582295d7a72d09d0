"""The compiled roadmap search answers what the pure-Python A* did: same length, same path unless a tie."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.errors import NoPathError
from companion.maps.regions import sample_queries
from companion.roadmap.search import RoadmapSearch
from tests.companion.roadmap.search_maps import roadmaps, vertex_pairs


def _square_with_diagonal() -> RoadmapSearch:
    # 0 -(1)- 1 -(1)- 2, 0 -(1)- 3 -(1)- 2, and a long direct edge 0 - 2 of 2.5; vertex 4 alone.
    edges = np.array([[0, 1], [1, 2], [0, 3], [2, 3], [0, 2]])
    lengths = np.array([1.0, 1.0, 1.0, 1.2, 2.5])
    clear = np.array([1.0, 1.0, 3.0, 3.0, 5.0])
    return RoadmapSearch(5, edges, lengths, edge_clearance=lambda: clear)


def test_hand_built_graph_shortest_and_unreachable():
    rs = _square_with_diagonal()
    assert rs.shortest(0, 2) == ([0, 1, 2], 2.0)
    assert rs.shortest(2, 0) == ([2, 1, 0], 2.0)
    assert rs.shortest(3, 3) == ([3], 0.0)
    chain, length = rs.shortest(0, 2, min_clearance_px=2.0)  # the 1-clearance edges are out
    assert chain == [0, 3, 2] and length == pytest.approx(2.2)
    assert rs.shortest(0, 2, min_clearance_px=4.0) == ([0, 2], 2.5)
    with pytest.raises(NoPathError, match="does not join"):
        rs.shortest(0, 4)
    with pytest.raises(NoPathError):
        rs.shortest(0, 2, min_clearance_px=6.0)


@pytest.mark.parametrize("kernel", ["roadmap's", "compiled"])
def test_search_equals_pure_python_astar_on_many_maps(kernel):
    """Every query of every map: the same length to 1e-9; the same vertex chain unless two chains tie.
    ``roadmap's``: the roadmap's own search (small graphs: Python A*); ``compiled``: SciPy's, always."""
    rng = np.random.default_rng(15)
    compared = same_chain = 0
    for name, rm in roadmaps():
        search = rm.search
        if kernel == "compiled":
            d = rm.vertices_rc[rm.edges[:, 0]] - rm.vertices_rc[rm.edges[:, 1]]
            search = RoadmapSearch(rm.vertex_count, rm.edges, np.hypot(d[:, 0], d[:, 1]).astype(float))
        for s, g in vertex_pairs(rm, 40, rng):
            chain_ref, length_ref = rm._astar(s, g)
            found = search.path(s, g)
            assert abs(found.length_px - length_ref) <= 1e-9, (name, s, g)
            c = np.asarray(found.chain)
            assert c[0] == s and c[-1] == g
            d = rm.vertices_rc[c[1:]] - rm.vertices_rc[c[:-1]]
            assert abs(float(np.hypot(d[:, 0], d[:, 1]).sum()) - length_ref) <= 1e-9  # a real chain
            compared += 1
            same_chain += found.chain == chain_ref
    assert compared >= 600
    assert same_chain >= compared // 2  # the others are ties (equal length asserted above)


def test_roadmap_queries_match_the_astar_chain_length():
    """Whole queries (joins included) on the benchmark's 1024² size would be slow here: 256² dungeons."""
    from companion.maps.dungeon import DungeonParams, generate_dungeons
    from companion.maps.grid import OccupancyGrid
    from companion.roadmap.build import build_roadmap
    from companion.skeleton import ZhangSuenSkeletonizer

    maps, _ = generate_dungeons(2, seed=7, params=DungeonParams().scaled(256))
    rng = np.random.default_rng(7)
    for m in maps:
        grid = OccupancyGrid.from_obstacles(m)
        rm = build_roadmap(grid, ZhangSuenSkeletonizer())
        for s, g in sample_queries(grid.free, 15, rng):
            path = rm.query(s, g)
            if len(path.vertex_ids) < 2:
                continue
            _, ref = rm._astar(path.vertex_ids[0], path.vertex_ids[-1])
            chain = np.asarray(path.vertex_ids)
            d = rm.vertices_rc[chain[1:]] - rm.vertices_rc[chain[:-1]]
            assert math.isclose(float(np.hypot(d[:, 0], d[:, 1]).sum()), ref, abs_tol=1e-9)


def test_concurrent_weighted_queries_agree_with_serial_ones():
    """The daemon may plan from several threads: the lazily built clearances and level cache hold up."""
    from concurrent.futures import ThreadPoolExecutor

    from companion.roadmap.graph import Roadmap

    name, built = max(roadmaps(), key=lambda item: item[1].vertex_count)
    rm = Roadmap(built.grid, built.vertices_rc, built.edges, method=built.method)  # nothing cached yet
    rng = np.random.default_rng(8)
    jobs = [(s, g, w) for s, g in vertex_pairs(rm, 30, rng) for w in (0.5, 4.0)]
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda j: rm.search.path(j[0], j[1], clearance_weight=j[2]), jobs))
    serial = Roadmap(built.grid, built.vertices_rc, built.edges, method=built.method)
    for (s, g, w), r in zip(jobs, got, strict=True):
        ref = serial.search.path(s, g, clearance_weight=w)
        assert r.chain == ref.chain and r.length_px == ref.length_px, (name, s, g, w)
