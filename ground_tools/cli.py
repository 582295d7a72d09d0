"""``python -m ground_tools``: one entry point, subcommands registered by the modules that implement them.

Each module that adds subcommands has an ``add_commands(sub)`` that registers them on the argparse
subparsers with ``set_defaults(func=handler)``; ``handler(namespace)`` returns the exit code. List the
module in ``_command_modules``. Errors of the project's hierarchy become one line on stderr: exit 2 for bad
input (``InputError``, and any ``ValueError`` a handler lets through), exit 1 otherwise.

This module also holds the ``metrics`` subcommand:
``python -m ground_tools metrics --map FILE --path FILE.npy|.csv [--definition paper|barn] [--json]``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from companion.errors import EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_OK, InputError, run_command
from companion.maps.io import load_map
from ground_tools import analyze, benchmark, demo, live, record
from ground_tools.metrics import DEFINITIONS, navigation_metrics

__all__ = [
    "main",
    "build_parser",
    "MetricsConfig",
    "run_metrics",
    "load_path_file",
    "add_commands",
    "EXIT_OK",
    "EXIT_FAILURE",
    "EXIT_BAD_INPUT",
    "METRICS_SCHEMA",
]

#: ``schema`` of the ``metrics --json`` document (with ``version``).
METRICS_SCHEMA = "skelnav.ground.metrics"

_DEFINITION_HELP = {
    "paper": "the seed paper's Table 5 definitions over the path's vertices; tortuosity = chord / arc <= 1",
    "barn": "BARN's (Perille et al.) definitions over the path cells; tortuosity = arc / chord >= 1",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


# ---- metrics -------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class MetricsConfig:
    """One ``metrics`` run.

    Attributes
    ----------
    map_path
        Any map file ``companion.maps.io.load_map`` reads (PNG/BMP white = obstacle, ROS YAML, MovingAI
        ``.map``, ``.npy`` nonzero = obstacle); obstacle = not free, unknown included.
    path_file
        The path's cells as (x = column, y = row): ``.npy`` (N, 2) int or float, or ``.csv`` with two
        columns x,y, with or without a header line.
    definition
        ``paper`` or ``barn``.
    json_out
        Print one JSON document instead of a table.
    """

    map_path: Path
    path_file: Path
    definition: str = "paper"
    json_out: bool = False

    def __post_init__(self) -> None:
        if self.definition not in DEFINITIONS:
            raise InputError(f"definition must be one of {', '.join(DEFINITIONS)}, got {self.definition!r}")
        object.__setattr__(self, "map_path", Path(self.map_path))
        object.__setattr__(self, "path_file", Path(self.path_file))


def _default(name: str) -> Any:
    return next(f.default for f in fields(MetricsConfig) if f.name == name)


def _csv_points(path: Path) -> np.ndarray:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read path file {str(path)!r}: {exc}") from None
    rows: list[tuple[float, float]] = []
    first = True  # only the first non-blank, non-comment line may be a header
    for lineno, raw in enumerate(csv.reader(text.splitlines()), start=1):
        cells = [c.strip() for c in raw]
        if not any(cells) or cells[0].startswith("#"):
            continue
        was_first, first = first, False
        if len(cells) != 2:
            raise InputError(f"{path}:{lineno}: a path row needs two columns x,y, got {','.join(cells)!r}")
        try:
            rows.append((float(cells[0]), float(cells[1])))
        except ValueError:
            if not was_first:
                raise InputError(f"{path}:{lineno}: x,y must be numbers, got {','.join(cells)!r}") from None
    if not rows:
        raise InputError(f"path file {str(path)!r} holds no x,y rows")
    return np.array(rows, dtype=np.float64)


def load_path_file(path: str | Path) -> np.ndarray:
    """Read a path file: ``.npy`` (N, 2) numbers or ``.csv`` x,y rows; (x = column, y = row) image points.

    Returns
    -------
    ndarray, shape (N, 2)
        As stored (int or float); ``navigation_metrics`` checks that they are whole cells on the map.

    Raises
    ------
    InputError
        Missing or unreadable file, unknown extension, wrong shape, non-numeric values.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".csv":
        return _csv_points(p)
    if suffix != ".npy":
        raise InputError(f"path file {str(p)!r} must be .npy or .csv")
    try:
        arr = np.load(p, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(f"cannot read path file {str(p)!r}: {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise InputError(f"path file {str(p)!r} must hold an (N, 2) array of x,y, got shape {arr.shape}")
    if arr.dtype == np.bool_ or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise InputError(f"path file {str(p)!r} must hold integers or floats, got dtype {arr.dtype}")
    return arr


def _finite_or_none(x: float) -> float | None:
    return x if math.isfinite(x) else None


def run_metrics(cfg: MetricsConfig) -> int:
    """Load the map and the path, compute the metrics, print them; returns the exit code."""
    grid = load_map(cfg.map_path)
    path_xy = load_path_file(cfg.path_file)
    metrics = navigation_metrics(grid, path_xy, cfg.definition)
    if cfg.json_out:
        doc = {
            "schema": METRICS_SCHEMA,
            "version": 1,
            "definition": cfg.definition,
            "map": str(cfg.map_path),
            "path": str(cfg.path_file),
            "n_vertices": int(path_xy.shape[0]),
            "units": "cells",
            "metrics": {k: _finite_or_none(v) for k, v in metrics.items()},  # nan / inf -> null
        }
        print(json.dumps(doc, allow_nan=False))
        return EXIT_OK
    print(f"{cfg.definition}: {_DEFINITION_HELP[cfg.definition]}")
    print(f"{cfg.map_path} | {cfg.path_file} ({path_xy.shape[0]} points)")
    width = max(len(k) for k in metrics)
    for key, value in metrics.items():
        unit = "" if key.startswith("tortuosity") or key == "dispersion" else " cells"
        print(f"  {key:<{width}}  {value:.6g}{unit}")
    return EXIT_OK


def _metrics_handler(ns: argparse.Namespace) -> int:
    cfg = MetricsConfig(map_path=ns.map, path_file=ns.path, definition=ns.definition, json_out=ns.json)
    return run_metrics(cfg)


def add_commands(sub: Any) -> None:
    """Register ``metrics`` on argparse subparsers."""
    p = sub.add_parser(
        "metrics",
        help="the five navigation metrics of a path on a map",
        description="Navigation metrics of a path on a map (see docs/metrics.md). Lengths in cells.",
    )
    p.add_argument("--map", type=Path, required=True, help="map file (.png .bmp .yaml .map .npy)")
    p.add_argument(
        "--path", type=Path, required=True, help="path cells as X,Y = column,row: .npy (N, 2) or .csv x,y"
    )
    p.add_argument(
        "--definition",
        choices=DEFINITIONS,
        default=_default("definition"),
        help="; ".join(f"{k}: {v}" for k, v in _DEFINITION_HELP.items()) + " (default: %(default)s)",
    )
    p.add_argument(
        "--json", action="store_true", default=_default("json_out"), help="print one JSON document"
    )
    p.set_defaults(func=_metrics_handler)


# ---- entry point ---------------------------------------------------------------------------------------


def _command_modules() -> list[Callable[[Any], None]]:
    """Each module adds its subcommands; handlers are stored as ``func`` on the parsed namespace."""
    return [
        add_commands,
        record.add_commands,
        analyze.add_commands,
        live.add_commands,
        demo.add_commands,
        benchmark.add_commands,
    ]


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m ground_tools", description="SkelNav ground tools: judge flown paths.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in _command_modules():
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``), run the subcommand, return its exit code."""
    parser = build_parser()
    args = parser.parse_args(sys.argv[1:] if argv is None else list(argv))
    return run_command(args.func, args, bad_input=(InputError, ValueError))
