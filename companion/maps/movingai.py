"""MovingAI grid benchmark files (Sturtevant): ``.map`` grids and ``.scen`` scenario lists.

``.map``: the header ``type octile`` / ``height H`` / ``width W`` / ``map`` (checked strictly, in that order),
then H rows of exactly W characters. Passable: ``.`` ``G`` ``S``; blocked: ``@`` ``O`` ``T`` ``W``; any
other character is an error. Row 0 of the file is row 0 (top) of the grid.

``.scen``: a first line ``version 1`` (or ``version 1.0``), then one tab-separated line per scenario:
bucket, map, width, height, start x, start y, goal x, goal y, optimal length, with x = column, y = row.
The optimal length is in cells, 8-connected, diagonal cost sqrt(2), no corner cutting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from companion.errors import MapFormatError
from companion.maps.grid import PAPER_RESOLUTION_M, OccupancyGrid
from companion.maps.image import check_map_file

__all__ = ["MovingAIScenario", "load_movingai_map", "load_scenarios", "PASSABLE_CHARS", "BLOCKED_CHARS"]

PASSABLE_CHARS = ".GS"
BLOCKED_CHARS = "@OTW"


@dataclass(frozen=True)
class MovingAIScenario:
    """One line of a ``.scen`` file; x = column, y = row, lengths in cells."""

    bucket: int
    map_name: str
    width: int
    height: int
    start_x: int
    start_y: int
    goal_x: int
    goal_y: int
    optimal_length: float

    @property
    def start_rc(self) -> tuple[int, int]:
        """Start as (row, col)."""
        return (self.start_y, self.start_x)

    @property
    def goal_rc(self) -> tuple[int, int]:
        """Goal as (row, col)."""
        return (self.goal_y, self.goal_x)


def _read_lines(path: str | Path) -> tuple[Path, list[str]]:
    p = check_map_file(path)
    try:
        text = p.read_text(encoding="ascii")
    except UnicodeDecodeError as exc:
        raise MapFormatError(f"{p}: not an ASCII text file (byte {exc.start})") from exc
    except OSError as exc:
        raise MapFormatError(f"{p}: cannot be read: {exc.strerror}") from exc
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise MapFormatError(f"{p}: holds only blank lines")
    return p, lines


def _header_int(lines: list[str], i: int, key: str, p: Path) -> int:
    parts = lines[i].split() if i < len(lines) else []
    if len(parts) != 2 or parts[0] != key or not parts[1].isdigit() or int(parts[1]) == 0:
        got = lines[i] if i < len(lines) else "end of file"
        raise MapFormatError(f"{p} line {i + 1}: expected '{key} <positive integer>', got {got!r}")
    return int(parts[1])


def load_movingai_map(
    path: str | Path,
    *,
    resolution_m: float = PAPER_RESOLUTION_M,
    origin_m: tuple[float, float] = (0.0, 0.0),
) -> OccupancyGrid:
    """Load a MovingAI ``.map`` file; MapFormatError names the file, the line and what is wrong.

    Returns an OccupancyGrid with ``free`` bool (H, W), row 0 = the first map row of the file.
    """
    p, lines = _read_lines(path)
    if lines[0].split() != ["type", "octile"]:
        raise MapFormatError(f"{p} line 1: expected 'type octile', got {lines[0]!r}")
    height = _header_int(lines, 1, "height", p)
    width = _header_int(lines, 2, "width", p)
    if len(lines) < 4 or lines[3].strip() != "map":
        got = lines[3] if len(lines) > 3 else "end of file"
        raise MapFormatError(f"{p} line 4: expected 'map', got {got!r}")
    rows = lines[4:]
    if len(rows) != height:
        raise MapFormatError(f"{p}: header says height {height} but {len(rows)} map rows follow")
    allowed = set(PASSABLE_CHARS + BLOCKED_CHARS)
    for r, row in enumerate(rows):
        if len(row) != width:
            raise MapFormatError(
                f"{p} line {r + 5}: map row has {len(row)} characters, header width is {width}"
            )
        bad = set(row) - allowed
        if bad:
            raise MapFormatError(
                f"{p} line {r + 5}: unknown terrain character(s) {''.join(sorted(bad))!r}; "
                f"expected passable {PASSABLE_CHARS!r} or blocked {BLOCKED_CHARS!r}"
            )
    chars = np.frombuffer("".join(rows).encode("ascii"), dtype=np.uint8).reshape(height, width)
    free = np.isin(chars, np.frombuffer(PASSABLE_CHARS.encode("ascii"), dtype=np.uint8))
    return OccupancyGrid(free=free, resolution_m=float(resolution_m), origin_m=origin_m)


def load_scenarios(path: str | Path) -> list[MovingAIScenario]:
    """Read a MovingAI ``.scen`` file into a list of :class:`MovingAIScenario`, in file order."""
    p, lines = _read_lines(path)
    head = lines[0].split()
    if len(head) != 2 or head[0] != "version" or head[1] not in ("1", "1.0"):
        raise MapFormatError(f"{p} line 1: expected 'version 1', got {lines[0]!r}")
    out: list[MovingAIScenario] = []
    for lineno, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        f = line.split("\t")
        if len(f) != 9:
            raise MapFormatError(f"{p} line {lineno}: expected 9 tab-separated fields, got {len(f)}")
        try:
            ints = [int(s) for s in (f[0], *f[2:8])]
            length = float(f[8])
        except ValueError as exc:
            raise MapFormatError(f"{p} line {lineno}: bad number ({exc})") from exc
        bucket, width, height, sx, sy, gx, gy = ints
        if not math.isfinite(length) or length < 0:
            raise MapFormatError(f"{p} line {lineno}: optimal length must be finite and >= 0, got {f[8]!r}")
        if width <= 0 or height <= 0:
            raise MapFormatError(f"{p} line {lineno}: bad map size {width}x{height}")
        for name, x, y in (("start", sx, sy), ("goal", gx, gy)):
            if not (0 <= x < width and 0 <= y < height):
                raise MapFormatError(
                    f"{p} line {lineno}: {name} {x},{y} lies outside the {width}x{height} map"
                )
        if not f[1]:
            raise MapFormatError(f"{p} line {lineno}: empty map name")
        out.append(MovingAIScenario(bucket, f[1], width, height, sx, sy, gx, gy, length))
    if not out:
        raise MapFormatError(f"{p}: no scenarios after the version line")
    return out
