"""The clearance weight: its formula, its exact optimum, and monotonicity (a larger W never narrows)."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from companion.daemon.config import PlannerConfig
from companion.errors import InputError, NoPathError
from companion.maps.regions import sample_queries
from companion.roadmap.collision import segments_min, touched_cells
from companion.roadmap.costs import check_clearance_weight, edge_clearance_px, path_cost
from companion.roadmap.planners import PlannerOptions, make_planner
from companion.roadmap.search import RoadmapSearch
from companion.roadmap.simplify import clearance_field_px, path_clearance_px, simplify_path
from companion.roadmap.smoothing import shortcut_smooth
from tests.companion.roadmap.search_maps import roadmaps, vertex_pairs

WEIGHTS = (0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 32.0, 1e3)


def test_weight_validation():
    assert check_clearance_weight(2) == 2.0
    for bad in (-0.5, math.nan, math.inf, "x"):
        with pytest.raises(InputError, match="clearance weight"):
            check_clearance_weight(bad)
    with pytest.raises(InputError, match="--clearance-weight"):
        PlannerOptions(clearance_weight=-1.0)
    assert PlannerOptions(clearance_weight=3).clearance_weight == 3.0
    assert PlannerConfig(clearance_weight=1.5).clearance_weight == 1.5
    with pytest.raises(ValueError, match="clearance_weight"):
        PlannerConfig(clearance_weight=-1.0)


def test_path_cost_formula():
    assert path_cost(10.0, 2.0, 0.0) == 10.0
    assert path_cost(10.0, 2.0, 1.0) == pytest.approx(15.0)  # 10 x (1 + 1/2)
    assert path_cost(12.0, 4.0, 1.0) == pytest.approx(15.0)  # 12 x (1 + 1/4): a tie with the above
    assert path_cost(0.0, math.inf, 5.0) == 0.0


def test_edge_clearance_is_the_least_distance_over_touched_cells():
    _, rm = roadmaps()[0]
    field = clearance_field_px(rm.grid.free)
    clear = edge_clearance_px(rm.grid.free, rm.vertices_rc, rm.edges)
    xy = rm.vertices_rc[:, ::-1]
    for e in range(0, rm.edge_count, 7):
        cells = touched_cells(xy[rm.edges[e, 0]][None], xy[rm.edges[e, 1]][None])[0]
        assert clear[e] == field[cells[:, 0], cells[:, 1]].min()
    assert clear.min() >= 1.0  # edges touch free cells only


def test_edge_clearance_equals_the_whole_map_transform_bit_for_bit():
    """The KD-tree over boundary cells gives the distance transform's values exactly, on every map, also
    for segments that touch obstacles or leave the map (clearance 0) and on a map without obstacles."""
    rng = np.random.default_rng(3)
    for _, rm in roadmaps():
        field = clearance_field_px(rm.grid.free)
        h, w = rm.grid.shape
        pts = np.concatenate(
            [rm.vertices_rc, np.stack([rng.integers(-2, h + 2, 200), rng.integers(-2, w + 2, 200)], 1)]
        )
        edges = np.concatenate([rm.edges, rng.integers(0, len(pts), (300, 2))])
        xy = pts[:, ::-1]
        ref = segments_min(field, xy[edges[:, 0]], xy[edges[:, 1]], outside=0.0)
        assert np.array_equal(edge_clearance_px(rm.grid.free, pts, edges), ref)
    open_map = np.ones((9, 12), dtype=bool)
    edges = np.array([[0, 1], [1, 2]])
    pts = np.array([[1, 1], [7, 10], [4, 4]])
    xy = pts[:, ::-1]
    ref = segments_min(clearance_field_px(open_map), xy[edges[:, 0]], xy[edges[:, 1]], outside=0.0)
    assert np.array_equal(edge_clearance_px(open_map, pts, edges), ref)


def test_weighted_sum_is_not_monotone_but_the_bottleneck_form_is():
    """Hand-computed: route A (0-1-2) has length 10 at clearance 1.5 throughout; route B (0-3-4-2) has
    length 12 with one unit step at clearance 1 and clearance 100 elsewhere.
    Sum form Σ len·(1 + W/c): A = 10 + 6.67 W, B = 12 + 1.11 W, so W = 0 takes A (μ 1.5) and W = 1 takes
    B (μ 1): the sum narrows the path as W grows. Bottleneck form L·(1 + W/μ): A = 10 (1 + W/1.5),
    B = 12 (1 + W): A for every W (it is both shorter and wider)."""
    edges = np.array([[0, 1], [1, 2], [0, 3], [3, 4], [4, 2]])
    lengths = np.array([5.0, 5.0, 5.5, 1.0, 5.5])
    clear = np.array([1.5, 1.5, 100.0, 1.0, 100.0])
    sums = {
        "A": lambda w: sum(L * (1 + w / c) for L, c in zip(lengths[:2], clear[:2], strict=True)),
        "B": lambda w: sum(L * (1 + w / c) for L, c in zip(lengths[2:], clear[2:], strict=True)),
    }
    assert sums["A"](0.0) < sums["B"](0.0) and sums["B"](1.0) < sums["A"](1.0)  # the sum's flip
    rs = RoadmapSearch(5, edges, lengths, edge_clearance=lambda: clear)
    for w in WEIGHTS:
        assert rs.path(0, 2, clearance_weight=w).chain == [0, 1, 2]
    # And where the wider route is the longer one, a weight large enough takes it:
    clear2 = np.array([1.0, 1.0, 4.0, 4.0, 4.0])
    rs2 = RoadmapSearch(5, edges, np.array([5.0, 5.0, 5.0, 1.0, 5.0]), edge_clearance=lambda: clear2)
    assert rs2.path(0, 2, clearance_weight=0.0).chain == [0, 1, 2]  # 10 < 11
    assert rs2.path(0, 2, clearance_weight=0.1).chain == [0, 1, 2]  # 10 x 1.1 = 11 < 11 x 1.025
    assert rs2.path(0, 2, clearance_weight=1.0).chain == [0, 3, 4, 2]  # 20 > 11 x 1.25 = 13.75


def _reference_optimum(rm, s: int, g: int, w: float, clear: np.ndarray) -> float:
    """min J_W by brute force: a pure-Python Dijkstra on the edges with clearance >= t, for EVERY level t."""
    n = rm.vertex_count
    adj: list[list[tuple[int, float, float]]] = [[] for _ in range(n)]
    for (a, b), c in zip(rm.edges.tolist(), clear.tolist(), strict=True):
        d = math.dist(rm.vertices_rc[a], rm.vertices_rc[b])
        adj[a].append((b, d, c))
        adj[b].append((a, d, c))
    best = math.inf
    for t in np.unique(clear).tolist():
        dist = [math.inf] * n
        mu = [math.inf] * n
        dist[s] = 0.0
        heap = [(0.0, s)]
        while heap:
            dv, v = heapq.heappop(heap)
            if dv > dist[v]:
                continue
            for u, d, c in adj[v]:
                if c >= t and dv + d < dist[u]:
                    dist[u], mu[u] = dv + d, min(mu[v], c)
                    heapq.heappush(heap, (dist[u], u))
        if math.isfinite(dist[g]):
            best = min(best, path_cost(dist[g], mu[g], w))
    return best


def test_clearance_weighted_search_is_exact():
    """Against brute force over every clearance level (pure-Python Dijkstra), on every kind of map."""
    rng = np.random.default_rng(14)
    checked = 0
    for _, rm in roadmaps()[::2]:
        clear = edge_clearance_px(rm.grid.free, rm.vertices_rc, rm.edges)
        for s, g in vertex_pairs(rm, 4, rng):
            for w in (0.5, 2.0, 16.0):
                found = rm.search.path(s, g, clearance_weight=w)
                j = path_cost(found.length_px, found.min_clearance_px, w)
                assert j == pytest.approx(_reference_optimum(rm, s, g, w, clear), rel=1e-12, abs=1e-9)
                checked += 1
    assert checked >= 100


def test_larger_weight_never_narrows_nor_shortens_the_path():
    """Many random queries on many maps: the chain's least clearance and its length never decrease in W,
    and neither does the least clearance of the whole returned path (joins included)."""
    rng = np.random.default_rng(2026)
    queries = changed = 0
    for name, rm in roadmaps():
        field = clearance_field_px(rm.grid.free)
        for s, g in sample_queries(rm.grid.free, 25, rng):
            try:
                paths = [rm.query(s, g, clearance_weight=w) for w in WEIGHTS]
            except NoPathError:
                continue
            queries += 1
            mus, lengths, whole = [], [], []
            for p in paths:
                ids = p.vertex_ids
                mus.append(rm.search._chain_clearance(list(ids)) if ids else math.inf)
                lengths.append(p.length_px)
                whole.append(float(path_clearance_px(field, p.path_rc).min()) if len(p.path_rc) > 1 else 0)
            for a, b in zip(range(len(WEIGHTS) - 1), range(1, len(WEIGHTS)), strict=True):
                assert mus[b] >= mus[a], (name, s, g, WEIGHTS[b], mus)
                assert whole[b] >= whole[a], (name, s, g, WEIGHTS[b], whole)
                assert lengths[b] >= lengths[a] - 1e-9, (name, s, g, WEIGHTS[b], lengths)
            changed += mus[-1] > mus[0]
    assert queries >= 300
    assert changed >= queries // 20  # the weight does change paths (not a knob that does nothing)


@pytest.mark.parametrize("weight", [0.0, 2.0])
def test_smoothing_and_simplification_keep_the_raw_path_clearance(weight):
    """Simplification keeps the raw path's least clearance (each leg keeps that of the stretch it
    replaces); shortcut smoothing keeps min(raw, its own clearance), its construction's promise."""
    rng = np.random.default_rng(77)
    options = PlannerOptions(clearance_weight=weight, smooth_clearance_px=2.0)
    checked = 0
    for _, rm in roadmaps()[:12]:
        planner = make_planner("zhang-suen", options)
        planner.roadmap = rm  # the prepared roadmap (the planner only reads it)
        field = clearance_field_px(rm.grid.free)
        for s, g in sample_queries(rm.grid.free, 8, rng):
            try:
                result = planner.plan(s, g)
            except NoPathError:
                continue
            if len(result.path_rc) < 2:
                continue
            raw = float(path_clearance_px(field, result.path_rc).min())
            assert result.smoothed_rc is not None
            smoothed = shortcut_smooth(rm.grid.free, result.path_rc, min_clearance_px=2.0)
            assert np.array_equal(smoothed, result.smoothed_rc)
            simplified = simplify_path(rm.grid.free, result.path_rc, clearance=field)
            assert float(path_clearance_px(field, simplified).min()) >= raw - 1e-9
            if len(smoothed) > 1:
                assert float(path_clearance_px(field, smoothed).min()) >= min(raw, 2.0) - 1e-9
            checked += 1
    assert checked >= 60


