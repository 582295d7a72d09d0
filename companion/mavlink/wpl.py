"""QGroundControl's plain-text mission format, ``QGC WPL 110``, which QGroundControl and MAVProxy load.

One header line, then one tab-separated line per item: seq, current, frame, command, param1..4, latitude,
longitude, altitude, autocontinue. Item 0 is the home position, as in every file those tools write.

A mission's coordinates are ×1e7 integers on the wire. Readers turn the file's decimal degrees back into
integers in two ways: QGroundControl and :func:`read_wpl` round, MAVProxy truncates (``int(lat * 1e7)``).
So each coordinate is written as its integer plus a quarter unit away from zero, with 9 decimals: both
ways give back the mission's very integers.
"""

from __future__ import annotations

import math
from pathlib import Path

from companion.errors import InputError
from companion.mavlink.mission_items import MissionItem

__all__ = ["write_wpl", "read_wpl", "WPL_HEADER"]

WPL_HEADER = "QGC WPL 110"


def _coordinate(units_1e7: int) -> str:
    quarter = 0.25 if units_1e7 >= 0 else -0.25
    return f"{(units_1e7 + quarter) / 1e7:.9f}"


def _num(v: float) -> str:
    if math.isnan(v):
        return "nan"
    return f"{v:.8f}".rstrip("0").rstrip(".") if v != int(v) else str(int(v))


def write_wpl(path: str | Path, items: list[MissionItem]) -> None:
    """Write ``items`` (item 0 = home) as a QGC WPL 110 file."""
    lines = [WPL_HEADER]
    for it in items:
        fields = [
            str(it.seq), str(it.current), str(it.frame), str(it.command),
            _num(it.param1), _num(it.param2), _num(it.param3), _num(it.param4),
            _coordinate(it.x_int), _coordinate(it.y_int), f"{it.alt_m:.6f}", str(it.autocontinue),
        ]  # fmt: skip
        lines.append("\t".join(fields))
    Path(path).write_text("\n".join(lines) + "\n", encoding="ascii")


def read_wpl(path: str | Path) -> list[MissionItem]:
    """Read a QGC WPL 110 file; InputError naming the bad line."""
    try:
        text = Path(path).read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read mission file {path}: {exc}") from None
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines or lines[0].strip() != WPL_HEADER:
        raise InputError(f"{path}: not a '{WPL_HEADER}' mission file")
    items = []
    for i, ln in enumerate(lines[1:], start=2):
        f = ln.split()
        try:
            if len(f) != 12:
                raise ValueError(f"12 fields expected, got {len(f)}")
            items.append(
                MissionItem(
                    seq=int(f[0]),
                    current=int(f[1]),
                    frame=int(f[2]),
                    command=int(f[3]),
                    param1=float(f[4]),
                    param2=float(f[5]),
                    param3=float(f[6]),
                    param4=float(f[7]),
                    lat_deg=float(f[8]),
                    lon_deg=float(f[9]),
                    alt_m=float(f[10]),
                    autocontinue=int(f[11]),
                )  # fmt: skip
            )
        except ValueError as exc:
            raise InputError(f"{path}, line {i}: {exc}") from None
    return items
