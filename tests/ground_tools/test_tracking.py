"""Cross-track error: hand-computed distances to a planned polyline, and a dense-sampling check."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ground_tools.tracking import cross_track_errors_m, tracking_error

PLAN = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]])


def test_distances_by_hand() -> None:
    flown = np.array(
        [
            [2.0, 1.0],  # above the first segment: 1
            [5.0, 1.0],  # right of the second: 1
            [6.0, -2.0],  # beyond the corner (4, 0): 2*sqrt2
            [4.0, 5.0],  # past the end (4, 3): 2
            [-3.0, -4.0],  # before the start: 5
            [4.0, 2.0],  # on the path: 0
        ]
    )
    e = cross_track_errors_m(PLAN, flown)
    np.testing.assert_allclose(e, [1.0, 1.0, 2 * math.sqrt(2), 2.0, 5.0, 0.0], atol=1e-12)
    rep = tracking_error(PLAN, flown)
    assert rep.max_m == 5.0
    assert rep.rms_m == pytest.approx(math.sqrt((1 + 1 + 8 + 4 + 25 + 0) / 6))
    assert rep.summary() == {"n_samples": 6, "rms_m": rep.rms_m, "max_m": 5.0}


def test_a_single_vertex_and_a_zero_length_segment() -> None:
    assert cross_track_errors_m(np.array([[1.0, 1.0]]), np.array([[4.0, 5.0]])).tolist() == [5.0]
    plan = np.array([[0.0, 0.0], [0.0, 0.0], [3.0, 0.0]])
    np.testing.assert_allclose(cross_track_errors_m(plan, np.array([[-1.0, 0.0], [1.0, 2.0]])), [1.0, 2.0])


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="planned_xy_m"):
        cross_track_errors_m(np.zeros((0, 2)), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="flown_xy_m point 0 is not finite"):
        cross_track_errors_m(PLAN, np.array([[np.inf, 0.0]]))
    with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
        cross_track_errors_m(PLAN, np.zeros((2, 3)))


def test_against_dense_sampling_of_the_polyline() -> None:
    rng = np.random.default_rng(11)
    plan = np.cumsum(rng.normal(size=(12, 2)), axis=0)
    flown = plan.mean(axis=0) + rng.normal(scale=3.0, size=(300, 2))
    exact = cross_track_errors_m(plan, flown)
    t = np.linspace(0, 1, 2001)[:, None]
    dense = np.vstack([a + t * (b - a) for a, b in zip(plan[:-1], plan[1:], strict=True)])
    sampled = np.hypot(*(flown[:, None, :] - dense[None]).transpose(2, 0, 1)).min(axis=1)
    spacing = np.hypot(*np.diff(plan, axis=0).T).max() / 2000
    assert np.all(exact <= sampled + 1e-12)
    assert np.all(sampled <= exact + spacing / 2 + 1e-12)
