"""The fragment join's compiled search: a hand-built case, and random grids against a brute-force tree."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra, minimum_spanning_tree

from companion.skeleton.join_search import spanning_paths_labelled

FLOOR = 1e-3
_AROUND = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def _cost(prob: np.ndarray) -> np.ndarray:
    return 1.0 - np.clip(prob.astype(np.float64), 0.0, 1.0) + FLOOR


def _step(cost: np.ndarray, a: int, b: int, w: int) -> float:
    diagonal = a // w != b // w and a % w != b % w
    return (math.sqrt(2.0) if diagonal else 1.0) * 0.5 * (cost[a] + cost[b])


def _neighbours(f: int, h: int, w: int) -> list[int]:
    r, c = divmod(f, w)
    return [(r + dr) * w + c + dc for dr, dc in _AROUND if 0 <= r + dr < h and 0 <= c + dc < w]


def _brute_tree_cost(h, w, cells, labels, group_of_label, cost) -> tuple[float, int]:
    """Weight and edge count of the minimum spanning forest of the groups' complete shortest-path graph,
    by scipy's Dijkstra on the plain step graph (passable cells, one node per group)."""
    n_g = int(group_of_label.max()) + 1
    node = {int(f): i for i, f in enumerate(cells)}
    rows, cols, wts = [], [], []
    for f in cells.tolist():
        for nb in _neighbours(f, h, w):
            g = group_of_label[labels[nb]]
            if g >= 0:
                target = len(cells) + int(g)
            elif nb in node:
                target = node[nb]
            else:
                continue
            rows.append(node[f])
            cols.append(target)
            wts.append(_step(cost, f, nb, w))
    n = len(cells) + n_g
    best: dict[tuple[int, int], float] = {}  # parallel steps (into a group): the cheapest
    for r, c, x in zip(rows, cols, wts, strict=True):
        key = (min(r, c), max(r, c))
        best[key] = min(best.get(key, math.inf), x)
    keys = list(best)
    graph = coo_matrix(
        ([best[k] for k in keys], ([k[0] for k in keys], [k[1] for k in keys])), shape=(n, n)
    ).tocsr()
    dist = dijkstra(graph, directed=False, indices=len(cells) + np.arange(n_g))[:, len(cells) :]
    dist[~np.isfinite(dist)] = 0.0  # unreachable: no edge
    tree = minimum_spanning_tree(np.triu(dist, 1))
    return float(tree.sum()), int(tree.nnz)


def _link_cost(path, a, b, labels, group_of_label, cost, h, w) -> float:
    """Cost of a link from group a's cheapest cell next to its first cell to group b's next to its last."""

    def into(f: int, group: int) -> float:
        around = [nb for nb in _neighbours(f, h, w) if group_of_label[labels[nb]] == group]
        return min(_step(cost, f, nb, w) for nb in around)

    inner = sum(_step(cost, int(x), int(y), w) for x, y in zip(path[:-1], path[1:], strict=True))
    return into(int(path[0]), a) + inner + into(int(path[-1]), b)


def test_the_cheap_detour_and_a_tree_over_three_groups() -> None:
    # Three groups (labels 1, 2, 3) in one corridor row; label 4 is not a group but passable. Cells cost
    # 1 except a cheap detour through row 0 between groups 1 and 2.
    text = ["..........", "1..2...3.4", ".........."]
    h, w = len(text), len(text[0])
    labels = np.array([[int(ch) if ch.isdigit() else 0 for ch in row] for row in text], dtype=np.int32)
    labels = labels.reshape(-1)
    group_of_label = np.array([-1, 0, 1, 2, -1])
    cells = np.flatnonzero((labels == 0) | (labels == 4))
    prob = np.full(h * w, FLOOR, dtype=np.float32)  # cost 1
    prob[[1, 2]] = 0.99  # (0, 1), (0, 2): the cheap way from group 1 to group 2

    links = spanning_paths_labelled((h, w), cells, labels, group_of_label, prob, FLOOR).paths()
    assert len(links) == 2  # a tree over three groups
    assert {tuple(sorted((a, b))) for _, a, b in links} == {(0, 1), (1, 2)}
    for path, a, b in links:
        assert set(labels[path].tolist()) <= {0, 4}  # paths run through passable cells only
        steps = np.abs(np.diff(np.stack([path // w, path % w], axis=1), axis=0))
        assert (steps.max(axis=1) == 1).all()  # 8-connected
        if {a, b} == {0, 1}:
            assert set((path // w).tolist()) == {0}  # the cheap row-0 detour, not the straight row 1
    # No passable cell, or fewer than two groups: nothing to join; a floor of 0 is refused.
    assert spanning_paths_labelled((h, w), cells[:0], labels, group_of_label, prob, FLOOR).count == 0
    one = np.array([-1, 0, -1, -1, -1])
    assert spanning_paths_labelled((h, w), cells, labels, one, prob, FLOOR).count == 0
    with pytest.raises(ValueError, match="floor"):
        spanning_paths_labelled((h, w), cells, labels, group_of_label, prob, 0.0)


@pytest.mark.parametrize("seed", range(24))
def test_random_grids_get_the_minimum_spanning_forest(seed: int) -> None:
    """On random grids (walls, scattered groups, probabilities with exact 0s and 1s) the links form a
    minimum spanning forest of the groups' shortest-path graph: as many links, the same total cost, each
    link a valid 8-connected path through passable cells costing what its tree edge does."""
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(6, 40)), int(rng.integers(6, 40))
    n_labels = int(rng.integers(3, 9))
    labels = np.zeros(h * w, dtype=np.int32)
    seeds = rng.choice(h * w, size=3 * n_labels, replace=False)
    labels[seeds] = rng.integers(1, n_labels + 1, size=seeds.size)
    group_of_label = np.where(rng.random(n_labels + 1) < 0.8, 0, -1)
    group_of_label[0] = -1
    groups = np.flatnonzero(group_of_label >= 0)
    group_of_label[groups] = np.arange(groups.size)
    if groups.size < 2:
        group_of_label[1:3] = [0, 1]
    passable = (labels == 0) & (rng.random(h * w) < 0.75)
    cells = np.flatnonzero(passable | ((labels > 0) & (group_of_label[labels] < 0)))
    prob = rng.random(h * w).astype(np.float32)
    prob[rng.random(h * w) < 0.2] = 0.0
    prob[rng.random(h * w) < 0.05] = 1.0
    cost = _cost(prob)

    links = spanning_paths_labelled((h, w), cells, labels, group_of_label, prob, FLOOR).paths()
    want_cost, want_edges = _brute_tree_cost(h, w, cells, labels, group_of_label, cost)
    assert len(links) == want_edges
    allowed = set(cells.tolist())
    got = 0.0
    for path, a, b in links:
        assert a != b and set(path.tolist()) <= allowed
        steps = np.abs(np.diff(np.stack([path // w, path % w], axis=1), axis=0))
        assert (steps.max(axis=1) == 1).all()
        got += _link_cost(path, a, b, labels, group_of_label, cost, h, w)
    assert got == pytest.approx(want_cost, rel=1e-9, abs=1e-9)