def _two_doors() -> np.ndarray:
    """A wall across a 64×64 room (rows 30-33) with a 3-cell door at columns 20-22 and a 15-cell door at
    columns 40-54: obstacle = 1, with a border wall."""
    obstacle = np.zeros((64, 64), np.uint8)
    obstacle[[0, -1], :] = 1
    obstacle[:, [0, -1]] = 1
    obstacle[30:34, :] = 1
    obstacle[30:34, 20:23] = 0
    obstacle[30:34, 40:55] = 0
    return obstacle


def test_plan_cli_clearance_weight_takes_the_wide_door(tmp_path, capsys):
    import json

    import cv2

    from companion.cli import main

    path = tmp_path / "doors.png"
    cv2.imwrite(str(path), _two_doors() * 255)
    doors = {}
    for w in ("0", "50"):
        argv = ["plan", "--map", str(path), "--method", "zhang-suen", "--start", "12,10", "--goal", "12,54"]
        assert main([*argv, "--clearance-weight", w, "--json"]) == 0
        rep = json.loads(capsys.readouterr().out)
        crossing = [x for x, y in rep["path_px"] if 30 <= y <= 33]
        doors[w] = (min(crossing), max(crossing), rep["length_m"]) if crossing else None
    assert doors["0"] is not None and doors["50"] is not None
    assert 20 <= doors["0"][0] and doors["0"][1] <= 22  # the short way, through the narrow door
    assert 40 <= doors["50"][0] and doors["50"][1] <= 54  # the wide door, a longer path
    assert doors["50"][2] > doors["0"][2]
    assert main([*argv, "--clearance-weight", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--clearance-weight" in err[0]
