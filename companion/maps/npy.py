"""Maps stored as NumPy ``.npy`` arrays: 2-D, bool or numeric, nonzero = obstacle (the paper's convention)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from companion.errors import MapFormatError
from companion.maps.grid import PAPER_RESOLUTION_M, OccupancyGrid
from companion.maps.image import check_map_file

__all__ = ["load_npy"]


def load_npy(
    path: str | Path,
    *,
    invert: bool = False,
    resolution_m: float = PAPER_RESOLUTION_M,
    origin_m: tuple[float, float] = (0.0, 0.0),
) -> OccupancyGrid:
    """Load a 2-D ``.npy`` obstacle array (bool or 0/1; nonzero = obstacle, or free with ``invert=True``).

    Row 0 of the array is row 0 (top) of the grid. Pickled (object) arrays are refused. Numeric arrays must
    be finite. Raises MapFormatError naming the file and what is wrong.
    """
    p = check_map_file(path)
    try:
        arr = np.load(p, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise MapFormatError(f"{p}: not a readable .npy array ({exc})") from exc
    if not isinstance(arr, np.ndarray):
        raise MapFormatError(f"{p}: holds {type(arr).__name__}, expected a single array")
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise MapFormatError(f"{p}: expected a non-empty 2-D array, got shape {arr.shape}")
    if arr.dtype != np.bool_ and not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise MapFormatError(f"{p}: expected a bool or numeric array, got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.floating) and not np.isfinite(arr).all():
        raise MapFormatError(f"{p}: array holds NaN or infinite values")
    obstacle = arr != 0
    if invert:
        obstacle = ~obstacle
    return OccupancyGrid(
        free=np.ascontiguousarray(~obstacle), resolution_m=float(resolution_m), origin_m=origin_m
    )
