"""The planners behind ``--method``: one protocol, four implementations.

``skelunet`` and ``zhang-suen`` are the paper's one-shot-sampling roadmaps with a learned or a classic
skeleton; ``maprm`` is the medial-axis PRM; ``astar`` is 8-connected grid A* without corner cutting.
A planner is prepared once for a map (roadmaps are multi-query) and then answers any number of queries:
the daemon holds one for a whole flight and replans on it, the CLI plans one query, the benchmarks many.

Example
-------
>>> planner = make_planner("zhang-suen")                        # doctest: +SKIP
>>> timings_ms = planner.prepare(grid, roadmap_file=Path("rm.npz"))  # built and saved, or loaded
>>> result = planner.plan((10, 12), (50, 40))                     # (row, col) cells
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from companion.errors import InputError
from companion.maps.grid import OccupancyGrid
from companion.maps.regions import PATH_CONNECTIVITY, free_regions
from companion.roadmap.build import build_roadmap
from companion.roadmap.costs import check_clearance_weight
from companion.roadmap.cspace import RADIUS_TOL_PX, RobotSpace, check_radius_m
from companion.roadmap.graph import DEFAULT_K, Roadmap, check_query
from companion.roadmap.grid_astar import grid_astar
from companion.roadmap.maprm import DEFAULT_SAMPLES, build_maprm
from companion.roadmap.smoothing import shortcut_smooth
from companion.skeleton.classic import ZhangSuenSkeletonizer
from companion.skeleton.inference import DEFAULT_DEVICE, DEVICES
from companion.skeleton.skelunet import SkelUnetSkeletonizer

__all__ = [
    "Planner",
    "PlanResult",
    "PlannerOptions",
    "make_planner",
    "METHODS",
    "SkelUnetPlanner",
    "ZhangSuenPlanner",
    "MaprmPlanner",
    "GridAStarPlanner",
]


@dataclass(frozen=True, kw_only=True)
class PlannerOptions:
    """Options shared by the planners (each reads the ones it uses). The CLI's flags come from here."""

    k: int = field(default=DEFAULT_K, metadata={"help": "roadmap neighbours per vertex"})
    repair: bool = field(
        default=True, metadata={"help": "do not join broken roadmap components", "flag": "--no-repair"}
    )
    maprm_samples: int = field(default=DEFAULT_SAMPLES, metadata={"help": "maprm: uniform samples retracted"})
    seed: int = field(default=0, metadata={"help": "random seed (MAPRM sampling)"})
    smooth_clearance_px: float | None = field(
        default=None,
        metadata={"help": "also report a shortcut-smoothed path keeping this clearance (cells)"},
    )
    skelunet_model: Path | None = field(
        default=None,
        metadata={
            "help": "skelunet: an exported SkelUnet .onnx to use instead of the shipped model",
            "flag": "--model",
        },
    )
    skelunet_device: str = field(
        default=DEFAULT_DEVICE,
        metadata={
            "help": "skelunet: where the network runs (auto: CUDA if onnxruntime has it, else the CPU)",
            "flag": "--device",
            "choices": DEVICES,
        },
    )
    skelunet_threads: int = field(
        default=1,
        metadata={
            "help": "skelunet: onnxruntime's CPU threads for the network (two take ~0.6x its time on a "
            "1024² map; the rest of the build runs on one)",
            "flag": "--threads",
        },
    )
    robot_radius_m: float = field(
        default=0.0,
        metadata={
            "help": "plan for a disc of this radius, metres: no vertex, edge or step comes closer to an "
            "obstacle (0: a point robot, the paper's experiment)"
        },
    )
    clearance_weight: float = field(
        default=0.0,
        metadata={
            "help": "roadmap methods: trade length for clearance, minimising length x (1 + W / least "
            "clearance in cells); a larger W never gives a narrower path (0: the shortest path)",
            "metavar": "W",
        },
    )

    def __post_init__(self) -> None:
        object.__setattr__(self, "robot_radius_m", check_radius_m(self.robot_radius_m, "--robot-radius-m"))
        weight = check_clearance_weight(self.clearance_weight, "--clearance-weight")
        object.__setattr__(self, "clearance_weight", weight)
        if self.k < 1:
            raise InputError(f"k must be at least 1, got {self.k}")
        if self.maprm_samples < 1:
            raise InputError(f"maprm samples must be at least 1, got {self.maprm_samples}")
        if self.smooth_clearance_px is not None and self.smooth_clearance_px < 0:
            raise InputError(f"smoothing clearance must be >= 0, got {self.smooth_clearance_px}")
        if isinstance(self.skelunet_threads, bool) or not isinstance(self.skelunet_threads, int):
            raise InputError(f"threads must be a whole number, got {self.skelunet_threads!r}")
        if self.skelunet_threads < 1:
            raise InputError(f"threads must be at least 1, got {self.skelunet_threads}")
        if self.skelunet_device not in DEVICES:
            raise InputError(f"device must be one of {', '.join(DEVICES)}, got {self.skelunet_device!r}")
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


