"""The roadmap as a networkx graph, GraphML and node-link JSON; networkx's A* agrees with the roadmap's."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import networkx as nx
import numpy as np
import pytest

from companion.cli import main
from companion.errors import InputError, NoPathError
from companion.maps.grid import OccupancyGrid
from companion.maps.io import load_map
from companion.roadmap.export import euclidean, roadmap_to_networkx, write_graph
from companion.roadmap.planners import PlannerOptions, make_planner
from tests.shared_data import SHARED_DATA

REPO = Path(__file__).resolve().parents[3]
DEFAULT_MAP = REPO / "companion" / "data" / "default_map.png"


def corridor() -> OccupancyGrid:
    """A straight corridor 5 cells wide, 30 long, walls all round."""
    free = np.zeros((9, 36), dtype=bool)
    free[2:7, 3:33] = True
    return OccupancyGrid(free=free, resolution_m=0.1, origin_m=(1.0, -2.0))


def test_nodes_and_edges_carry_cells_metres_lengths_and_clearances() -> None:
    grid = corridor()
    planner = make_planner("zhang-suen")
    planner.prepare(grid)
    rm = planner.roadmap
    assert rm is not None
    g = rm.to_networkx(grid)
    assert g.number_of_nodes() == rm.vertex_count and g.number_of_edges() == rm.edge_count
    assert g.graph["method"] == "zhang-suen" and g.graph["robot_radius_m"] == 0.0
    assert g.graph["resolution_m"] == 0.1 and (g.graph["height_px"], g.graph["width_px"]) == (9, 36)
    for i, (r, c) in enumerate(rm.vertices_rc.tolist()):
        n = g.nodes[i]
        assert (n["row"], n["col"]) == (r, c)
        # hand-computed: x = origin + (col + 0.5)·res, y = origin + (H − row − 0.5)·res
        assert n["x_m"] == pytest.approx(1.0 + (c + 0.5) * 0.1) and n["y_m"] == pytest.approx(
            -2.0 + (9 - r - 0.5) * 0.1
        )
    on_axis = 0
    for i, j, e in g.edges(data=True):
        a, b = g.nodes[i], g.nodes[j]
        assert e["length_px"] == pytest.approx(math.hypot(a["row"] - b["row"], a["col"] - b["col"]))
        assert e["length_m"] == pytest.approx(e["length_px"] * 0.1)
        assert e["clearance_m"] == pytest.approx(e["clearance_px"] * 0.1)
        if a["row"] == b["row"] == 4 and min(a["col"], b["col"]) >= 6 and max(a["col"], b["col"]) <= 29:
            assert e["clearance_px"] == 3.0  # the axis of a 5-wide corridor: 3 cell centres to the wall
            on_axis += 1
    assert on_axis > 0


def _maps() -> list[tuple[str, OccupancyGrid]]:
    return [
        ("default", load_map(DEFAULT_MAP)),
        ("den312d", load_map(SHARED_DATA / "movingai" / "den312d.map")),
        ("room-64-64-8", load_map(SHARED_DATA / "movingai" / "room-64-64-8.map")),
        ("warehouse", load_map(SHARED_DATA / "movingai" / "warehouse-10-20-10-2-1.map")),
        (
            "turtlebot3_world",
            load_map(SHARED_DATA / "ros_maps" / "turtlebot3_world" / "turtlebot3_world.yaml"),
        ),
    ]


@pytest.mark.parametrize(("method", "radius_cells"), [("zhang-suen", 0.0), ("skelunet", 0.0), ("maprm", 0.0),
                                                      ("zhang-suen", 1.5), ("maprm", 2.0)])  # fmt: skip
def test_networkx_astar_agrees_with_the_roadmaps_search(method: str, radius_cells: float) -> None:
    rng = np.random.default_rng(11)
    compared = refused = 0
    for _, grid in _maps():
        planner = make_planner(method, PlannerOptions(robot_radius_m=radius_cells * grid.resolution_m))
        planner.prepare(grid)
        rm = planner.roadmap
        assert rm is not None and rm.vertex_count > 1
        g = roadmap_to_networkx(rm, grid)
        h = euclidean(g)
        comp = rm.component_labels()
        for k in range(40):  # 30 pairs in one component, 10 anywhere (refused across components)
            s = int(rng.integers(0, rm.vertex_count))
            pool = np.flatnonzero(comp == comp[s]) if k < 30 else np.arange(rm.vertex_count)
            t = int(rng.choice(pool))
            try:
                ours = rm.search.path(s, t).length_px
            except NoPathError:
                with pytest.raises(nx.NetworkXNoPath):
                    nx.astar_path_length(g, s, t, heuristic=h, weight="length_px")
                refused += 1
                continue
            theirs = nx.astar_path_length(g, s, t, heuristic=h, weight="length_px")
            assert ours == pytest.approx(theirs, rel=1e-9, abs=1e-9), (method, s, t)
            assert rm._astar(s, t)[1] == pytest.approx(theirs, rel=1e-9, abs=1e-9)  # the pure-Python A* too
            compared += 1
    assert compared >= 150


def test_graphml_and_json_round_trip(tmp_path: Path) -> None:
    grid = corridor()
    planner = make_planner("maprm", PlannerOptions(robot_radius_m=0.15))
    planner.prepare(grid)
    assert planner.roadmap is not None
    g = planner.roadmap.to_networkx(grid)
    back_ml = nx.read_graphml(write_graph(g, tmp_path / "rm.graphml"), node_type=int)
    back_js = nx.node_link_graph(json.loads(write_graph(g, tmp_path / "rm.json").read_text()), edges="edges")
    for back in (back_ml, back_js):
        assert {k: v for k, v in back.graph.items() if not k.endswith("_default")} == g.graph  # GraphML's own
        assert dict(back.nodes(data=True)) == dict(g.nodes(data=True))
        assert {frozenset((u, v)): d for u, v, d in back.edges(data=True)} == {
            frozenset((u, v)): d for u, v, d in g.edges(data=True)
        }
    with pytest.raises(InputError, match=r"\.graphml or \.json"):
        write_graph(g, tmp_path / "rm.gexf")


def test_roadmap_command(tmp_path: Path, capsys) -> None:
    png = tmp_path / "c.png"
    cv2.imwrite(str(png), np.where(corridor().free, 0, 255).astype(np.uint8))
    out = tmp_path / "rm.graphml"
    argv = ["roadmap", "--map", str(png), "--method", "zhang-suen", "--robot-radius-m", "0.125", "--export"]
    assert main([*argv, str(out)]) == 0
    assert "zhang-suen: roadmap of" in capsys.readouterr().out
    g = nx.read_graphml(out)
    assert g.graph["robot_radius_m"] == 0.125 and g.number_of_nodes() > 0
    assert main([*argv, str(tmp_path / "rm.txt")]) == 2
    assert "--export must end in .graphml or .json" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # argparse: grid A* has no roadmap
        main(["roadmap", "--map", str(png), "--method", "astar", "--export", str(out)])
    assert exc.value.code == 2
