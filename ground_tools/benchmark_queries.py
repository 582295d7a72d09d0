"""The benchmark's queries and paths: the :class:`Query` type, the query file reader, and the densification
of a path to the cells BARN's metrics average (docs/benchmark.md, "Queries" and "The two definitions")."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from companion.errors import InputError
from companion.maps.grid import OccupancyGrid

__all__ = ["Query", "densify_cells", "load_queries", "QUERY_FILE_COLUMNS"]

#: The columns a query file's header must name (any order).
QUERY_FILE_COLUMNS = ("map", "start_x", "start_y", "goal_x", "goal_y")


@dataclass(frozen=True)
class Query:
    """One start/goal pair on one map: cells (row, col); ``index`` counts the map's queries from 0."""

    map_name: str
    index: int
    start_rc: tuple[int, int]
    goal_rc: tuple[int, int]


# ---- densifying ------------------------------------------------------------------------------------------


def densify_cells(path_xy: np.ndarray) -> np.ndarray:
    """The cells an 8-connected digital polyline through the vertices visits (what BARN's metrics average).

    Each segment from vertex a to vertex b (whole cells) becomes ``n = max(|dx|, |dy|)`` steps; step k
    (0 … n) is the cell ``a + round((b - a) * k / n)``, rounding half away from zero (symmetric
    Bresenham), so consecutive cells are 8-neighbours and every vertex is a visited cell. A segment's first
    cell (the previous segment's last) is not repeated; a vertex repeated in the input is kept once.

    Parameters
    ----------
    path_xy : ndarray, shape (N, 2)
        Vertices as (x = column, y = row), whole numbers.

    Returns
    -------
    ndarray of int64, shape (M, 2)
        (x, y) cells, M >= 1 for N >= 1.
    """
    p = np.rint(np.asarray(path_xy, dtype=float).reshape(-1, 2)).astype(np.int64)
    if len(p) == 0:
        return p
    out = [p[:1]]
    for a, b in zip(p[:-1], p[1:], strict=True):
        d = b - a
        n = int(np.abs(d).max())
        if n == 0:
            continue
        k = np.arange(1, n + 1, dtype=np.int64)[:, None]
        num = d[None, :] * k  # exact: (b - a) * k / n, rounded half away from zero with integers
        step = np.sign(num) * ((2 * np.abs(num) + n) // (2 * n))
        out.append(a[None, :] + step)
    return np.concatenate(out, axis=0)


# ---- the query file --------------------------------------------------------------------------------------


def _int_field(value: str, where: str, name: str) -> int:
    try:
        f = float(value)
    except ValueError:
        raise InputError(f"{where}: {name} must be a whole number, got {value!r}") from None
    if not math.isfinite(f) or f != int(f):
        raise InputError(f"{where}: {name} must be a whole number, got {value!r}")
    return int(f)


def load_queries(path: Path, grids: dict[str, OccupancyGrid]) -> list[Query]:
    """Read a query CSV: a header naming ``map,start_x,start_y,goal_x,goal_y`` (any order, more columns
    ignored), then one query per line; X = column, Y = row. InputError naming the line for an unknown map,
    a non-integer or off-map point, or a point in an obstacle (a query across regions is kept: it counts
    as unreachable)."""
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read queries file {str(path)!r}: {exc}") from None
    lines = [(i, ln) for i, ln in enumerate(text.splitlines(), 1) if ln.strip() and not ln.startswith("#")]
    if not lines:
        raise InputError(f"queries file {path} is empty")
    header = [h.strip() for h in next(csv.reader([lines[0][1]]))]
    missing = [c for c in QUERY_FILE_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path}:{lines[0][0]}: the header must name {','.join(QUERY_FILE_COLUMNS)}; "
                         f"missing {','.join(missing)}")  # fmt: skip
    col = {c: header.index(c) for c in QUERY_FILE_COLUMNS}
    queries: list[Query] = []
    per_map: dict[str, int] = {}
    for lineno, raw in lines[1:]:
        cells = [c.strip() for c in next(csv.reader([raw]))]
        where = f"{path}:{lineno}"
        if len(cells) < len(header):
            raise InputError(f"{where}: expected {len(header)} columns, got {len(cells)}")
        name = cells[col["map"]]
        grid = grids.get(name)
        if grid is None:
            raise InputError(f"{where}: map {name!r} is not in the maps folder")
        pts = []
        for kind in ("start", "goal"):
            x = _int_field(cells[col[f"{kind}_x"]], where, f"{kind}_x")
            y = _int_field(cells[col[f"{kind}_y"]], where, f"{kind}_y")
            rows, cols = grid.shape
            if not (0 <= x < cols and 0 <= y < rows):
                raise InputError(f"{where}: {kind} X,Y = {x},{y} lies outside the {cols}x{rows} map {name}")
            if not grid.free[y, x]:
                raise InputError(f"{where}: {kind} X,Y = {x},{y} is not a free cell of {name}")
            pts.append((y, x))
        k = per_map.get(name, 0)
        per_map[name] = k + 1
        queries.append(Query(name, k, pts[0], pts[1]))
    if not queries:
        raise InputError(f"queries file {path} holds no queries")
    return queries
