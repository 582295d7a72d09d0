"""The grid-path kernel: hand-built graphs, and every search against a brute-force Dijkstra on the grid."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.cluster.hierarchy import DisjointSet
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra, minimum_spanning_tree

from companion.maps.cell_search import neighbours, row_of, spanning_forest
from companion.maps.gridpaths import (
    nearest_path,
    shortest_path,
    spanning_paths,
)

SQRT2 = math.sqrt(2.0)


def grid(*rows: str) -> np.ndarray:
    """'.' free, '#' blocked."""
    return np.array([[ch == "." for ch in row] for row in rows], dtype=bool)


def brute_graph(free: np.ndarray, *, corner_cutting: bool = False, cost: np.ndarray | None = None):
    """The 8-connected step graph over all H*W cells, edge by edge in plain Python (the reference)."""
    h, w = free.shape
    a, b, wt = [], [], []
    for r in range(h):
        for c in range(w):
            if not free[r, c]:
                continue
            for dr, dc in ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)):
                rr, cc = r + dr, c + dc
                if not (0 <= rr < h and 0 <= cc < w) or not free[rr, cc]:
                    continue
                if dr and dc and not corner_cutting and not (free[r + dr, c] and free[r, c + dc]):
                    continue
                step = SQRT2 if dr and dc else 1.0
                a.append(r * w + c)
                b.append(rr * w + cc)
                wt.append(step if cost is None else step * 0.5 * (cost[r, c] + cost[rr, cc]))
    return coo_matrix((wt, (a, b)), shape=(h * w, h * w)).tocsr()


def assert_steps_valid(free: np.ndarray, path: np.ndarray, *, corner_cutting: bool = False) -> None:
    assert free[path[:, 0], path[:, 1]].all(), "a path cell is blocked"
    steps = np.diff(path, axis=0)
    assert (np.abs(steps).max(axis=1) == 1).all(), "consecutive cells must be distinct 8-neighbours"
    if not corner_cutting:
        for (r, c), (dr, dc) in zip(path[:-1], steps, strict=True):
            if dr and dc:
                assert free[r + dr, c] and free[r, c + dc], f"corner cut at {(r, c)}"


def path_cost(path: np.ndarray, cost: np.ndarray | None = None) -> float:
    steps = np.hypot(*np.diff(path, axis=0).T.astype(float))
    if cost is None:
        return float(steps.sum())
    c = cost[path[:, 0], path[:, 1]]
    return float((steps * 0.5 * (c[:-1] + c[1:])).sum())


def random_grid(rng: np.random.Generator, h: int, w: int, p_free: float) -> np.ndarray:
    return rng.random((h, w)) < p_free


def test_no_corner_cutting_step() -> None:
    free = grid(".#", "#.")
    cells = np.flatnonzero(free)
    assert (neighbours(2, cells, False) < 0).all()  # the only diagonal squeezes between two blocked cells
    assert (neighbours(2, cells, True) >= 0).sum() == 2  # allowed: one step, seen from both ends
    assert shortest_path(free, (0, 0), (1, 1)) is None
    assert nearest_path(free, (0, 0), np.array([[1, 1]])) is None


@pytest.mark.parametrize("corner_cutting", [False, True])
def test_neighbours_are_the_brute_force_graph(corner_cutting: bool) -> None:
    """cell_search.neighbours (the compiled searches' steps) holds the brute-force graph's steps."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        free = random_grid(rng, 13, 17, 0.7)
        cells = np.flatnonzero(free)
        ref = brute_graph(free, corner_cutting=corner_cutting)[cells][:, cells]
        nbr = neighbours(free.shape[1], cells, corner_cutting)
        steps = {(i, int(j)) for i in range(cells.size) for j in nbr[i] if j >= 0}
        assert steps == set(zip(*(x.tolist() for x in ref.nonzero()), strict=True))


def test_shortest_path_hand_computed() -> None:
    # a wall with a gap at the bottom: down 3, right 2 (no diagonal past the wall's end), then 1 + sqrt2
    free = grid(".#..", ".#..", ".#..", "....")
    path = shortest_path(free, (0, 0), (0, 3))
    assert path_cost(path) == pytest.approx(7 + SQRT2)
    assert_steps_valid(free, path)
    assert shortest_path(grid(".#", "#."), (0, 0), (1, 1)) is None  # a diagonal pinch is no way through
    assert shortest_path(free, (1, 0), (1, 0)).tolist() == [[1, 0]]


def test_shortest_path_is_optimal_on_random_grids() -> None:
    rng = np.random.default_rng(11)
    for trial in range(60):
        h, w = int(rng.integers(5, 40)), int(rng.integers(5, 40))
        free = random_grid(rng, h, w, 0.65 if trial % 2 else 0.8)
        cells = np.argwhere(free)
        if len(cells) < 2:
            continue
        s, t = (tuple(int(v) for v in cells[i]) for i in rng.integers(0, len(cells), 2))
        ref = dijkstra(brute_graph(free), indices=s[0] * w + s[1])[t[0] * w + t[1]]
        path = shortest_path(free, s, t)
        if not np.isfinite(ref):
            assert path is None
            continue
        assert tuple(path[0]) == s and tuple(path[-1]) == t
        assert_steps_valid(free, path)
        assert path_cost(path) == pytest.approx(ref, abs=1e-9)


def test_nearest_path_reaches_the_nearest_target_by_path() -> None:
    rng = np.random.default_rng(12)
    for _ in range(40):
        free = random_grid(rng, 30, 30, 0.75)
        cells = np.argwhere(free)
        src = tuple(int(v) for v in cells[rng.integers(len(cells))])
        targets = cells[rng.choice(len(cells), size=5, replace=False)]
        dist = dijkstra(brute_graph(free), indices=src[0] * 30 + src[1])[targets[:, 0] * 30 + targets[:, 1]]
        found = nearest_path(free, src, targets)
        if not np.isfinite(dist).any():
            assert found is None
            continue
        path, k = found
        assert tuple(path[0]) == src and tuple(path[-1]) == tuple(targets[k])
        assert_steps_valid(free, path)
        assert path_cost(path) == pytest.approx(dist.min(), abs=1e-9)


def _mst_of_group_distances(free: np.ndarray, sources: np.ndarray, groups: np.ndarray, **kw) -> float:
    """Weight of the minimum spanning forest of the groups under their exact path distances (reference)."""
    w = free.shape[1]
    graph = brute_graph(free, **kw)
    flat = sources[:, 0] * w + sources[:, 1]
    gid = np.unique(groups)
    d = np.full((gid.size, gid.size), np.inf)
    for i, g in enumerate(gid):
        dist = dijkstra(graph, indices=flat[groups == g], min_only=True)
        for j, h in enumerate(gid):
            d[i, j] = dist[flat[groups == h]].min()
    d[~np.isfinite(d)] = 0.0  # no edge
    return float(minimum_spanning_tree(np.triu(d, 1)).sum())


@pytest.mark.parametrize("corner_cutting", [False, True])
def test_spanning_paths_weigh_the_minimum_spanning_tree(corner_cutting: bool) -> None:
    """The links are the MST of the groups' exact distances (Mehlhorn: it runs along Voronoi contacts)."""
    rng = np.random.default_rng(13 + corner_cutting)
    for _ in range(30):
        free = random_grid(rng, 24, 28, 0.8)
        cells = np.argwhere(free)
        pick = cells[rng.choice(len(cells), size=12, replace=False)]
        groups = rng.integers(0, 5, size=12)
        paths = spanning_paths(free, pick, groups, corner_cutting=corner_cutting)
        total = sum(path_cost(p) for p in paths)
        want = _mst_of_group_distances(free, pick, groups, corner_cutting=corner_cutting)
        assert total == pytest.approx(want, abs=1e-9)
        member = {tuple(c): g for c, g in zip(pick.tolist(), groups.tolist(), strict=True)}
        joined = DisjointSet(set(groups.tolist()))
        for p in paths:
            assert_steps_valid(free, p, corner_cutting=corner_cutting)
            a, b = member[tuple(p[0])], member[tuple(p[-1])]  # each link runs from one group to another
            assert joined.merge(a, b)  # never a link inside one already joined set
            inner = {tuple(c) for c in p[1:-1].tolist()}
            assert not inner & set(member)  # a link stops at the first source it meets


def test_links_nearest_and_tree() -> None:
    free = np.ones((3, 30), dtype=bool)
    src = np.array([[1, 0], [1, 4], [1, 20], [1, 29]])
    groups = np.array([0, 1, 2, 3])
    nearest = spanning_paths(free, src, groups, links="nearest")
    assert sorted(path_cost(p) for p in nearest) == pytest.approx([4.0, 9.0])  # 0-1 and 2-3, not 1-2
    assert sorted(path_cost(p) for p in spanning_paths(free, src, groups)) == pytest.approx([4.0, 9.0, 16.0])


def test_query_point_that_sees_no_vertex_walks_to_the_nearest_by_path() -> None:
    """Roadmap._join's fallback: no vertex in sight, so a grid path leads to the vertex nearest by path
    (here not the Euclidean-nearest one, which lies behind a wall)."""
    from companion.maps.grid import OccupancyGrid
    from companion.roadmap.graph import Roadmap

    free = grid(
        "###########",
        "#.........#",
        "#.#######.#",
        "#.#.....#.#",
        "#.#.###.#.#",
        "#.#.#...#.#",
        "#.#.#####.#",
        "#.#.......#",
        "###########",
    )
    g = OccupancyGrid(free=free, resolution_m=0.125, origin_m=(0.0, 0.0))
    behind_wall, near_by_path = (7, 6), (3, 3)  # from (5, 6): 2 cells across the wall, but a long way round
    rm = Roadmap(g, np.array([behind_wall, near_by_path]), np.zeros((0, 2), dtype=np.int64), method="test")
    vertex, lead = rm._join((5, 6), int(rm._labels[5, 6]), "start")
    assert tuple(rm.vertices_rc[vertex]) == near_by_path
    path = np.array([*lead, near_by_path])
    assert_steps_valid(free, path)
    assert tuple(path[0]) == (5, 6) and len(lead) > 1  # a grid lead, not a straight segment
    ref = dijkstra(brute_graph(free), indices=5 * 11 + 6)
    assert ref[3 * 11 + 3] < ref[7 * 11 + 6]
    assert path_cost(path) == pytest.approx(ref[3 * 11 + 3], abs=1e-9)


def test_spanning_forest_is_scipys_minimum_spanning_forest() -> None:
    """cell_search.spanning_forest (Kruskal, the trees of spanning_paths and of the SkelUnet join), given
    the pairs by (cost, pair), picks scipy's minimum spanning forest on random pair graphs with distinct
    costs (some disconnected), and between equal costs the pair that comes first."""
    rng = np.random.default_rng(12)
    for n in (2, 5, 30, 120, 600):
        pairs = np.unique(np.sort(rng.integers(0, n, (3 * n, 2)), axis=1), axis=0)
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
        cost = rng.permutation(pairs.shape[0]) + 1.0
        chosen = spanning_forest(pairs[:, 0], pairs[:, 1], np.lexsort((pairs[:, 1], pairs[:, 0], cost)), n)
        dense = coo_matrix((cost, (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()
        tree = minimum_spanning_tree(dense).tocoo()
        want = set(zip(tree.row.tolist(), tree.col.tolist(), strict=True))
        assert set(map(tuple, pairs[chosen].tolist())) == want and chosen.sum() <= n - 1
    # A triangle of equal costs: the two first pairs in (lo, hi) order.
    lo, hi = np.array([1, 0, 0]), np.array([2, 2, 1])
    assert spanning_forest(lo, hi, np.lexsort((hi, lo, np.ones(3))), 3).tolist() == [False, True, True]


def test_row_of_is_divmod_for_cells_in_any_order() -> None:
    rng = np.random.default_rng(7)
    for w in (1, 3, 64, 97):
        cells = np.sort(rng.choice(w * 40, size=min(200, w * 40), replace=False))
        for order in (cells, rng.permutation(cells)):  # in order (a division per row) or not
            r = start = 0
            for f in order.tolist():
                r, start = row_of(f, w, r, start)
                assert (r, f - start) == divmod(f, w)
