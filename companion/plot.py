"""Figures like the paper's: map, skeleton, roadmap edges and path."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from companion.maps.grid import OccupancyGrid
from companion.roadmap.graph import Roadmap

__all__ = ["plot_plans"]


def _draw(
    ax,
    grid: OccupancyGrid,
    title: str,
    roadmap: Roadmap | None,
    path_rc: np.ndarray | None,
    smoothed_rc: np.ndarray | None,
    start_rc: tuple[int, int],
    goal_rc: tuple[int, int],
) -> None:
    from matplotlib.collections import LineCollection  # matplotlib (~0.1 s) loads only when a plot is drawn

    h, w = grid.shape
    ax.imshow(
        np.where(grid.free, 1.0, 0.15),
        cmap="gray",
        vmin=0,
        vmax=1,
        interpolation="nearest",
        extent=(-0.5, w - 0.5, h - 0.5, -0.5),
    )
    if roadmap is not None:
        v = roadmap.vertices_rc
        if roadmap.edges.size:
            segs = np.stack([v[roadmap.edges[:, 0]][:, ::-1], v[roadmap.edges[:, 1]][:, ::-1]], axis=1)
            ax.add_collection(LineCollection(list(segs), colors="tab:blue", linewidths=0.5, alpha=0.6))
        if roadmap.skeleton is not None:
            sk = np.argwhere(roadmap.skeleton)
            ax.plot(sk[:, 1], sk[:, 0], ".", color="tab:orange", markersize=2, label="skeleton")
        ax.plot(v[:, 1], v[:, 0], ".", color="tab:blue", markersize=1.5)
    if path_rc is not None and len(path_rc):
        ax.plot(path_rc[:, 1], path_rc[:, 0], "-", color="tab:red", linewidth=1.8, label="path")
    if smoothed_rc is not None and len(smoothed_rc):
        ax.plot(
            smoothed_rc[:, 1], smoothed_rc[:, 0], "--", color="tab:green", linewidth=1.2, label="smoothed"
        )
    ax.plot([start_rc[1]], [start_rc[0]], "o", color="lime", markeredgecolor="k", markersize=6, label="start")
    ax.plot([goal_rc[1]], [goal_rc[0]], "*", color="gold", markeredgecolor="k", markersize=10, label="goal")
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_title(title, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])


def plot_plans(
    out: str | Path,
    grid: OccupancyGrid,
    panels: Sequence[dict],
    start_rc: tuple[int, int],
    goal_rc: tuple[int, int],
) -> Path:
    """Write a PNG with one panel per entry of ``panels`` (keys: title, roadmap, path_rc, smoothed_rc)."""
    import matplotlib  # loaded only when a plot is drawn (~0.1 s); headless backend before pyplot

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(1, len(panels))
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 4.4), squeeze=False)
    for ax, panel in zip(axes[0], panels, strict=False):
        _draw(
            ax,
            grid,
            panel["title"],
            panel.get("roadmap"),
            panel.get("path_rc"),
            panel.get("smoothed_rc"),
            start_rc,
            goal_rc,
        )
    axes[0][0].legend(loc="lower left", fontsize=6, framealpha=0.8)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out
