"""How much of the free space a roadmap serves: the medial-axis comparison of the paper's discussion.

A free cell is *covered* when some roadmap vertex lies within ``radius_m`` of it (Euclidean, between cell
centres) **and** the segment between the two centres touches no cell that is not free (the exact supercover
test, :func:`companion.roadmap.collision.segments_collide`). Coverage is the share of free cells covered.
The comparison: SkelUnet's one-shot-sampling roadmap against MAPRM with 100, 200 and 500 samples.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree
from tqdm import tqdm

from companion.errors import InputError
from companion.maps.arrays import unique_sorted
from companion.maps.grid import OccupancyGrid
from companion.roadmap.collision import segments_collide
from companion.roadmap.graph import Roadmap
from companion.roadmap.planners import PlannerOptions, make_planner

__all__ = ["roadmap_coverage", "coverage_table", "draw_roadmaps", "COVERAGE_COLUMNS", "MAPRM_SAMPLES"]

COVERAGE_COLUMNS = (
    "map", "roadmap", "samples", "vertices", "radius_m", "free_cells", "covered_cells", "coverage",
)  # fmt: skip
#: MAPRM sample counts compared with SkelUnet-OSS.
MAPRM_SAMPLES = (100, 200, 500)
_BATCH = 8  # candidate vertices tested per cell per round


def roadmap_coverage(free: np.ndarray, vertices_rc: np.ndarray, radius_cells: float) -> np.ndarray:
    """Bool (H, W): the free cells that see a vertex within ``radius_cells`` (module docstring).

    Parameters
    ----------
    free : ndarray of bool, shape (H, W)
    vertices_rc : ndarray of int, shape (V, 2)
        Roadmap vertices (row, col).
    radius_cells : float
        > 0, in cells.
    """
    free = np.asarray(free, dtype=bool)
    if not radius_cells > 0:
        raise InputError(f"the coverage radius must be > 0 cells, got {radius_cells!r}")
    covered = np.zeros(free.shape, dtype=bool)
    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    cells = np.argwhere(free)
    if len(v) == 0 or len(cells) == 0:
        return covered
    tree = cKDTree(v)
    # Vertices are distinct cells, so no more of them lie in range than lattice points in the disc:
    # asking for that many nearest neighbours finds every vertex in range, nearest first.
    r = int(np.floor(radius_cells))
    dr = np.arange(-r, r + 1)
    in_disc = int((np.hypot(dr[:, None], dr[None, :]) <= radius_cells + 1e-9).sum())
    k = len(v)
    _, idx = tree.query(cells, k=max(1, min(k, in_disc)), distance_upper_bound=radius_cells + 1e-9)
    idx = np.asarray(idx).reshape(len(cells), -1)
    blocked = ~free
    seen = np.zeros(len(cells), dtype=bool)
    for j0 in range(0, idx.shape[1], _BATCH):
        j1 = min(j0 + _BATCH, idx.shape[1])
        cand = idx[:, j0:j1]
        todo = (~seen)[:, None] & (cand < k)
        if not todo.any():
            break
        ci, cj = np.nonzero(todo)
        p0 = cells[ci][:, ::-1]
        p1 = v[cand[ci, cj]][:, ::-1]
        hit = segments_collide(blocked, p0, p1)
        seen[unique_sorted(ci[~hit])] = True
    covered[cells[seen, 0], cells[seen, 1]] = True
    return covered


def _roadmaps(grid: OccupancyGrid, seed: int) -> list[tuple[str, int | str, Roadmap]]:
    out: list[tuple[str, int | str, Roadmap]] = []
    p = make_planner("skelunet", PlannerOptions(seed=seed))
    p.prepare(grid)
    assert p.roadmap is not None
    out.append(("skelunet-oss", "", p.roadmap))
    for n in MAPRM_SAMPLES:
        q = make_planner("maprm", PlannerOptions(seed=seed, maprm_samples=n))
        q.prepare(grid)
        assert q.roadmap is not None
        out.append((f"maprm-{n}", n, q.roadmap))
    return out


def coverage_table(
    maps: Sequence[tuple[str, OccupancyGrid]],
    *,
    radii_m: Sequence[float] = (2.0,),
    seed: int = 0,
    progress: bool = False,
) -> list[dict[str, Any]]:
    """One row (:data:`COVERAGE_COLUMNS`) per map, roadmap (SkelUnet-OSS, MAPRM-100/200/500) and radius."""
    rows = []
    for name, grid in tqdm(maps, desc="coverage", unit="map", mininterval=0.5, disable=not progress):
        n_free = int(grid.free.sum())
        for label, samples, rm in _roadmaps(grid, seed):
            for radius_m in radii_m:
                cov = roadmap_coverage(grid.free, rm.vertices_rc, radius_m / grid.resolution_m)
                n_cov = int(cov.sum())
                rows.append({"map": name, "roadmap": label, "samples": samples, "vertices": rm.vertex_count,
                             "radius_m": radius_m, "free_cells": n_free, "covered_cells": n_cov,
                             "coverage": n_cov / n_free if n_free else ""})  # fmt: skip
    return rows


def draw_roadmaps(grid: OccupancyGrid, out_png: Path, *, seed: int = 0, title: str = "") -> None:
    """SkelUnet-OSS and MAPRM-500 roadmaps side by side on ``grid`` (vertices and edges), one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chosen = [r for r in _roadmaps(grid, seed) if r[0] in ("skelunet-oss", f"maprm-{MAPRM_SAMPLES[-1]}")]
    fig, axes = plt.subplots(1, len(chosen), figsize=(5 * len(chosen), 5), squeeze=False)
    for ax, (label, _, rm) in zip(axes[0], chosen, strict=True):
        ax.imshow(~grid.free, cmap="gray_r", interpolation="nearest")
        v = rm.vertices_rc
        for a, b in rm.edges:
            ax.plot([v[a, 1], v[b, 1]], [v[a, 0], v[b, 0]], color="tab:blue", lw=0.5, alpha=0.6)
        ax.plot(v[:, 1], v[:, 0], ".", color="tab:red", ms=3)
        ax.set_title(f"{label}: {rm.vertex_count} vertices, {rm.edge_count} edges", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out_png, dpi=100)
    plt.close(fig)
