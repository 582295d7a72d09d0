"""Roadmaps for the search and cost tests: fresh dungeons, indoor maps of every family, shared maps."""

from __future__ import annotations

from functools import cache

import numpy as np

from companion.maps.dungeon import generate_dungeons
from companion.maps.grid import OccupancyGrid
from companion.maps.indoor import FAMILIES, generate_indoor_map
from companion.maps.io import load_map
from companion.roadmap.build import build_roadmap
from companion.roadmap.graph import Roadmap
from companion.skeleton import ZhangSuenSkeletonizer
from tests.shared_data import SHARED_DATA

SHARED_MAPS = (
    "movingai/room-64-64-8.map",
    "movingai/maze-32-32-2.map",
    "movingai/random-64-64-20.map",
    "movingai/den312d.map",
    "movingai/warehouse-10-20-10-2-1.map",
    "ros_maps/nav2_testmap/testmap.yaml",
)


@cache
def roadmaps() -> tuple[tuple[str, Roadmap], ...]:
    """(name, Zhang-Suen roadmap) for 8 fresh dungeons, 2 indoor maps per family and the shared maps."""
    grids: list[tuple[str, OccupancyGrid]] = []
    maps, _ = generate_dungeons(8, seed=20261216)
    grids += [(f"dungeon{i}", OccupancyGrid.from_obstacles(m)) for i, m in enumerate(maps)]
    rng = np.random.default_rng(1216)
    for family in FAMILIES:
        for i in range(2):
            grids.append((f"{family}{i}", OccupancyGrid.from_obstacles(generate_indoor_map(family, rng))))
    grids += [(name, load_map(SHARED_DATA / name)) for name in SHARED_MAPS]
    zs = ZhangSuenSkeletonizer()
    return tuple((name, build_roadmap(g, zs)) for name, g in grids)


def vertex_pairs(rm: Roadmap, n: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """Up to ``n`` random vertex pairs joined by the roadmap (same component), start ≠ goal."""
    labels = rm.component_labels()
    pairs = []
    for _ in range(4 * n):
        s, g = (int(v) for v in rng.integers(0, rm.vertex_count, 2))
        if s != g and labels[s] == labels[g]:
            pairs.append((s, g))
        if len(pairs) == n:
            break
    return pairs
