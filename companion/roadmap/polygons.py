"""SEEK_CORNERS and CONNECT_POLYGON: the obstacles as exact polygons of the occupied cells' boundaries.

The boundary between occupied and free cells is made of unit "cracks" on the lattice of cell corners.
Each crack is oriented with the obstacle on its right (image frame: x = column right, y = row down);
linking every crack to the one leaving its end point traces closed rings. SEEK_CORNERS keeps the lattice
points where the direction changes; CONNECT_POLYGON joins each ring's corners into a polygon, and the rings
that wind the other way become the holes of the polygon that contains them. Where two obstacle cells
touch only at a corner, the tracer turns right, so such cells belong to separate polygons (the obstacles'
4-connected components). Outside the map counts as free, so obstacles are closed along the map edge.

Coordinates are image coordinates in cells: a cell (r, c) is the square [c − ½, c + ½] × [r − ½, r + ½].
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon

__all__ = ["boundary_rings", "obstacle_polygons"]

# Directions in the image frame (y down): east, south, west, north.
_DX = np.array([1, 0, -1, 0])
_DY = np.array([0, 1, 0, -1])


def boundary_rings(occupied: np.ndarray) -> list[np.ndarray]:
    """The closed boundary rings of the occupied cells, corners only (SEEK_CORNERS).

    Parameters
    ----------
    occupied : ndarray of bool, shape (H, W)

    Returns
    -------
    list of ndarray of float, shape (K, 2)
        Each ring's corner points as (x, y) image coordinates, not repeated at the end. Rings around
        obstacles have a positive shoelace area in the image frame (clockwise on screen); rings around
        free holes inside an obstacle have a negative one.
    """
    occ = np.pad(np.asarray(occupied, dtype=bool), 1)
    h, w = occ.shape
    nv = (
        w + 1
    )  # lattice points per lattice row; point (i, j) sits at x = j − 1.5, y = i − 1.5 after unpadding
    above, below = occ[:-1, :], occ[1:, :]
    left, right = occ[:, :-1], occ[:, 1:]
    # Horizontal cracks at lattice row i (1..h-1) between column j and j+1.
    ri, cj = np.nonzero(below & ~above)  # obstacle below → head east
    e_start = [(ri + 1) * nv + cj]
    e_end = [(ri + 1) * nv + cj + 1]
    e_dir = [np.zeros(ri.size, dtype=np.int64)]
    ri, cj = np.nonzero(above & ~below)  # obstacle above → head west
    e_start.append((ri + 1) * nv + cj + 1)
    e_end.append((ri + 1) * nv + cj)
    e_dir.append(np.full(ri.size, 2))
    # Vertical cracks at lattice column j (1..w-1) between row i and i+1.
    ri, cj = np.nonzero(left & ~right)  # obstacle on the left (west) → head south
    e_start.append(ri * nv + cj + 1)
    e_end.append((ri + 1) * nv + cj + 1)
    e_dir.append(np.ones(ri.size, dtype=np.int64))
    ri, cj = np.nonzero(right & ~left)  # obstacle on the right (east) → head north
    e_start.append((ri + 1) * nv + cj + 1)
    e_end.append(ri * nv + cj + 1)
    e_dir.append(np.full(ri.size, 3))
    start = np.concatenate(e_start)
    end = np.concatenate(e_end)
    direction = np.concatenate(e_dir)
    n = start.size
    if n == 0:
        return []
    # Outgoing cracks per lattice point (one, or two at a saddle where obstacles touch diagonally).
    order = np.argsort(start, kind="stable")
    sorted_start = start[order]
    first = np.searchsorted(sorted_start, end, side="left")
    count = np.searchsorted(sorted_start, end, side="right") - first
    cand_a = order[first]
    cand_b = order[np.minimum(first + 1, n - 1)]
    right_turn = (direction + 1) % 4
    nxt = np.where((count == 2) & (direction[cand_a] != right_turn), cand_b, cand_a)
    corner = direction[nxt] != direction  # the lattice point at the end of crack e is a corner
    rings: list[np.ndarray] = []
    visited = np.zeros(n, dtype=bool)
    nxt_l = nxt.tolist()
    corner_l = corner.tolist()
    for e0 in range(n):
        if visited[e0]:
            continue
        pts = []
        e = e0
        while not visited[e]:
            visited[e] = True
            if corner_l[e]:
                pts.append(end[e])
            e = nxt_l[e]
        for loop in _split_self_touching(pts):
            ids = np.asarray(loop)
            rings.append(np.stack([ids % nv - 1.5, ids // nv - 1.5], axis=1))
    return rings


def _split_self_touching(ids: list[int]) -> list[list[int]]:
    """Split a traced ring that passes a saddle point twice into simple loops.

    A 4-connected obstacle whose cells touch themselves diagonally encloses free space through a single
    point; each closed sub-loop becomes its own ring (the enclosed one winds the other way: a hole that
    touches its shell at that point, which is a valid polygon).
    """
    if len(set(ids)) == len(ids):
        return [ids]
    loops: list[list[int]] = []
    stack: list[int] = []
    where: dict[int, int] = {}
    for v in ids:
        if v in where:
            start = where[v]
            loop = stack[start:]
            for u in loop[1:]:
                del where[u]
            del stack[start + 1 :]
            loops.append(loop)
        else:
            where[v] = len(stack)
            stack.append(v)
    # What is left closes on itself; a loop that closed on the ring's first point merges back into it.
    loops.append(stack)
    return [loop for loop in loops if len(loop) >= 4]


def _shoelace(ring: np.ndarray) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(x[:-1] @ y[1:] - x[1:] @ y[:-1] + x[-1] * y[0] - x[0] * y[-1])


def obstacle_polygons(occupied: np.ndarray) -> list[Polygon]:
    """The occupied cells as polygons with holes (CONNECT_POLYGON), in image coordinates (x, y).

    Their union is exactly the union of the occupied cells' squares.
    """
    rings = boundary_rings(occupied)
    signed = [_shoelace(r) for r in rings]
    shells = [r for r, a in zip(rings, signed, strict=True) if a > 0]
    holes = [r for r, a in zip(rings, signed, strict=True) if a < 0]
    if not holes:
        return [Polygon(s) for s in shells]
    shell_polys = [Polygon(s) for s in shells]
    areas = np.array([p.area for p in shell_polys])
    tree = shapely.STRtree(shell_polys)
    owned: list[list[np.ndarray]] = [[] for _ in shells]
    # A hole's centre-of-a-free-cell point: the hole ring's first corner, moved half a cell into the hole
    # (the first crack of a hole ring runs with the obstacle on its right, so the free side is on its left).
    for hole in holes:
        probe = shapely.Point(_inside_hole_point(hole))
        cands = tree.query(probe, predicate="within")
        best = int(cands[np.argmin(areas[cands])])
        owned[best].append(hole)
    return [Polygon(s, hs) for s, hs in zip(shells, owned, strict=True)]


def _inside_hole_point(hole: np.ndarray) -> tuple[float, float]:
    """A point strictly inside the free area a hole ring encloses."""
    (x0, y0), (x1, y1) = hole[0], hole[1]
    dx, dy = np.sign(x1 - x0), np.sign(y1 - y0)
    # Along the ring the obstacle lies to the right (image frame), the free side to the left: (dy, −dx).
    mx, my = x0 + 0.5 * dx, y0 + 0.5 * dy
    return float(mx + 0.25 * dy), float(my - 0.25 * dx)
