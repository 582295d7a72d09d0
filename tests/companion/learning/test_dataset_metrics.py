"""Dataset reproducibility and layout; pixel and topology metrics on hand-built cases."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from companion.errors import MapFormatError
from companion.learning.dataset import load_dataset, make_dataset, split_counts
from companion.learning.metrics import confusion_counts, pixel_scores, topology_agrees
from companion.skeleton.classic import zhang_suen


def test_split_is_the_papers() -> None:
    assert split_counts(12500) == (10000, 2500)


def test_dataset_reproducible_and_consistent(tmp_path: Path) -> None:
    a = load_dataset(make_dataset(tmp_path / "a", count=20, seed=5, nav_count=6, val_count=4))
    b = load_dataset(make_dataset(tmp_path / "b", count=20, seed=5, nav_count=6, val_count=4))
    c = load_dataset(make_dataset(tmp_path / "c", count=20, seed=6, nav_count=6, val_count=4))
    assert a.train_maps.shape == (16, 64, 64) and a.test_maps.shape == (4, 64, 64)
    assert a.val_maps.shape == (4, 64, 64) and a.nav_maps.shape == (6, 64, 64)
    for name in ("train_maps", "train_targets", "test_maps", "nav_maps", "val_maps"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.train_maps, c.train_maps)
    # Targets are the Zhang-Suen skeletons of the free space, inside it.
    for m, t in zip(a.test_maps, a.test_targets, strict=True):
        assert np.array_equal(t.astype(bool), zhang_suen(m == 0))
    # The navigation and validation maps are unseen.
    seen = {m.tobytes() for m in np.concatenate([a.train_maps, a.test_maps])}
    assert not any(m.tobytes() in seen for m in np.concatenate([a.nav_maps, a.val_maps]))
    assert len(list((tmp_path / "a" / "test").glob("*.png"))) == 4
    assert len(list((tmp_path / "a" / "nav").glob("*.png"))) == 6


def test_indoor_source(tmp_path: Path) -> None:
    """``source="indoor"``: the mixture of indoor families, with Zhang-Suen targets and the family in the
    PNG names; the paper's dungeon source stays the default."""
    from companion.errors import InputError
    from companion.maps.dungeon import DungeonParams
    from companion.maps.indoor import FAMILIES

    d = load_dataset(
        make_dataset(tmp_path / "i", count=40, seed=3, nav_count=5, val_count=4, source="indoor")
    )
    assert d.meta["source"] == "indoor" and sum(d.meta["families"].values()) == 40
    assert len([f for f, n in d.meta["families"].items() if n > 0]) >= 3
    for m, t in zip(d.train_maps, d.train_targets, strict=True):
        assert np.array_equal(t.astype(bool), zhang_suen(m == 0))
    names = sorted(p.stem for p in (tmp_path / "i" / "test").glob("*.png"))
    assert len(names) == 8 and all(n.split("_")[-1] in FAMILIES for n in names)
    assert (
        load_dataset(make_dataset(tmp_path / "d", count=4, seed=3, nav_count=0, val_count=0)).meta["source"]
        == "dungeon"
    )
    with pytest.raises(InputError, match="source"):
        make_dataset(tmp_path / "x", count=4, seed=3, source="castle")
    with pytest.raises(InputError, match="indoor"):
        make_dataset(tmp_path / "x", count=4, seed=3, source="indoor", params=DungeonParams(size_px=32))


def test_corrupt_dataset(tmp_path: Path) -> None:
    (tmp_path / "dataset.npz").write_bytes(b"not a zip")
    with pytest.raises(MapFormatError, match="corrupt dataset"):
        load_dataset(tmp_path)
    with pytest.raises(MapFormatError, match="no dataset"):
        load_dataset(tmp_path / "nowhere")


def test_pixel_scores_hand_computed() -> None:
    target = np.zeros((2, 4, 4), dtype=bool)
    target[0, 1, :] = True  # 4 skeleton cells
    target[1, 2, 1:3] = True  # 2
    prob = np.zeros((2, 4, 4))
    prob[0, 1, :3] = 0.9  # 3 TP, 1 FN
    prob[0, 3, 3] = 0.995  # 1 FP (also above 0.99)
    prob[1, 2, 1] = 0.6  # 1 TP, 1 FN
    counts = confusion_counts(prob >= 0.5, target)
    assert counts.tolist() == [[3, 1, 11, 1], [1, 0, 14, 1]]
    s = pixel_scores(prob, target, threshold=0.5)
    assert (s.tp, s.fp, s.tn, s.fn) == (2.0, 0.5, 12.5, 1.0)
    assert s.precision == pytest.approx(4 / 5) and s.recall == pytest.approx(4 / 6)
    assert s.f1 == pytest.approx(8 / 11)
    s99 = pixel_scores(prob, target, threshold=0.99)
    assert (s99.tp, s99.fp) == (0.0, 0.5) and s99.f1 == 0.0


def test_topology_agreement() -> None:
    free = np.zeros((7, 15), dtype=bool)
    free[1:6, 1:6] = True
    free[1:6, 8:14] = True  # two free regions
    target = np.zeros_like(free)
    target[3, 2:5] = True
    target[3, 9:13] = True
    assert topology_agrees(target, target, free)
    broken = target.copy()
    broken[3, 10] = False  # the second region's skeleton falls apart
    assert not topology_agrees(broken, target, free)
    missing = target.copy()
    missing[3, 9:13] = False  # a region without skeleton
    assert not topology_agrees(missing, target, free)
    moved = np.zeros_like(free)
    moved[2, 2:5] = True
    moved[4, 9:13] = True  # other cells, same component counts
    assert topology_agrees(moved, target, free)
