"""The SkelUnet dataset: dungeon maps and their Zhang-Suen skeletons, stored compactly.

``make_dataset(out_dir, count=12500, seed=S)`` writes, all reproducible from ``seed``:

- ``dataset.npz``: bit-packed uint8 arrays ``train_maps``, ``train_targets`` (the paper's 80 %),
  ``test_maps``, ``test_targets`` (20 %), ``val_maps``, ``val_targets`` (a further set, disjoint seed
  stream, used to pick the best epoch so that the test split stays untouched), ``nav_maps`` (the 250
  unseen navigation maps), plus ``size_px``. Maps: 1 = obstacle. Targets: 1 = skeleton (scikit-image
  Zhang-Suen of the free space, ``companion.skeleton.classic.zhang_suen``).
- ``test/`` and ``nav/``: the held-out and navigation maps as PNGs (255 = obstacle) for
  ``skeleton eval`` and the navigation benchmark.
- ``dataset.json``: seed, counts and the generator parameters.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from companion.errors import InputError, MapFormatError
from companion.maps.dungeon import DungeonParams, generate_dungeons
from companion.maps.indoor import DEFAULT_MIX, SIZE_PX, generate_indoor_maps
from companion.skeleton.classic import zhang_suen

__all__ = [
    "DatasetSplits",
    "zhang_suen_targets",
    "make_dataset",
    "load_dataset",
    "split_counts",
    "derived_seed",
    "DATASET_FILE",
    "SOURCES",
]

DATASET_FILE = "dataset.npz"
SOURCES = ("dungeon", "indoor")
NAV_COUNT = 250
VAL_COUNT = 500
TEST_FRACTION = 0.2


@dataclass(frozen=True)
class DatasetSplits:
    """Unpacked splits: maps uint8 (N, S, S) 1 = obstacle; targets uint8 (N, S, S) 1 = skeleton."""

    train_maps: np.ndarray
    train_targets: np.ndarray
    val_maps: np.ndarray
    val_targets: np.ndarray
    test_maps: np.ndarray
    test_targets: np.ndarray
    nav_maps: np.ndarray
    meta: dict


def derived_seed(seed: int, stream: int) -> int:
    """An independent integer seed for sub-stream ``stream`` of ``seed`` (validation, navigation)."""
    return int(np.random.SeedSequence([int(seed), int(stream)]).generate_state(1)[0])


def split_counts(count: int) -> tuple[int, int]:
    """(train, test) for ``count`` maps, 80/20 as in the paper: 12,500 → (10,000, 2,500)."""
    if count < 2:
        raise InputError(f"count must be >= 2 to split train/test, got {count}")
    n_test = max(1, round(count * TEST_FRACTION))
    return count - n_test, n_test


def zhang_suen_targets(maps: np.ndarray, *, progress: bool = False, desc: str = "targets") -> np.ndarray:
    """Zhang-Suen skeletons of the free space of maps uint8 (N, H, W), 1 = obstacle → uint8 (N, H, W)."""
    maps = np.asarray(maps)
    if maps.ndim != 3:
        raise InputError(f"maps must have shape (N, H, W), got {maps.shape}")
    out = np.zeros(maps.shape, dtype=np.uint8)
    rows = range(len(maps))
    if progress:
        rows = tqdm(rows, desc=desc, unit="map")
    for i in rows:
        out[i] = zhang_suen(maps[i] == 0)
    return out


def _pack(a: np.ndarray) -> np.ndarray:
    return np.packbits(a.astype(bool), axis=-1)


def _unpack(a: np.ndarray, size_px: int) -> np.ndarray:
    return np.unpackbits(a, axis=-1, count=size_px).astype(np.uint8)


def _write_pngs(out_dir: Path, maps: np.ndarray, prefix: str, families: list[str] | None = None) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    for i, m in enumerate(maps):
        suffix = "" if families is None else f"_{families[i]}"
        cv2.imwrite(str(out_dir / f"{prefix}_{i:05d}{suffix}.png"), m.astype(np.uint8) * 255)


def make_dataset(
    out_dir: Path,
    *,
    count: int,
    seed: int,
    nav_count: int = NAV_COUNT,
    val_count: int = VAL_COUNT,
    params: DungeonParams | None = None,
    source: str = "dungeon",
    progress: bool = False,
) -> Path:
    """Generate the dataset (see module doc); returns the path of ``dataset.npz``.

    ``source`` ``"dungeon"`` (the paper's): the ``count`` maps come from ``generate_dungeons(count,
    seed=seed)``; ``"indoor"``: from ``companion.maps.indoor.generate_indoor_maps(count, seed=seed)``
    (half dungeons, half other indoor families; ``params`` does not apply), and the PNG names end in the
    map's family. The first 80 % train, the rest test. Validation and navigation maps come from derived
    seeds and exclude any map equal to a train/test map, so they are unseen.
    """
    if nav_count < 0 or val_count < 0:
        raise InputError(f"nav_count and val_count must be >= 0, got {nav_count}, {val_count}")
    if source not in SOURCES:
        raise InputError(f"unknown dataset source {source!r}; known: {', '.join(SOURCES)}")
    if source == "indoor" and params is not None:
        raise InputError("dungeon params do not apply to the indoor source")
    p = DungeonParams() if params is None else params
    size_px = p.size_px
    if source == "indoor":
        size_px = SIZE_PX

        def draw(n: int, s: int) -> tuple[np.ndarray, list[str]]:
            return generate_indoor_maps(n, seed=s)
    else:

        def draw(n: int, s: int) -> tuple[np.ndarray, list[str]]:
            return generate_dungeons(n, seed=s, params=p)[0], ["dungeon"] * n

    n_train, n_test = split_counts(count)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    maps, families = draw(count, seed)
    seen = {m.tobytes() for m in maps}

    def unseen(n: int, stream: int) -> tuple[np.ndarray, list[str]]:
        if n == 0:
            return np.zeros((0, size_px, size_px), dtype=np.uint8), []
        extra, extra_families = draw(2 * n + 16, derived_seed(seed, stream))
        keep, keep_families = [], []
        for m, family in zip(extra, extra_families, strict=True):
            key = m.tobytes()
            if key not in seen:
                seen.add(key)
                keep.append(m)
                keep_families.append(family)
            if len(keep) == n:
                break
        return np.stack(keep), keep_families

    val_maps, _ = unseen(val_count, 1)
    nav_maps, nav_families = unseen(nav_count, 2)
    targets = zhang_suen_targets(maps, progress=progress, desc="zhang-suen targets")
    val_targets = zhang_suen_targets(val_maps)
    meta = {
        "seed": int(seed),
        "count": int(count),
        "train": n_train,
        "test": n_test,
        "val": int(len(val_maps)),
        "nav": int(len(nav_maps)),
        "size_px": size_px,
        "target": "skimage.morphology.skeletonize(method='zhang') of the free space",
        "source": source,
    }
    if source == "dungeon":
        meta["generator"] = asdict(p)
    else:
        meta["mix"] = DEFAULT_MIX
        meta["families"] = {f: families.count(f) for f in DEFAULT_MIX}
    path = out_dir / DATASET_FILE
    np.savez_compressed(
        path,
        train_maps=_pack(maps[:n_train]),
        train_targets=_pack(targets[:n_train]),
        test_maps=_pack(maps[n_train:]),
        test_targets=_pack(targets[n_train:]),
        val_maps=_pack(val_maps),
        val_targets=_pack(val_targets),
        nav_maps=_pack(nav_maps),
        size_px=np.array(size_px),
    )
    tag = source == "indoor"  # indoor PNG names carry the family: test_00012_maze.png
    _write_pngs(out_dir / "test", maps[n_train:], "test", families[n_train:] if tag else None)
    _write_pngs(out_dir / "nav", nav_maps, "nav", nav_families if tag else None)
    (out_dir / "dataset.json").write_text(json.dumps(meta, indent=2))
    return path


def load_dataset(path: Path) -> DatasetSplits:
    """Load ``dataset.npz`` (or a folder holding it) into unpacked uint8 arrays."""
    path = Path(path)
    if path.is_dir():
        path = path / DATASET_FILE
    if not path.is_file():
        raise MapFormatError(f"no dataset at {path} (make one with `python -m companion dataset make`)")
    try:
        with np.load(path) as z:
            size = int(z["size_px"])
            arrays = {k: _unpack(z[k], size) for k in z.files if k != "size_px"}
    except (OSError, ValueError, KeyError) as exc:
        raise MapFormatError(f"corrupt dataset {path}: {exc}") from exc
    meta_path = path.parent / "dataset.json"
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    return DatasetSplits(meta=meta, **arrays)
