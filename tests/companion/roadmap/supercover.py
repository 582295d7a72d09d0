"""An independent reference for the collision kernel: an exact supercover raster walk with fractions.

The walk visits the segment's crossings of the cell-boundary lines x = k + ½ and y = k + ½ in order; every
open piece between two crossings lies in one cell (found at the piece's midpoint), and every crossing point
touches all the cells whose closed squares contain it (two on an edge, four at a corner).
"""

from __future__ import annotations

import math
from fractions import Fraction


def _cells_containing(x: Fraction, y: Fraction) -> set[tuple[int, int]]:
    def axis(v: Fraction) -> list[int]:
        lo = math.ceil(v - Fraction(1, 2))
        hi = math.floor(v + Fraction(1, 2))
        return list(range(lo, hi + 1))

    return {(r, c) for r in axis(y) for c in axis(x)}


def supercover(p0: tuple[float, float], p1: tuple[float, float]) -> set[tuple[int, int]]:
    """(row, col) cells whose closed squares the closed segment p0–p1 (x, y) touches."""
    x0, y0 = Fraction(float(p0[0])), Fraction(float(p0[1]))
    x1, y1 = Fraction(float(p1[0])), Fraction(float(p1[1]))
    dx, dy = x1 - x0, y1 - y0
    ts = {Fraction(0), Fraction(1)}
    for v0, d in ((x0, dx), (y0, dy)):
        if d == 0:
            continue
        lo, hi = sorted((v0, v0 + d))
        k = math.ceil(lo - Fraction(1, 2))
        while k + Fraction(1, 2) <= hi:
            t = (k + Fraction(1, 2) - v0) / d
            if 0 <= t <= 1:
                ts.add(t)
            k += 1
    order = sorted(ts)
    cells: set[tuple[int, int]] = set()
    for t in order:
        cells |= _cells_containing(x0 + t * dx, y0 + t * dy)
    for a, b in zip(order[:-1], order[1:], strict=True):
        m = (a + b) / 2
        cells |= _cells_containing(x0 + m * dx, y0 + m * dy)
    return cells


def walk_collides(blocked, p0: tuple[float, float], p1: tuple[float, float]) -> bool:
    h, w = blocked.shape
    return any(not (0 <= r < h and 0 <= c < w) or bool(blocked[r, c]) for r, c in supercover(p0, p1))
