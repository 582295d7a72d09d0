"""The planners behind ``--method``: one protocol, four implementations.

``skelunet`` and ``zhang-suen`` are the paper's one-shot-sampling roadmaps with a learned or a classic
skeleton; ``maprm`` is the medial-axis PRM; ``astar`` is 8-connected grid A* without corner cutting.
A planner is prepared once for a map (roadmaps are multi-query) and then answers queries.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from companion.errors import InputError
from companion.maps.grid import OccupancyGrid
from companion.roadmap.graph import DEFAULT_K, Roadmap, check_query, free_regions

__all__ = ["Planner", "PlanResult", "PlannerOptions", "make_planner", "METHODS"]

METHODS = ("skelunet", "zhang-suen", "astar", "maprm")


@dataclass(frozen=True)
class PlannerOptions:
    """Options shared by the planners."""

    k: int = DEFAULT_K
    repair: bool = True
    maprm_samples: int = 400
    seed: int = 0
    smooth_clearance_px: float | None = None
    skelunet_model: Path | None = None  # an exported SkelUnet .onnx for ``skelunet``; None: the shipped one

    def __post_init__(self) -> None:
        if self.k < 1:
            raise InputError(f"k must be at least 1, got {self.k}")
        if self.maprm_samples < 1:
            raise InputError(f"maprm samples must be at least 1, got {self.maprm_samples}")
        if self.smooth_clearance_px is not None and self.smooth_clearance_px < 0:
            raise InputError(f"smoothing clearance must be >= 0, got {self.smooth_clearance_px}")
        if self.skelunet_model is not None:
            object.__setattr__(self, "skelunet_model", Path(self.skelunet_model))  # a str works too
            if not self.skelunet_model.is_file():
                raise InputError(f"SkelUnet model not found: {self.skelunet_model}")


@dataclass
class PlanResult:
    """One query's answer. ``path_rc`` float (N, 2) cells (row, col); lengths in cells."""

    method: str
    path_rc: np.ndarray
    length_px: float
    timings_ms: dict[str, float] = field(default_factory=dict)
    vertices: int = 0
    edges: int = 0
    smoothed_rc: np.ndarray | None = None
    smoothed_length_px: float | None = None


class Planner(Protocol):
    """``prepare(grid)`` once, then ``plan(start_rc, goal_rc)`` for each query."""

    name: str

    def prepare(self, grid: OccupancyGrid) -> dict[str, float]: ...

    def plan(self, start_rc: tuple[int, int], goal_rc: tuple[int, int]) -> PlanResult: ...


def _length(path_rc: np.ndarray) -> float:
    return float(np.hypot(*np.diff(path_rc, axis=0).T).sum()) if len(path_rc) > 1 else 0.0


class RoadmapPlanner:
    """A skeleton roadmap (skelunet, zhang-suen) or MAPRM; ``roadmap`` is set by :meth:`prepare`."""

    def __init__(self, name: str, options: PlannerOptions) -> None:
        self.name = name
        self.options = options
        self.roadmap: Roadmap | None = None

    @property
    def method_id(self) -> str:
        """What a saved roadmap records as its method: the name, plus the model file for a SkelUnet
        model other than the shipped one (``skelunet@my_model.onnx``)."""
        model = self.options.skelunet_model
        return self.name if self.name != "skelunet" or model is None else f"skelunet@{model.name}"

    def prepare(self, grid: OccupancyGrid) -> dict[str, float]:
        from companion.roadmap.build import build_roadmap
        from companion.roadmap.maprm import build_maprm

        o = self.options
        if self.name == "maprm":
            self.roadmap = build_maprm(
                grid, n_samples=o.maprm_samples, rng=np.random.default_rng(o.seed), k=o.k, repair=o.repair
            )
        else:
            from companion.skeleton import Skeletonizer, get_skeletonizer
            from companion.skeleton.skelunet import SkelUnetSkeletonizer

            skeletonizer: Skeletonizer
            if self.name == "skelunet" and o.skelunet_model is not None:
                skeletonizer = SkelUnetSkeletonizer(o.skelunet_model)
            else:
                skeletonizer = get_skeletonizer(self.name)
            self.roadmap = build_roadmap(grid, skeletonizer, k=o.k, repair=o.repair)
            self.roadmap.method = self.method_id
        return dict(self.roadmap.timings_ms)

    def plan(self, start_rc: tuple[int, int], goal_rc: tuple[int, int]) -> PlanResult:
        if self.roadmap is None:
            raise RuntimeError("prepare(grid) must be called before plan()")
        rm = self.roadmap
        found = rm.query(start_rc, goal_rc)
        result = PlanResult(
            self.name, found.path_rc, found.length_px, dict(found.timings_ms), rm.vertex_count, rm.edge_count
        )
        _smooth(result, rm.grid.free, self.options)
        return result


class GridAStarPlanner:
    """8-connected grid A*, octile heuristic, no corner cutting."""

    name = "astar"

    def __init__(self, options: PlannerOptions) -> None:
        self.options = options
        self.grid: OccupancyGrid | None = None

    def prepare(self, grid: OccupancyGrid) -> dict[str, float]:
        self.grid = grid
        self._labels, _ = free_regions(grid.free)
        return {}

    def plan(self, start_rc: tuple[int, int], goal_rc: tuple[int, int]) -> PlanResult:
        from companion.roadmap.grid_astar import grid_astar

        if self.grid is None:
            raise RuntimeError("prepare(grid) must be called before plan()")
        t = time.perf_counter()
        check_query(self.grid, self._labels, start_rc, goal_rc)
        path, length = grid_astar(self.grid.free, start_rc, goal_rc)
        timings = {"search": (time.perf_counter() - t) * 1e3}
        result = PlanResult(self.name, np.asarray(path, dtype=float), float(length), timings)
        _smooth(result, self.grid.free, self.options)
        return result


def _smooth(result: PlanResult, free: np.ndarray, options: PlannerOptions) -> None:
    if options.smooth_clearance_px is None:
        return
    from companion.roadmap.smoothing import shortcut_smooth

    t = time.perf_counter()
    result.smoothed_rc = shortcut_smooth(free, result.path_rc, min_clearance_px=options.smooth_clearance_px)
    result.smoothed_length_px = _length(result.smoothed_rc)
    result.timings_ms["smoothing"] = (time.perf_counter() - t) * 1e3


def make_planner(method: str, options: PlannerOptions | None = None) -> Planner:
    """The planner behind ``--method``."""
    opts = PlannerOptions() if options is None else options
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    if method == "astar":
        return GridAStarPlanner(opts)
    return RoadmapPlanner(method, opts)