@runtime_checkable
class Planner(Protocol):
    """``prepare(grid)`` once per map, then ``plan(start_rc, goal_rc)`` for each query.

    Attributes
    ----------
    name : the ``--method`` name.
    method_id : what a saved roadmap records as its method: the name, or ``skelunet@model.onnx`` for a
        SkelUnet model other than the shipped one.
    roadmap : the roadmap :meth:`prepare` built or loaded; None for grid A* (and before ``prepare``).
    """

    name: str
    method_id: str
    roadmap: Roadmap | None

    def prepare(self, grid: OccupancyGrid, *, roadmap_file: Path | None = None) -> dict[str, float]:
        """Get ready to plan on ``grid``; returns the stage timings in ms.

        Every method plans in the configuration space of a disc of ``options.robot_radius_m``
        (:class:`~companion.roadmap.cspace.RobotSpace`): the roadmap, or A*'s grid, is the inflated map's.
        With ``roadmap_file``: load it if it exists and check it was built by this ``method_id`` for this
        very grid and radius (else InputError), or build the roadmap and save it there. Grid A* has no
        roadmap and ignores the file."""
        ...

    def plan(self, start_rc: tuple[int, int], goal_rc: tuple[int, int]) -> PlanResult:
        """The path between two cells (row, col); NoPathError when there is none, with the reason (for a
        disc: a start or goal too close to a wall, or the narrowest passage on the way and its width)."""
        ...


def _length(path_rc: np.ndarray) -> float:
    return float(np.hypot(*np.diff(path_rc, axis=0).T).sum()) if len(path_rc) > 1 else 0.0


class _RoadmapPlanner(ABC):
    """What the roadmap planners share: the roadmap file, queries and smoothing; subclasses build."""

    name: str

    def __init__(self, options: PlannerOptions) -> None:
        self.options = options
        self.method_id = self.name
        self.roadmap: Roadmap | None = None
        self.space: RobotSpace | None = None

    @abstractmethod
    def _build(self, grid: OccupancyGrid) -> Roadmap:
        """Build this method's roadmap on ``grid`` (the robot's configuration space)."""

    def prepare(self, grid: OccupancyGrid, *, roadmap_file: Path | None = None) -> dict[str, float]:
        t = time.perf_counter()
        self.space = space = RobotSpace(grid, self.options.robot_radius_m)  # the roadmap's free space
        t_cspace = {"cspace": (time.perf_counter() - t) * 1e3} if space.radius_px > 0 else {}
        if roadmap_file is not None and roadmap_file.exists():
            t = time.perf_counter()
            rm = Roadmap.load(roadmap_file)
            if rm.method != self.method_id:
                raise InputError(
                    f"roadmap {roadmap_file} was built with {rm.method!r}, not {self.method_id!r}"
                )
            radius = self.options.robot_radius_m
            if abs(rm.robot_radius_m - radius) > RADIUS_TOL_PX * grid.resolution_m:
                raise InputError(
                    f"roadmap {roadmap_file} was built for a robot radius of {rm.robot_radius_m:g} m, "
                    f"not {radius:g} m"
                )
            if rm.grid.shape != grid.shape or not np.array_equal(rm.grid.free, space.cgrid.free):
                raise InputError(f"roadmap {roadmap_file} was built for another map")
            self.roadmap = rm
            return {**t_cspace, "roadmap_load": (time.perf_counter() - t) * 1e3}
        rm = self._build(space.cgrid)
        rm.method = self.method_id
        rm.robot_radius_m = self.options.robot_radius_m
        rm.timings_ms = {**t_cspace, **rm.timings_ms}
        self.roadmap = rm
        if roadmap_file is not None:
            rm.save(roadmap_file)
        return dict(rm.timings_ms)

    def plan(self, start_rc: tuple[int, int], goal_rc: tuple[int, int]) -> PlanResult:
        if self.roadmap is None:
            raise RuntimeError("prepare(grid) must be called before plan()")
        rm = self.roadmap
        if self.space is not None:
            self.space.check_query(start_rc, goal_rc)  # a disc's own refusals, with the reason
        found = rm.query(start_rc, goal_rc, clearance_weight=self.options.clearance_weight)
        result = PlanResult(
            self.name, found.path_rc, found.length_px, dict(found.timings_ms), rm.vertex_count, rm.edge_count
        )
        _smooth(result, rm.grid.free, self.options)
        return result


