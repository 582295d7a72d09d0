"""Maze generator: perfect mazes like MovingAI's maze benchmark sets (``maze-512-512-2`` and the like).

A grid of ``corridor``-wide square cells separated by walls one cell thick, carved by a depth-first walk
from the top-left cell that opens the wall to a random unvisited neighbour: a spanning tree of the cells,
so the free space is one 4-connected region with exactly one path between any two cells. The benchmarks
time roadmap repair on them (a skeleton in 1- and 2-wide corridors breaks at every wall corner).
"""

from __future__ import annotations

import numpy as np

from companion.errors import InputError

__all__ = ["generate_maze"]


def generate_maze(size: int, corridor: int, rng: np.random.Generator) -> np.ndarray:
    """Occupied uint8 (size, size), 1 = wall: a perfect maze with corridors ``corridor`` cells wide and walls
    one cell thick; the rows and columns past the last whole cell (when ``size - 1`` is not a multiple of
    ``corridor + 1``) stay wall."""
    if corridor < 1 or size < corridor + 2:
        raise InputError(f"a maze needs corridor >= 1 and size >= corridor + 2, got {size=} {corridor=}")
    pitch = corridor + 1
    n = (size - 1) // pitch
    occupied = np.ones((size, size), dtype=np.uint8)
    seen = np.zeros((n, n), dtype=bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    occupied[1 : 1 + corridor, 1 : 1 + corridor] = 0
    while stack:
        i, j = stack[-1]
        steps = [(i + a, j + b) for a, b in ((0, 1), (1, 0), (0, -1), (-1, 0))]
        steps = [(a, b) for a, b in steps if 0 <= a < n and 0 <= b < n and not seen[a, b]]
        if not steps:
            stack.pop()
            continue
        a, b = steps[int(rng.integers(len(steps)))]
        seen[a, b] = True
        r0, c0 = min(i, a) * pitch + 1, min(j, b) * pitch + 1  # the two cells and the wall between
        occupied[r0 : r0 + corridor + (a != i) * pitch, c0 : c0 + corridor + (b != j) * pitch] = 0
        stack.append((a, b))
    return occupied
