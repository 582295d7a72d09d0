"""Dungeon-map generator reproducing the paper's map distribution (shared/DESIGN.md, "The paper's data").

Per map: 2–8 rectangular rooms with sides of 16–30 cells centred on random seeds and clipped to the image;
consecutive rooms joined by L-shaped corridors 7–13 cells wide, each join present or not, so some maps have
several free regions. Output follows the paper: uint8, 1 = obstacle, 64×64 by default, 8 cells per metre.
"""

from __future__ import annotations

import csv
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np

__all__ = ["DungeonParams", "DungeonSpec", "generate_dungeon", "generate_dungeons", "write_dungeon_set"]


@dataclass(frozen=True)
class DungeonParams:
    """Distribution of the generated maps (all lengths in cells)."""

    size_px: int = 64
    rooms_min: int = 2
    rooms_max: int = 8
    room_side_min_px: int = 16
    room_side_max_px: int = 30
    corridor_width_min_px: int = 7
    corridor_width_max_px: int = 13
    join_probability: float = 0.8

    def __post_init__(self) -> None:
        if self.size_px < 8:
            raise ValueError(f"size_px must be at least 8, got {self.size_px}")
        if not 1 <= self.rooms_min <= self.rooms_max:
            raise ValueError(f"need 1 <= rooms_min <= rooms_max, got {self.rooms_min}, {self.rooms_max}")
        if not 1 <= self.room_side_min_px <= self.room_side_max_px:
            raise ValueError(f"bad room side range {self.room_side_min_px}..{self.room_side_max_px}")
        if not 1 <= self.corridor_width_min_px <= self.corridor_width_max_px:
            raise ValueError(
                f"bad corridor width range {self.corridor_width_min_px}..{self.corridor_width_max_px}"
            )
        if not 0.0 <= self.join_probability <= 1.0:
            raise ValueError(f"join_probability must lie in [0, 1], got {self.join_probability}")

    def scaled(self, size_px: int) -> DungeonParams:
        """The same distribution on a larger square map, lengths scaled by size_px / 64."""
        f = size_px / 64.0
        return DungeonParams(
            size_px=size_px,
            rooms_min=self.rooms_min,
            rooms_max=self.rooms_max,
            room_side_min_px=max(1, round(self.room_side_min_px * f)),
            room_side_max_px=max(1, round(self.room_side_max_px * f)),
            corridor_width_min_px=max(1, round(self.corridor_width_min_px * f)),
            corridor_width_max_px=max(1, round(self.corridor_width_max_px * f)),
            join_probability=self.join_probability,
        )


@dataclass(frozen=True)
class DungeonSpec:
    """What was drawn for one map: rooms as (row, col, height, width) centres/sides, corridors as joins."""

    rooms: tuple[tuple[int, int, int, int], ...]
    corridors: tuple[tuple[int, bool, bool], ...]  # (width_px, present, horizontal_first)


def _draw_rect(obstacle: np.ndarray, r0: int, c0: int, r1: int, c1: int) -> None:
    """Clear the half-open cell box [r0, r1) × [c0, c1), clipped to the image."""
    h, w = obstacle.shape
    r0, r1 = max(0, r0), min(h, r1)
    c0, c1 = max(0, c0), min(w, c1)
    if r0 < r1 and c0 < c1:
        obstacle[r0:r1, c0:c1] = 0


def generate_dungeon(
    rng: np.random.Generator, params: DungeonParams | None = None
) -> tuple[np.ndarray, DungeonSpec]:
    """Draw one dungeon map.

    Parameters
    ----------
    rng : numpy.random.Generator
        The only source of randomness.
    params : DungeonParams, optional
        The distribution; the paper's 64×64 one by default.

    Returns
    -------
    obstacle : ndarray of uint8, shape (size, size)
        1 = obstacle, 0 = free.
    spec : DungeonSpec
        The drawn rooms and corridors.
    """
    p = DungeonParams() if params is None else params
    n = p.size_px
    obstacle = np.ones((n, n), dtype=np.uint8)
    n_rooms = int(rng.integers(p.rooms_min, p.rooms_max + 1))
    rooms = []
    for _ in range(n_rooms):
        rc, cc = (int(v) for v in rng.integers(0, n, size=2))
        hh, ww = (int(v) for v in rng.integers(p.room_side_min_px, p.room_side_max_px + 1, size=2))
        _draw_rect(obstacle, rc - hh // 2, cc - ww // 2, rc - hh // 2 + hh, cc - ww // 2 + ww)
        rooms.append((rc, cc, hh, ww))
    corridors = []
    for (ra, ca, _, _), (rb, cb, _, _) in zip(rooms[:-1], rooms[1:], strict=True):
        width = int(rng.integers(p.corridor_width_min_px, p.corridor_width_max_px + 1))
        present = bool(rng.random() < p.join_probability)
        horizontal_first = bool(rng.random() < 0.5)
        corridors.append((width, present, horizontal_first))
        if not present:
            continue
        lo = width // 2
        hi = width - lo
        # The corner of the L: reached horizontally first (row of a, column of b) or vertically first.
        rk, ck = (ra, cb) if horizontal_first else (rb, ca)
        for (r0, c0), (r1, c1) in (((ra, ca), (rk, ck)), ((rk, ck), (rb, cb))):
            _draw_rect(obstacle, min(r0, r1) - lo, min(c0, c1) - lo, max(r0, r1) + hi, max(c0, c1) + hi)
    return obstacle, DungeonSpec(rooms=tuple(rooms), corridors=tuple(corridors))


def generate_dungeons(
    count: int, *, seed: int, params: DungeonParams | None = None, require_free: bool = True
) -> tuple[np.ndarray, list[DungeonSpec]]:
    """``count`` maps as a uint8 array (count, size, size), deterministic from ``seed``."""
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    p = DungeonParams() if params is None else params
    rng = np.random.default_rng(seed)
    maps = np.empty((count, p.size_px, p.size_px), dtype=np.uint8)
    specs: list[DungeonSpec] = []
    for i in range(count):
        while True:
            obstacle, spec = generate_dungeon(rng, p)
            if not require_free or (obstacle == 0).any():
                break
        maps[i] = obstacle
        specs.append(spec)
    return maps, specs


def write_dungeon_set(
    out_dir: Path, count: int, *, seed: int, params: DungeonParams | None = None, progress: bool = False
) -> list[Path]:
    """Write ``count`` maps as PNGs (255 = obstacle) plus ``maps.csv`` with each map's parameters."""
    p = DungeonParams() if params is None else params
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    maps, specs = generate_dungeons(count, seed=seed, params=p)
    paths = []
    rows = range(count)
    if progress:
        from tqdm import tqdm  # a progress bar only where asked for

        rows = tqdm(rows, desc="dungeons", unit="map")
    with open(out_dir / "maps.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(
            ["file", "seed", "index", "size_px", "n_rooms", "n_joins", "free_fraction", "rooms", "corridors"]
        )
        for i in rows:
            path = out_dir / f"dungeon_{i:05d}.png"
            cv2.imwrite(str(path), maps[i] * 255)
            paths.append(path)
            spec = specs[i]
            writer.writerow(
                [
                    path.name,
                    seed,
                    i,
                    p.size_px,
                    len(spec.rooms),
                    sum(c[1] for c in spec.corridors),
                    f"{float((maps[i] == 0).mean()):.4f}",
                    json.dumps(spec.rooms),
                    json.dumps(spec.corridors),
                ]
            )
    (out_dir / "params.json").write_text(json.dumps({"seed": seed, "count": count, **asdict(p)}, indent=2))
    return paths
