"""The seed paper's Figure 1 for a recorded flight: the map, the planned path (red), the flown trajectory
(blue), colliding footprints (green) and footprints within the near margin of the collision radius
(orange); axes in map-frame metres."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from companion.maps.grid import OccupancyGrid
from ground_tools.collision import CollisionReport

__all__ = ["plot_figure1", "map_extent_m"]


def map_extent_m(grid: OccupancyGrid) -> tuple[float, float, float, float]:
    """(left, right, bottom, top) of the map in map-frame metres, for ``imshow(extent=...)``."""
    rows, cols = grid.shape
    x0, y0 = grid.origin_m
    return (x0, x0 + cols * grid.resolution_m, y0, y0 + rows * grid.resolution_m)


def plot_figure1(
    grid: OccupancyGrid,
    out: str | Path,
    *,
    planned_xy_m: np.ndarray | None,
    flown_xy_m: np.ndarray | None,
    collisions: CollisionReport | None,
    title: str = "",
    dpi: int = 150,
) -> Path:
    """Write the figure as a PNG (or any format matplotlib knows from ``out``'s suffix).

    Parameters
    ----------
    grid : OccupancyGrid
        The map: free white, obstacles black, unknown grey.
    out : path
        The image file to write.
    planned_xy_m, flown_xy_m : ndarray, shape (N, 2), or None
        The planned path and the flown trajectory, map-frame metres.
    collisions : CollisionReport or None
        Footprint tests; a disc of ``radius_m`` is drawn at every colliding sample (green) and every
        near-collision sample (orange).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    shade = np.where(grid.free, 1.0, 0.0)
    if grid.unknown is not None:
        shade = np.where(np.asarray(grid.unknown) & ~grid.free, 0.6, shade)
    rows, cols = grid.shape
    width_in = 7.0
    height_in = max(3.0, min(12.0, width_in * rows / max(cols, 1) + 0.8))
    fig, ax = plt.subplots(figsize=(width_in, height_in))
    try:
        ax.imshow(
            shade,
            cmap="gray",
            vmin=0,
            vmax=1,
            extent=map_extent_m(grid),
            origin="upper",
            interpolation="nearest",
        )
        if collisions is not None and collisions.n_samples:
            for mask, colour, label in (
                (collisions.near, "orange", "near collision"),
                (collisions.collision, "green", "collision"),
            ):
                pts = collisions.samples_xy_m[mask]
                if len(pts):
                    discs = [Circle((float(x), float(y)), collisions.radius_m) for x, y in pts]
                    ax.add_collection(
                        PatchCollection(discs, facecolor=colour, edgecolor=colour, alpha=0.35, linewidth=0.5)
                    )
                    ax.plot([], [], "o", color=colour, alpha=0.6, label=f"{label} ({len(pts)} samples)")
        if planned_xy_m is not None and len(planned_xy_m):
            p = np.asarray(planned_xy_m, float)
            ax.plot(p[:, 0], p[:, 1], "-", color="red", linewidth=1.8, label="planned path")
            ax.plot(p[:, 0], p[:, 1], ".", color="red", markersize=4)
        if flown_xy_m is not None and len(flown_xy_m):
            f = np.asarray(flown_xy_m, float)
            ax.plot(f[:, 0], f[:, 1], "-", color="blue", linewidth=1.2, label="flown trajectory")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
        left, right, bottom, top = map_extent_m(grid)
        ax.set_xlim(left, right)
        ax.set_ylim(bottom, top)
        if title:
            ax.set_title(title, fontsize=9)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, fontsize=8, frameon=False)
        fig.tight_layout()
        path = Path(out)
        fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)
    return path
