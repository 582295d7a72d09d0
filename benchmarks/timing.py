"""What the benchmark scripts share: one timer and one way to hand out their tables."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["emit", "median_ms"]


def median_ms(fn: Callable[[], object], repeats: int, warmup: int = 0) -> float:
    """Median wall time of ``fn()`` in milliseconds over ``repeats`` calls, after ``warmup`` untimed ones."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return float(np.median(times))


def emit(text: str, out: Path | None) -> None:
    """Print a benchmark's tables and, with ``--out``, write them to that file too."""
    print(text)
    if out is not None:
        out.write_text(text + "\n")
