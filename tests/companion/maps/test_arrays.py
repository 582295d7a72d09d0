"""unique_sorted against np.unique: the same distinct values in the same order, for any shape and dtype."""

from __future__ import annotations

import numpy as np

from companion.maps.arrays import unique_sorted


def test_unique_sorted_matches_np_unique() -> None:
    rng = np.random.default_rng(5)
    cases = [
        rng.integers(0, 10**9, 5000),
        rng.integers(-3, 4, (40, 7)),
        rng.random(300).round(2),
        np.array([np.inf, 1.0, np.inf, -np.inf]),
        np.zeros(0, dtype=np.int64),
        np.array([7]),
        np.array([True, False, True]),
    ]
    for a in cases:
        got = unique_sorted(a)
        want = np.unique(a)
        assert got.dtype == want.dtype and np.array_equal(got, want), a
