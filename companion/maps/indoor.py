"""Indoor map families beyond the paper's dungeons, for training a skeleton network that generalises.

The paper's generator (``companion.maps.dungeon``) makes wide rooms and corridors with thick walls only.
Real indoor maps (ROS SLAM maps at 0.125 m/cell, MovingAI benchmark grids) also hold what it never
makes: furniture and speckle obstacles, one-to-three-cell walls with doors, narrow passages, shelving
rows, scattered obstacles, ragged wall edges. Each family below draws one 64×64 map (uint8, 1 = obstacle,
the paper's 8 cells per metre) from a ``numpy.random.Generator``:

- ``dungeon``: the paper's map, unchanged;
- ``clutter``: a dungeon with furniture (rectangles of 1–6 cells a side) and speckles (single cells);
- ``house``: a room layout split recursively by walls 1–3 cells thick, each wall with a 3–10-cell door,
  some furniture;
- ``maze``: a perfect maze with passages 1–5 cells wide and walls 1–2 thick, a few walls knocked out;
- ``scatter``: obstacle blocks of 1–3 cells scattered at random, 3–30 % of the area;
- ``warehouse``: rows of shelves 1–3 cells deep between aisles 2–8 wide, broken by cross aisles.

Half of the non-dungeon maps get ragged wall edges (boundary cells flipped at random), as SLAM maps have.
:func:`generate_indoor_maps` draws a mixture, reproducibly from a seed.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from companion.maps.dungeon import generate_dungeon

__all__ = ["FAMILIES", "DEFAULT_MIX", "generate_indoor_map", "generate_indoor_maps"]

SIZE_PX = 64


def _dungeon(rng: np.random.Generator) -> np.ndarray:
    return generate_dungeon(rng)[0]


def _furnish(obstacle: np.ndarray, rng: np.random.Generator, n_max: int, side_max: int) -> None:
    """Put up to ``n_max`` rectangles (1..side_max a side) on free cells, in place."""
    free_cells = np.argwhere(obstacle == 0)
    if len(free_cells) == 0:
        return
    for _ in range(int(rng.integers(0, n_max + 1))):
        r, c = free_cells[int(rng.integers(len(free_cells)))]
        h, w = (int(v) for v in rng.integers(1, side_max + 1, size=2))
        obstacle[r : r + h, c : c + w] = 1


def _speckle(obstacle: np.ndarray, rng: np.random.Generator, density_max: float) -> None:
    obstacle[(obstacle == 0) & (rng.random(obstacle.shape) < rng.uniform(0.0, density_max))] = 1


def _clutter(rng: np.random.Generator) -> np.ndarray:
    obstacle = generate_dungeon(rng)[0]
    _furnish(obstacle, rng, n_max=8, side_max=6)
    _speckle(obstacle, rng, density_max=0.03)
    return obstacle


def _house(rng: np.random.Generator) -> np.ndarray:
    """Binary space partition: split a box with a wall (thickness t) and a door while it is big enough."""
    obstacle = np.zeros((SIZE_PX, SIZE_PX), dtype=np.uint8)
    t = int(rng.integers(1, 4))
    min_room = int(rng.integers(8, 21))
    boxes = [(0, 0, SIZE_PX, SIZE_PX)]
    while boxes:
        r0, c0, r1, c1 = boxes.pop()
        h, w = r1 - r0, c1 - c0
        can_rows, can_cols = h >= 2 * min_room + t, w >= 2 * min_room + t
        if not (can_rows or can_cols) or rng.random() < 0.15:
            continue
        split_rows = can_rows and (not can_cols or (h > w if rng.random() < 0.8 else rng.random() < 0.5))
        lo_end, hi_end = (r0, r1) if split_rows else (c0, c1)
        at = int(rng.integers(lo_end + min_room, hi_end - min_room - t + 1))
        span0, span1 = (c0, c1) if split_rows else (r0, r1)
        door = int(rng.integers(3, 11))
        d0 = int(rng.integers(span0, max(span0 + 1, span1 - door + 1)))
        if split_rows:
            obstacle[at : at + t, c0:c1] = 1
            obstacle[at : at + t, d0 : d0 + door] = 0
            boxes += [(r0, c0, at, c1), (at + t, c0, r1, c1)]
        else:
            obstacle[r0:r1, at : at + t] = 1
            obstacle[d0 : d0 + door, at : at + t] = 0
            boxes += [(r0, c0, r1, at), (r0, at + t, r1, c1)]
    if rng.random() < 0.7:  # an outer wall, as a building has
        obstacle[:t] = obstacle[-t:] = 1
        obstacle[:, :t] = obstacle[:, -t:] = 1
    _furnish(obstacle, rng, n_max=6, side_max=5)
    return obstacle


def _maze(rng: np.random.Generator) -> np.ndarray:
    """Depth-first perfect maze on a grid of pitch passage + wall, rendered and cropped to the map."""
    passage, wall = int(rng.integers(1, 6)), int(rng.integers(1, 3))
    pitch = passage + wall
    n = SIZE_PX // pitch + 2
    big = np.ones((n * pitch + wall, n * pitch + wall), dtype=np.uint8)
    seen = np.zeros((n, n), dtype=bool)
    stack = [(int(rng.integers(n)), int(rng.integers(n)))]
    seen[stack[0]] = True

    def cell(i: int, j: int) -> tuple[slice, slice]:
        return slice(wall + i * pitch, wall + i * pitch + passage), slice(
            wall + j * pitch, wall + j * pitch + passage
        )

    big[cell(*stack[0])] = 0
    while stack:
        i, j = stack[-1]
        options = [(i + di, j + dj) for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))]
        options = [(a, b) for a, b in options if 0 <= a < n and 0 <= b < n and not seen[a, b]]
        if not options:
            stack.pop()
            continue
        a, b = options[int(rng.integers(len(options)))]
        seen[a, b] = True
        big[cell(a, b)] = 0
        # Open the wall between (i, j) and (a, b): the box spanning both passages.
        rs, cs = cell(min(i, a), min(j, b))
        re, ce = cell(max(i, a), max(j, b))
        big[rs.start : re.stop, cs.start : ce.stop] = 0
        stack.append((a, b))
    # A few loops: knock out random wall cells between passages.
    walls = np.argwhere(big[wall:-wall, wall:-wall] == 1) + wall
    for r, c in walls[rng.random(len(walls)) < 0.02]:
        big[r, c] = 0
    r0, c0 = (int(v) for v in rng.integers(0, big.shape[0] - SIZE_PX + 1, size=2))
    return np.ascontiguousarray(big[r0 : r0 + SIZE_PX, c0 : c0 + SIZE_PX])


def _scatter(rng: np.random.Generator) -> np.ndarray:
    block = int(rng.integers(1, 4))
    n = -(-SIZE_PX // block)
    coarse = (rng.random((n, n)) < rng.uniform(0.03, 0.30)).astype(np.uint8)
    obstacle = np.kron(coarse, np.ones((block, block), dtype=np.uint8))[:SIZE_PX, :SIZE_PX]
    if rng.random() < 0.5:
        obstacle[0] = obstacle[-1] = obstacle[:, 0] = obstacle[:, -1] = 1
    return np.ascontiguousarray(obstacle)


def _warehouse(rng: np.random.Generator) -> np.ndarray:
    obstacle = np.zeros((SIZE_PX, SIZE_PX), dtype=np.uint8)
    depth, aisle = int(rng.integers(1, 4)), int(rng.integers(2, 9))
    margin = int(rng.integers(0, 8))
    for r in range(margin + int(rng.integers(0, aisle + 1)), SIZE_PX - margin, depth + aisle):
        c = margin
        while c < SIZE_PX - margin:
            length = int(rng.integers(6, 31))
            obstacle[r : r + depth, c : min(c + length, SIZE_PX - margin)] = 1
            c += length + int(rng.integers(2, 7))  # a cross aisle
    if rng.random() < 0.5:
        obstacle = np.ascontiguousarray(obstacle.T)
    if rng.random() < 0.6:
        obstacle[0] = obstacle[-1] = obstacle[:, 0] = obstacle[:, -1] = 1
    return obstacle


def _ragged(obstacle: np.ndarray, rng: np.random.Generator) -> None:
    """Flip a share of the cells on either side of the obstacle boundary, in place (SLAM-like edges)."""
    kernel = np.ones((3, 3), np.uint8)
    grown = cv2.dilate(obstacle, kernel)
    shrunk = cv2.erode(obstacle, kernel, borderType=cv2.BORDER_REPLICATE)
    p = rng.uniform(0.05, 0.3)
    outer = (grown == 1) & (obstacle == 0) & (rng.random(obstacle.shape) < p)
    inner = (obstacle == 1) & (shrunk == 0) & (rng.random(obstacle.shape) < p)
    obstacle[outer] = 1
    obstacle[inner] = 0


FAMILIES: dict[str, Callable[[np.random.Generator], np.ndarray]] = {
    "dungeon": _dungeon,
    "clutter": _clutter,
    "house": _house,
    "maze": _maze,
    "scatter": _scatter,
    "warehouse": _warehouse,
}
# Share of each family in a mixed set: half the paper's dungeons, half the rest.
DEFAULT_MIX = {
    "dungeon": 0.5,
    "clutter": 0.15,
    "house": 0.15,
    "maze": 0.07,
    "scatter": 0.06,
    "warehouse": 0.07,
}


def generate_indoor_map(family: str, rng: np.random.Generator) -> np.ndarray:
    """One 64×64 map of ``family`` (uint8, 1 = obstacle) with some free space."""
    if family not in FAMILIES:
        raise ValueError(f"unknown map family {family!r}; known: {', '.join(FAMILIES)}")
    while True:
        obstacle = FAMILIES[family](rng)
        if family != "dungeon" and rng.random() < 0.5:
            _ragged(obstacle, rng)
        if (obstacle == 0).mean() >= 0.05:
            return obstacle


def generate_indoor_maps(
    count: int, *, seed: int, mix: dict[str, float] | None = None
) -> tuple[np.ndarray, list[str]]:
    """``count`` maps uint8 (count, 64, 64) drawn from the family mixture ``mix``, and their families."""
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    mix = DEFAULT_MIX if mix is None else mix
    names = list(mix)
    share = np.array([mix[n] for n in names], dtype=np.float64)
    if (share < 0).any() or share.sum() <= 0:
        raise ValueError(f"mix shares must be >= 0 with a positive sum, got {mix}")
    rng = np.random.default_rng(seed)
    families = [names[i] for i in rng.choice(len(names), size=count, p=share / share.sum())]
    maps = np.empty((count, SIZE_PX, SIZE_PX), dtype=np.uint8)
    for i, family in enumerate(families):
        maps[i] = generate_indoor_map(family, rng)
    return maps, families
