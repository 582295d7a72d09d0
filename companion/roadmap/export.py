"""The roadmap as a graph other tools can read: a networkx graph, GraphML or node-link JSON.

Nodes are the roadmap's vertex indices, with ``row``, ``col`` (the cell) and ``x_m``, ``y_m`` (its centre in
the world frame, ROS map convention). Edges carry ``length_px``/``length_m`` (the Euclidean length the
roadmap's own A* weighs) and ``clearance_px``/``clearance_m``: the least distance transform over the cells
the edge's segment touches (the exact supercover of :mod:`companion.roadmap.collision`), where the distance
transform is each free cell centre's distance to the nearest cell centre that is not free, on the map as
drawn. The graph's attributes name the method, the robot radius the roadmap was built for and the grid.

``python -m companion roadmap --map FILE [--method M] [--robot-radius-m R] --export FILE.graphml|.json``
(:mod:`companion.cli_plan`) builds (or loads, with ``--roadmap``) the roadmap and writes it.

Example
-------
>>> g = roadmap_to_networkx(planner.roadmap, grid)                     # doctest: +SKIP
>>> networkx.astar_path_length(g, 0, 17, heuristic=euclidean(g), weight="length_px")  # doctest: +SKIP
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from companion.errors import InputError
from companion.maps.grid import OccupancyGrid
from companion.roadmap.costs import edge_clearance_px

if TYPE_CHECKING:  # the Roadmap calls this module: a type only, no import at run time
    import networkx as nx

    from companion.roadmap.graph import Roadmap

__all__ = ["roadmap_to_networkx", "euclidean", "write_graph", "EXPORT_FORMATS"]

EXPORT_FORMATS = (".graphml", ".json")


def roadmap_to_networkx(roadmap: Roadmap, grid: OccupancyGrid | None = None) -> nx.Graph:
    """The roadmap as an undirected ``networkx.Graph`` (module docstring for the attributes).

    Parameters
    ----------
    roadmap : Roadmap
    grid : OccupancyGrid, optional
        The map as drawn, for the clearances (same shape as the roadmap's grid). Default: the roadmap's own
        grid, which for a robot radius > 0 is its configuration space (clearances then measure to the
        inflated obstacles).
    """
    import networkx as nx  # here, not on the planner's import path

    g_map = roadmap.grid if grid is None else grid
    if g_map.shape != roadmap.grid.shape:
        raise InputError(f"the map is {g_map.shape}, the roadmap's grid {roadmap.grid.shape}")
    res = float(g_map.resolution_m)
    v = roadmap.vertices_rc
    xy_m = g_map.px_to_world(v[:, ::-1].astype(np.float64)) if len(v) else np.zeros((0, 2))
    graph = nx.Graph(
        method=roadmap.method,
        robot_radius_m=float(roadmap.robot_radius_m),
        resolution_m=res,
        origin_x_m=float(g_map.origin_m[0]),
        origin_y_m=float(g_map.origin_m[1]),
        height_px=int(g_map.shape[0]),
        width_px=int(g_map.shape[1]),
    )
    for i, ((r, c), (x, y)) in enumerate(zip(v.tolist(), xy_m.tolist(), strict=True)):
        graph.add_node(i, row=int(r), col=int(c), x_m=float(x), y_m=float(y))
    e = roadmap.edges
    if len(e):
        a, b = v[e[:, 0]], v[e[:, 1]]
        length_px = np.hypot(*(a - b).T.astype(np.float64))
        clear_px = edge_clearance_px(g_map.free, v, e)  # the same c(e) the clearance-weighted search uses
        for (i, j), lp, cp in zip(e.tolist(), length_px.tolist(), clear_px.tolist(), strict=True):
            graph.add_edge(
                int(i), int(j), length_px=lp, length_m=lp * res, clearance_px=cp, clearance_m=cp * res
            )
    return graph


def euclidean(graph: nx.Graph) -> Callable[[Any, Any], float]:
    """The straight-line distance (cells) between two nodes, an A* heuristic for ``weight="length_px"``."""

    def h(u: Any, v: Any) -> float:
        a, b = graph.nodes[u], graph.nodes[v]
        return float(np.hypot(a["row"] - b["row"], a["col"] - b["col"]))

    return h


def write_graph(graph: nx.Graph, path: str | Path) -> Path:
    """Write ``graph`` as GraphML (``.graphml``) or node-link JSON (``.json``); InputError otherwise."""
    import networkx as nx  # here, not on the planner's import path

    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in EXPORT_FORMATS:
        raise InputError(f"export file must end in {' or '.join(EXPORT_FORMATS)}, got {p.name!r}")
    try:
        if suffix == ".graphml":
            nx.write_graphml(graph, p)
        else:
            p.write_text(json.dumps(nx.node_link_data(graph, edges="edges")))
    except OSError as exc:
        raise InputError(f"cannot write {p}: {exc.strerror}") from None
    return p
