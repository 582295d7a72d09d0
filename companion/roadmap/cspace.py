"""The configuration space of a disc-shaped robot of radius R on an occupancy grid.

Every planner plans for a disc, not a point: it runs its exact point machinery (the supercover segment test
of :mod:`companion.roadmap.collision`, skeletons, repair, grid A*) on the free space that remains once every
cell whose *square* comes closer than R to an occupied cell's square is blocked. Any segment that touches only
unblocked squares then keeps at least R from every occupied square, because each of its points lies in one of
those squares. Cells off the map count as occupied (unknown space is not free), as in the segment test.

The square-to-square distance of cells (dr, dc) apart is hypot(max(|dr| − 1, 0), max(|dc| − 1, 0)) cells; the
distance of a cell to the nearest occupied square is therefore the Euclidean distance transform of the map's
occupied cells grown by their 8 neighbours (:func:`square_clearance_px`), exact, in one pass.

The construction is conservative by up to one cell on each side: a corridor of W free cells admits a robot
of radius R (ρ = R / resolution cells) when W ≥ 2·ceil(ρ) + 1, where the exact disc needs W ≥ 2ρ; the loss,
2·ceil(ρ) + 1 − 2ρ cells, lies in [1, 3) cells (``docs/safe_flight.md`` has the figures).

:func:`segment_square_distance` is the exact distance from segments to the nearest occupied square
(closed-form segment–box distances, vectorized), used to verify roadmaps and paths independently of the mask.

Coordinates: cells are (row, col); segment points are image (x = column, y = row); distances in cells
unless the name says ``_m``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np

from companion.errors import InputError, NoPathError
from companion.maps.arrays import unique_sorted
from companion.maps.grid import OccupancyGrid
from companion.maps.regions import PATH_CONNECTIVITY, free_regions
from companion.roadmap.grid_astar import grid_astar

__all__ = [
    "DEFAULT_VEHICLE_CONFIG",
    "vehicle_half_span_m",
    "check_radius_m",
    "square_clearance_px",
    "inflate",
    "cspace_grid",
    "min_passage_cells",
    "segment_square_distance",
    "segments_clear",
    "RADIUS_TOL_PX",
    "RobotSpace",
]

#: ``configs/vehicle.toml`` at the repository root: the vehicle's ``[physical]`` size.
DEFAULT_VEHICLE_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "vehicle.toml"
#: Propeller diameter assumed when a vehicle config states ``arm_length_m`` but no ``span_m`` (5 inch).
_FALLBACK_PROPELLER_M = 0.127
#: Radii are compared with this slack (cells): R / resolution is rarely an exact float.
RADIUS_TOL_PX = 1e-9
# Segment pieces longer than this (cells) are split so each piece's search box stays small.
_PIECE_PX = 4.0
# Largest number of (segment piece, candidate cell) pairs evaluated at once.
_MAX_PAIRS = 2_000_000


def vehicle_half_span_m(config_path: str | Path | None = None) -> float:
    """Half the vehicle's span with propellers (rotor tip to rotor tip), from ``[physical]`` of its TOML.

    ``span_m`` when stated; otherwise 2 × ``arm_length_m`` + one 5-inch propeller (0.127 m).

    Raises
    ------
    InputError
        A missing or unreadable file, or no positive span.
    """
    path = DEFAULT_VEHICLE_CONFIG if config_path is None else Path(config_path)
    try:
        with path.open("rb") as fh:
            physical = tomllib.load(fh)["physical"]
    except (OSError, tomllib.TOMLDecodeError, KeyError) as exc:
        raise InputError(f"cannot read [physical] from vehicle config {str(path)!r}: {exc}") from None
    if "span_m" in physical:
        span_m = physical["span_m"]
    elif "arm_length_m" in physical:
        span_m = 2.0 * physical["arm_length_m"] + _FALLBACK_PROPELLER_M
    else:
        raise InputError(f"vehicle config {str(path)!r} states neither span_m nor arm_length_m in [physical]")
    number = isinstance(span_m, int | float) and not isinstance(span_m, bool)
    if not (number and math.isfinite(span_m) and span_m > 0):
        raise InputError(f"the vehicle's span must be a positive number of metres, got {span_m!r}")
    return float(span_m) / 2.0


def check_radius_m(robot_radius_m: float, what: str = "robot radius") -> float:
    """``robot_radius_m`` as a float if finite and >= 0; InputError naming the value otherwise."""
    if isinstance(robot_radius_m, bool) or not isinstance(robot_radius_m, int | float):
        raise InputError(f"{what} must be a number of metres, got {robot_radius_m!r}")
    if not (math.isfinite(robot_radius_m) and robot_radius_m >= 0):
        raise InputError(f"{what} must be >= 0 m, got {robot_radius_m!r}")
    return float(robot_radius_m)


def square_clearance_px(occupied: np.ndarray) -> np.ndarray:
    """Distance from each cell's square to the nearest occupied cell's square, float (H, W), cells.

    Exact: the nearest-square distance for offsets (dr, dc) is hypot(max(|dr|−1, 0), max(|dc|−1, 0)), the
    centre-to-centre distance to the occupied cells grown by their 8 neighbours. Cells off the map count as
    occupied; an occupied cell (and any cell touching one, even at a corner) has clearance 0.
    """
    from scipy import ndimage  # imported on first use: most runs never need scipy

    occ = np.asarray(occupied, dtype=bool)
    if occ.ndim != 2:
        raise InputError(f"occupied must be a 2-D bool array, got shape {occ.shape}")
    padded = np.pad(occ, 1, constant_values=True)
    grown = ndimage.binary_dilation(padded, structure=np.ones((3, 3), dtype=bool))
    dist = ndimage.distance_transform_edt(~grown)
    return np.asarray(dist[1:-1, 1:-1], dtype=np.float64)


def inflate(occupied: np.ndarray, radius_px: float) -> np.ndarray:
    """The cells blocked for a disc of ``radius_px`` cells: those whose square comes closer than the radius
    to an occupied square (touching at exactly the radius is allowed). Bool (H, W); radius 0: ``occupied``.
    """
    occ = np.asarray(occupied, dtype=bool)
    if not (math.isfinite(radius_px) and radius_px >= 0):
        raise InputError(f"radius must be >= 0 cells, got {radius_px!r}")
    if radius_px <= RADIUS_TOL_PX:
        return occ.copy()
    return occ | (square_clearance_px(occ) < radius_px - RADIUS_TOL_PX)


def cspace_grid(grid: OccupancyGrid, robot_radius_m: float) -> OccupancyGrid:
    """``grid`` with the cells a disc of ``robot_radius_m`` may not touch marked not free (same resolution
    and origin). Radius 0 returns ``grid`` itself."""
    r = check_radius_m(robot_radius_m)
    if r == 0.0:
        return grid
    free = ~inflate(grid.occupied, r / grid.resolution_m)
    return replace(grid, free=free)


def min_passage_cells(radius_px: float) -> int:
    """The narrowest straight corridor (free cells across, walls of whole cells) the inflation lets a disc
    of ``radius_px`` cells through: 2·ceil(ρ) + 1 (1 for a point), where the exact disc needs 2ρ."""
    if radius_px <= RADIUS_TOL_PX:
        return 1
    return 2 * math.ceil(radius_px - RADIUS_TOL_PX) + 1


# --------------------------------------------------------------------------------------------------
def _point_box(
    px: np.ndarray, py: np.ndarray, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray
) -> np.ndarray:
    """Distance from points to axis-aligned boxes, elementwise."""
    gx = np.maximum(np.maximum(x0 - px, px - x1), 0.0)
    gy = np.maximum(np.maximum(y0 - py, py - y1), 0.0)
    return np.hypot(gx, gy)


def _segment_box_distance(
    ax: np.ndarray, ay: np.ndarray, bx: np.ndarray, by: np.ndarray, cx: np.ndarray, cy: np.ndarray
) -> np.ndarray:
    """Exact distance from segments a–b to the closed unit squares centred at (cx, cy), elementwise.

    Zero when they meet (separating-axis test on x, y and the segment's normal); otherwise the least of the
    endpoints' distances to the square and the square's corners' distances to the segment, which is where
    two disjoint convex polygons come closest.
    """
    x0, x1, y0, y1 = cx - 0.5, cx + 0.5, cy - 0.5, cy + 0.5
    dx, dy = bx - ax, by - ay
    # separating axes
    sep_x = (np.maximum(ax, bx) < x0) | (np.minimum(ax, bx) > x1)
    sep_y = (np.maximum(ay, by) < y0) | (np.minimum(ay, by) > y1)
    s = dx * ay - dy * ax  # n · a with n = (−dy, dx)
    corners = [(x0, y0), (x0, y1), (x1, y0), (x1, y1)]
    proj = [dx * qy - dy * qx for qx, qy in corners]
    lo = np.minimum(np.minimum(proj[0], proj[1]), np.minimum(proj[2], proj[3]))
    hi = np.maximum(np.maximum(proj[0], proj[1]), np.maximum(proj[2], proj[3]))
    sep_n = (s < lo) | (s > hi)
    meet = ~(sep_x | sep_y | sep_n)
    d = np.minimum(_point_box(ax, ay, x0, x1, y0, y1), _point_box(bx, by, x0, x1, y0, y1))
    len2 = dx * dx + dy * dy
    safe = np.where(len2 > 0, len2, 1.0)
    for qx, qy in corners:
        t = np.clip(((qx - ax) * dx + (qy - ay) * dy) / safe, 0.0, 1.0)
        d = np.minimum(d, np.hypot(ax + t * dx - qx, ay + t * dy - qy))
    return np.where(meet, 0.0, d)


def segment_square_distance(
    occupied: np.ndarray, p0: np.ndarray, p1: np.ndarray, *, max_px: float
) -> np.ndarray:
    """Exact distance from each segment to the nearest occupied cell's square, capped at ``max_px``.

    Parameters
    ----------
    occupied : ndarray of bool, shape (H, W)
        Occupied cells; cells off the map count as occupied.
    p0, p1 : ndarray of float, shape (N, 2)
        Segment endpoints, image (x = column, y = row), any real coordinates.
    max_px : float
        Search radius (cells): a segment farther than this from everything gets ``max_px``.

    Returns
    -------
    ndarray of float, shape (N,)
        min(distance, max_px) in cells; 0 where a segment touches or crosses an occupied square.
    """
    occ = np.asarray(occupied, dtype=bool)
    a = np.asarray(p0, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(p1, dtype=np.float64).reshape(-1, 2)
    if a.shape != b.shape:
        raise ValueError(f"p0 and p1 must have the same shape, got {a.shape} and {b.shape}")
    if not (math.isfinite(max_px) and max_px >= 0):
        raise InputError(f"max_px must be >= 0, got {max_px!r}")
    n = a.shape[0]
    out = np.full(n, float(max_px))
    if n == 0:
        return out
    h, w = occ.shape
    # The map's outside: the map rectangle is convex, so a segment is nearest to its border at an endpoint.
    for p in (a, b):
        border = np.minimum.reduce([p[:, 0] + 0.5, w - 0.5 - p[:, 0], p[:, 1] + 0.5, h - 0.5 - p[:, 1]])
        out = np.minimum(out, np.maximum(border, 0.0))
    # Split long segments into pieces; each piece searches its bounding box grown by max_px.
    length = np.hypot(*(b - a).T)
    pieces = np.maximum(np.ceil(length / _PIECE_PX), 1).astype(np.int64)
    seg = np.repeat(np.arange(n), pieces)
    k = np.arange(seg.size) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    t0 = (k / pieces[seg])[:, None]
    t1 = ((k + 1) / pieces[seg])[:, None]
    pa = a[seg] + t0 * (b - a)[seg]
    pb = a[seg] + t1 * (b - a)[seg]
    reach = max_px + 0.5
    c_lo = np.clip(np.floor(np.minimum(pa[:, 0], pb[:, 0]) - reach + 0.5).astype(np.int64), 0, w)
    c_hi = np.clip(np.ceil(np.maximum(pa[:, 0], pb[:, 0]) + reach - 0.5).astype(np.int64), -1, w - 1)
    r_lo = np.clip(np.floor(np.minimum(pa[:, 1], pb[:, 1]) - reach + 0.5).astype(np.int64), 0, h)
    r_hi = np.clip(np.ceil(np.maximum(pa[:, 1], pb[:, 1]) + reach - 0.5).astype(np.int64), -1, h - 1)
    nc = np.maximum(c_hi - c_lo + 1, 0)
    nr = np.maximum(r_hi - r_lo + 1, 0)
    cells = nc * nr
    start = 0
    while start < seg.size:
        # a batch of pieces whose boxes hold at most _MAX_PAIRS cells (at least one piece)
        csum = np.cumsum(cells[start:])
        stop = start + max(int(np.searchsorted(csum, _MAX_PAIRS, side="right")), 1)
        sl = slice(start, stop)
        cnt = cells[sl]
        idx = np.repeat(np.arange(start, stop), cnt)
        j = np.arange(idx.size) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        rr = r_lo[idx] + j // nc[idx]
        cc = c_lo[idx] + j % nc[idx]
        hit = occ[rr, cc]
        idx, rr, cc = idx[hit], rr[hit], cc[hit]
        if idx.size:
            d = _segment_box_distance(
                pa[idx, 0], pa[idx, 1], pb[idx, 0], pb[idx, 1], cc.astype(np.float64), rr.astype(np.float64)
            )
            np.minimum.at(out, seg[idx], d)
        start = stop
    return np.minimum(out, max_px)


def segments_clear(occupied: np.ndarray, p0: np.ndarray, p1: np.ndarray, radius_px: float) -> np.ndarray:
    """Whether each segment keeps at least ``radius_px`` cells from every occupied square (and the map's
    outside), exactly. Bool (N,)."""
    d = segment_square_distance(occupied, p0, p1, max_px=radius_px + 1.0)
    return d >= radius_px - RADIUS_TOL_PX


# --------------------------------------------------------------------------------------------------
class RobotSpace:
    """One map's configuration space for one robot radius, and the reasons a query is refused.

    Parameters
    ----------
    grid : OccupancyGrid
        The map as drawn.
    robot_radius_m : float
        The disc's radius, metres (0: a point robot; then ``cgrid`` is ``grid``).

    Attributes
    ----------
    cgrid : OccupancyGrid
        The map with every cell blocked whose square comes closer than the radius to an occupied square:
        the planners' free space.
    radius_px : float
        The radius in cells.
    """

    def __init__(self, grid: OccupancyGrid, robot_radius_m: float) -> None:
        self.grid = grid
        self.robot_radius_m = check_radius_m(robot_radius_m)
        self.radius_px = self.robot_radius_m / grid.resolution_m
        if self.robot_radius_m == 0.0:
            self.clearance_px: np.ndarray | None = None
            self.cgrid = grid
        else:
            self.clearance_px = square_clearance_px(grid.occupied)
            self.cgrid = replace(grid, free=grid.free & (self.clearance_px >= self.radius_px - RADIUS_TOL_PX))
        self._clabels: np.ndarray | None = None

    def check_query(self, start_rc: tuple[int, int], goal_rc: tuple[int, int]) -> None:
        """Refuse (NoPathError, one line with the reason) a start or goal cell that comes closer than the
        radius to an obstacle, or a goal the disc cannot reach from the start, naming the narrowest passage.
        Cells off the map, in obstacles or in another free region of the map are left to the planner's own
        checks (same messages as for a point robot)."""
        if self.clearance_px is None:
            return
        h, w = self.grid.shape
        cells = []
        for cell, what in ((start_rc, "start"), (goal_rc, "goal")):
            r, c = int(cell[0]), int(cell[1])
            if not (0 <= r < h and 0 <= c < w) or not self.grid.free[r, c]:
                return
            if not self.cgrid.free[r, c]:
                d_m = float(self.clearance_px[r, c]) * self.grid.resolution_m
                raise NoPathError(
                    f"{self._robot()}: the {what} cell at {self._where(r, c)} m comes within {d_m:.2f} m "
                    "of an obstacle"
                )
            cells.append((r, c))
        s, g = cells
        if self._clabels is None:
            self._clabels, _ = free_regions(self.cgrid.free, connectivity=PATH_CONNECTIVITY)
        if self._clabels[s] == self._clabels[g]:
            return
        labels, _ = free_regions(self.grid.free, connectivity=PATH_CONNECTIVITY)
        if labels[s] != labels[g]:
            return  # apart for a point too: the planner says so
        (r, c), width_px = self.narrowest_passage(s, g, labels == labels[s])
        res = self.grid.resolution_m
        need_m = min_passage_cells(self.radius_px) * res
        raise NoPathError(
            f"{self._robot()}: the passage at {self._where(r, c)} m is {width_px * res:.2f} m wide "
            f"(it needs {2 * self.robot_radius_m:.2f} m, {need_m:.3g} m on this map's {res:g} m cells)"
        )

    def narrowest_passage(
        self, start_rc: tuple[int, int], goal_rc: tuple[int, int], region: np.ndarray
    ) -> tuple[tuple[int, int], float]:
        """Where the widest way from start to goal (both in ``region``, bool (H, W)) is narrowest.

        The bottleneck b is the largest square clearance t such that start and goal stay joined through
        cells of clearance >= t; the point-robot path through those cells passes its narrowest place at the
        cell of least clearance. Returns that cell (row, col) and the passage's width there in cells: the
        cell centre's distance to the nearest occupied square plus the free run straight away from it.
        """
        assert self.clearance_px is not None
        d = self.clearance_px
        top = min(float(d[start_rc]), float(d[goal_rc]))
        vals = unique_sorted(d[region & (d <= top)])
        lo, hi = 0, len(vals) - 1  # joined at vals[lo] (the whole region); find the last joined value
        while lo < hi:
            mid = (lo + hi + 1) // 2
            mask = region & (d >= vals[mid])
            lab, _ = free_regions(mask, connectivity=PATH_CONNECTIVITY)
            if lab[start_rc] != 0 and lab[start_rc] == lab[goal_rc]:
                lo = mid
            else:
                hi = mid - 1
        mask = region & (d >= vals[lo])
        path, _ = grid_astar(mask, start_rc, goal_rc)
        along = d[path[:, 0], path[:, 1]]
        low = np.flatnonzero(along == along.min())
        run_end = int(np.argmax(np.diff(np.append(low, low[-1] + 2)) > 1))  # the first run of lowest cells
        i = int(low[run_end // 2])  # ... at its middle (a corridor's middle, not its mouth)
        r, c = int(path[i, 0]), int(path[i, 1])
        return (r, c), self._width_px(r, c)

    def _width_px(self, r: int, c: int) -> float:
        """Passage width through cell (r, c), cells: the distance d1 from its centre to the nearest occupied
        square, plus the free run d2 of the ray cast straight away from that square's nearest point (exact
        ray–square entry), with d2 taken within [d1, d1 + 1]: an estimate for the refusal's message."""
        occ = np.pad(self.grid.occupied, 1, constant_values=True)  # the outside counts as occupied
        assert self.clearance_px is not None
        reach = int(math.ceil(float(self.clearance_px[r, c]))) + 4
        r0, c0 = max(r + 1 - reach, 0), max(c + 1 - reach, 0)
        rr, cc = np.nonzero(occ[r0 : r + 2 + reach, c0 : c + 2 + reach])
        rr = (rr + r0 - 1).astype(np.float64)
        cc = (cc + c0 - 1).astype(np.float64)
        px, py = np.full(cc.size, float(c)), np.full(rr.size, float(r))
        dist = _point_box(px, py, cc - 0.5, cc + 0.5, rr - 0.5, rr + 0.5)
        k = int(np.argmin(dist))
        d1 = float(dist[k])
        qx = float(np.clip(c, cc[k] - 0.5, cc[k] + 0.5))
        qy = float(np.clip(r, rr[k] - 0.5, rr[k] + 0.5))
        ux, uy = c - qx, r - qy
        norm = math.hypot(ux, uy)
        if norm == 0.0:
            return 0.0
        ux, uy = ux / norm, uy / norm
        with np.errstate(divide="ignore", invalid="ignore"):
            t_lo, t_hi = np.full(rr.size, -np.inf), np.full(rr.size, np.inf)
            for p, u, centre in ((float(c), ux, cc), (float(r), uy, rr)):
                if abs(u) < 1e-12:
                    outside = np.abs(centre - p) > 0.5
                    t_lo[outside], t_hi[outside] = np.inf, -np.inf
                    continue
                ta, tb = (centre - 0.5 - p) / u, (centre + 0.5 - p) / u
                t_lo = np.maximum(t_lo, np.minimum(ta, tb))
                t_hi = np.minimum(t_hi, np.maximum(ta, tb))
        hit = (t_lo <= t_hi) & (t_hi >= 0)
        d2 = float(np.min(np.maximum(t_lo[hit], 0.0))) if hit.any() else d1 + 1.0
        return d1 + min(max(d2, d1), d1 + 1.0)

    def _robot(self) -> str:
        return f"no path for a {self.robot_radius_m:.3g} m robot"

    def _where(self, r: int, c: int) -> str:
        x, y = self.grid.px_to_world(np.array([[float(c), float(r)]]))[0]
        return f"({x:.2f}, {y:.2f})"
