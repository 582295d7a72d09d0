"""Array helpers shared by the planner's hot paths (numpy only)."""

from __future__ import annotations

import numpy as np

__all__ = ["unique_sorted"]


def unique_sorted(values: np.ndarray) -> np.ndarray:
    """``np.unique(values)`` of a NaN-free array, flattened: its distinct values in ascending order, by one
    sort.

    NumPy 2.4's ``np.unique`` without ``return_*`` flags takes a hash-table path that costs 10-60× a sort
    on the planner's arrays (168,000 distinct int64 edge keys of a 1024² roadmap: 86 ms against 1.4 ms;
    5,000: 0.65 against 0.05 ms). A NaN would be kept once per occurrence (NaN != NaN).
    """
    a = np.sort(np.asarray(values).reshape(-1))
    if a.size < 2:
        return a
    keep = np.empty(a.size, dtype=bool)
    keep[0] = True
    np.not_equal(a[1:], a[:-1], out=keep[1:])
    return a[keep]
