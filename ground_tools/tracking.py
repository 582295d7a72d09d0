"""Tracking error of a flight: how far each flown sample is from the planned polyline.

The cross-track error of a sample is its exact distance to the nearest point of the planned path (the
minimum over the path's segments of the point-to-segment distance), so it does not depend on where the
samples fall along the path. Units are whatever the inputs share; the names assume metres in the map
frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.errors import InputError

__all__ = ["TrackingReport", "cross_track_errors_m", "tracking_error", "as_points_xy"]

# Largest (samples x segments) block evaluated at once.
_MAX_BLOCK = 2_000_000


def as_points_xy(points: np.ndarray, what: str) -> np.ndarray:
    """``points`` as a float (N, 2) array, N >= 1, all finite; InputError naming ``what`` otherwise."""
    arr = np.asarray(points)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise InputError(f"{what} must have shape (N, 2) with N >= 1, got shape {arr.shape}")
    if arr.dtype == np.bool_ or not np.issubdtype(arr.dtype, np.number):
        raise InputError(f"{what} must be numeric, got dtype {arr.dtype}")
    arr = arr.astype(np.float64)
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"{what} point {i} is not finite: {arr[i, 0]!r},{arr[i, 1]!r}")
    return arr


def cross_track_errors_m(planned_xy_m: np.ndarray, flown_xy_m: np.ndarray) -> np.ndarray:
    """Distance from each flown sample to the planned polyline.

    Parameters
    ----------
    planned_xy_m : array_like, shape (S, 2)
        The planned path's vertices, world (x, y) metres; a single vertex is a point.
    flown_xy_m : array_like, shape (M, 2)
        The flown positions, same frame.

    Returns
    -------
    ndarray of float, shape (M,)
        Metres, >= 0.

    Raises
    ------
    InputError
        (a ``ValueError``) for arrays of the wrong shape or with non-finite points.
    """
    plan = as_points_xy(planned_xy_m, "planned_xy_m")
    flown = as_points_xy(flown_xy_m, "flown_xy_m")
    if plan.shape[0] == 1:
        return np.hypot(flown[:, 0] - plan[0, 0], flown[:, 1] - plan[0, 1])
    a = plan[:-1]  # (S-1, 2) segment starts
    ab = plan[1:] - a
    len2 = np.einsum("ij,ij->i", ab, ab)
    inv_len2 = np.divide(1.0, len2, out=np.zeros_like(len2), where=len2 > 0)  # a zero-length segment: t = 0
    out = np.empty(flown.shape[0])
    chunk = max(1, _MAX_BLOCK // a.shape[0])
    for s in range(0, flown.shape[0], chunk):
        ap = flown[s : s + chunk, None, :] - a[None, :, :]  # (m, S-1, 2)
        t = np.clip(np.einsum("msk,sk->ms", ap, ab) * inv_len2, 0.0, 1.0)
        d = ap - t[..., None] * ab[None, :, :]
        out[s : s + chunk] = np.sqrt(np.min(d[..., 0] ** 2 + d[..., 1] ** 2, axis=1))
    return out


@dataclass(frozen=True, eq=False)
class TrackingReport:
    """Cross-track errors of a flight and their summary.

    Attributes
    ----------
    errors_m : ndarray of float, shape (M,)
        Per flown sample, the distance to the planned polyline.
    rms_m, max_m : float
        Root mean square and maximum of ``errors_m``.
    """

    errors_m: np.ndarray
    rms_m: float
    max_m: float

    @property
    def n_samples(self) -> int:
        return int(self.errors_m.size)

    def summary(self) -> dict[str, float | int]:
        return {"n_samples": self.n_samples, "rms_m": self.rms_m, "max_m": self.max_m}


def tracking_error(planned_xy_m: np.ndarray, flown_xy_m: np.ndarray) -> TrackingReport:
    """Cross-track error of every flown sample, with its RMS and maximum (see ``cross_track_errors_m``)."""
    e = cross_track_errors_m(planned_xy_m, flown_xy_m)
    return TrackingReport(errors_m=e, rms_m=float(np.sqrt(np.mean(e * e))), max_m=float(e.max()))