class SkelUnetPlanner(_RoadmapPlanner):
    """The paper's roadmap on the learned skeleton (the shipped ONNX model or ``options.skelunet_model``)."""

    name = "skelunet"

    def __init__(self, options: PlannerOptions) -> None:
        super().__init__(options)
        model = options.skelunet_model
        if model is not None:
            self.method_id = f"skelunet@{model.name}"

    def _build(self, grid: OccupancyGrid) -> Roadmap:
        o = self.options
        skeletonizer = SkelUnetSkeletonizer(
            o.skelunet_model, device=o.skelunet_device, threads=o.skelunet_threads
        )
        return build_roadmap(grid, skeletonizer, k=o.k, repair=o.repair)


class ZhangSuenPlanner(_RoadmapPlanner):
    """The paper's roadmap on the classic Zhang-Suen skeleton (the network's training target)."""

    name = "zhang-suen"

    def _build(self, grid: OccupancyGrid) -> Roadmap:
        return build_roadmap(grid, ZhangSuenSkeletonizer(), k=self.options.k, repair=self.options.repair)


class MaprmPlanner(_RoadmapPlanner):
    """The medial-axis PRM baseline: ``options.maprm_samples`` samples drawn with ``options.seed``."""

    name = "maprm"

    def _build(self, grid: OccupancyGrid) -> Roadmap:
        o = self.options
        rng = np.random.default_rng(o.seed)
        return build_maprm(grid, n_samples=o.maprm_samples, rng=rng, k=o.k, repair=o.repair)


class GridAStarPlanner:
    """8-connected grid A*, octile heuristic, no corner cutting; no roadmap (``roadmap`` stays None)."""

    name = "astar"

    def __init__(self, options: PlannerOptions) -> None:
        self.options = options
        self.method_id = self.name
        self.roadmap: Roadmap | None = None
        self.grid: OccupancyGrid | None = None
        self.space: RobotSpace | None = None
        self._labels = np.zeros((0, 0), dtype=np.int32)

    def prepare(self, grid: OccupancyGrid, *, roadmap_file: Path | None = None) -> dict[str, float]:
        """Inflate the map for the robot's radius and label the free regions (a query across two fails at
        once); ``roadmap_file`` is ignored."""
        t = time.perf_counter()
        self.space = RobotSpace(grid, self.options.robot_radius_m)
        self.grid = self.space.cgrid  # A* searches the free space of the disc's centre
        self._labels, _ = free_regions(self.grid.free, connectivity=PATH_CONNECTIVITY)
        return {"cspace": (time.perf_counter() - t) * 1e3} if self.space.radius_px > 0 else {}

    def plan(self, start_rc: tuple[int, int], goal_rc: tuple[int, int]) -> PlanResult:
        if self.grid is None:
            raise RuntimeError("prepare(grid) must be called before plan()")
        t = time.perf_counter()
        if self.space is not None:
            self.space.check_query(start_rc, goal_rc)
        check_query(self.grid, self._labels, start_rc, goal_rc)
        path, length = grid_astar(self.grid.free, start_rc, goal_rc)
        timings = {"search": (time.perf_counter() - t) * 1e3}
        result = PlanResult(self.name, np.asarray(path, dtype=float), float(length), timings)
        _smooth(result, self.grid.free, self.options)
        return result


def _smooth(result: PlanResult, free: np.ndarray, options: PlannerOptions) -> None:
    if options.smooth_clearance_px is None:
        return
    t = time.perf_counter()
    result.smoothed_rc = shortcut_smooth(free, result.path_rc, min_clearance_px=options.smooth_clearance_px)
    result.smoothed_length_px = _length(result.smoothed_rc)
    result.timings_ms["smoothing"] = (time.perf_counter() - t) * 1e3


_PLANNERS: dict[str, type[SkelUnetPlanner | ZhangSuenPlanner | MaprmPlanner | GridAStarPlanner]] = {
    cls.name: cls for cls in (SkelUnetPlanner, ZhangSuenPlanner, GridAStarPlanner, MaprmPlanner)
}
METHODS: tuple[str, ...] = tuple(_PLANNERS)


def make_planner(method: str, options: PlannerOptions | None = None) -> Planner:
    """The planner behind ``--method`` (one of :data:`METHODS`), not yet prepared."""
    cls = _PLANNERS.get(method)
    if cls is None:
        raise InputError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    return cls(PlannerOptions() if options is None else options)
