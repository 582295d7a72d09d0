"""The shipped SkelUnet, run by onnxruntime only: a quality gate on fresh maps, any size, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from companion.errors import InputError, ModelError
from companion.learning.dataset import zhang_suen_targets
from companion.learning.metrics import pixel_scores
from companion.maps.dungeon import DungeonParams, generate_dungeons
from companion.skeleton.arch import get_arch
from companion.skeleton.base import get_skeletonizer
from companion.skeleton.inference import OnnxSkelUnet
from companion.skeleton.skelunet import DEFAULT_MODEL_PATH, MODELS_DIR, SkelUnetSkeletonizer

# A seed no dataset of configs/skelunet.toml uses: these maps are fresh.
GATE_SEED = 424242


@pytest.fixture(scope="module")
def runner() -> OnnxSkelUnet:
    return OnnxSkelUnet(DEFAULT_MODEL_PATH)


@pytest.fixture(scope="module")
def gate_dungeons() -> tuple[np.ndarray, np.ndarray]:
    """200 fresh dungeons and their Zhang-Suen targets, shared by the quality gates."""
    maps, _ = generate_dungeons(200, seed=GATE_SEED)
    return maps, zhang_suen_targets(maps)


def _f1(model: OnnxSkelUnet, maps: np.ndarray, targets: np.ndarray) -> float:
    """Raw network F1 at 0.5 over free cells, as ``skeleton eval`` scores it."""
    return pixel_scores(model.probability_batch(maps) * (maps == 0), targets, threshold=0.5).f1


def test_shipped_model_and_card() -> None:
    card = json.loads((MODELS_DIR / "model_card.json").read_text())
    for entry in card["models"]:
        path = MODELS_DIR / entry["file"]
        assert path.is_file() and path.stat().st_size < 1_000_000
        assert entry["n_parameters"] == get_arch(entry["arch"]).n_parameters
    assert card["models"][0]["file"] == DEFAULT_MODEL_PATH.name


def test_quality_gate_f1_on_200_fresh_maps(runner: OnnxSkelUnet, gate_dungeons) -> None:
    assert _f1(runner, *gate_dungeons) >= 0.90


def test_paper_size_model_matches_the_paper_on_200_fresh_maps(gate_dungeons) -> None:
    """The shipped 1,462-parameter model at least matches the paper's F1 0.8792 (held-out 0.8890; these
    200 maps 0.8957, other seeds 0.891-0.898; the previous stage-5 weights scored 0.8763 here)."""
    paper = OnnxSkelUnet(MODELS_DIR / "skelunet-paper.onnx")
    assert paper.arch.name == "skelunet-paper"
    assert _f1(paper, *gate_dungeons) >= 0.8792


def test_indoor_model_quality_gate_on_200_fresh_indoor_maps(runner: OnnxSkelUnet, gate_dungeons) -> None:
    """The shipped indoor model on fresh maps of the indoor mixture: F1 >= 0.80 (held-out 0.84), far
    above the default model there (0.60), and still >= 0.90 on fresh dungeons."""
    from companion.maps.indoor import generate_indoor_maps

    indoor = OnnxSkelUnet(MODELS_DIR / "skelunet-indoor.onnx")
    maps, _ = generate_indoor_maps(200, seed=GATE_SEED)
    targets = zhang_suen_targets(maps)
    f1, default_f1 = _f1(indoor, maps, targets), _f1(runner, maps, targets)
    assert f1 >= 0.80 and f1 > default_f1 + 0.15, (f1, default_f1)
    assert _f1(indoor, *gate_dungeons) >= 0.90


def test_skeletonizer_registered_and_inside_free_space() -> None:
    skel = get_skeletonizer("skelunet")
    assert skel.name == "skelunet"
    maps, _ = generate_dungeons(3, seed=GATE_SEED + 1)
    for m in maps:
        out = skel.skeletonize(m == 0)
        assert out.dtype == np.bool_ and out.shape == m.shape
        assert not (out & (m == 1)).any()


@pytest.mark.parametrize("shape", [(64, 64), (61, 57), (100, 37), (256, 256)])
def test_any_map_size(shape: tuple[int, int]) -> None:
    side = max(shape)
    maps, _ = generate_dungeons(1, seed=GATE_SEED + 2, params=DungeonParams().scaled(side))
    free = maps[0][: shape[0], : shape[1]] == 0
    if not free.any():
        free[0, 0] = True
    out = SkelUnetSkeletonizer().skeletonize(free)
    assert out.shape == shape and not (out & ~free).any()


def test_bad_maps_get_clear_errors() -> None:
    skel = SkelUnetSkeletonizer()
    with pytest.raises(InputError, match="binary"):
        skel.skeletonize(np.full((64, 64), 0.5))
    with pytest.raises(InputError, match="non-empty 2-D"):
        skel.skeletonize(np.zeros((0, 64), dtype=bool))
    with pytest.raises(InputError, match="no free space"):
        skel.skeletonize(np.zeros((64, 64), dtype=bool))
    with pytest.raises(InputError, match="threshold"):
        SkelUnetSkeletonizer(threshold=1.5)


def test_corrupt_or_missing_weights(tmp_path: Path) -> None:
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(DEFAULT_MODEL_PATH.read_bytes()[:1000])
    with pytest.raises(ModelError, match="cannot load model"):
        OnnxSkelUnet(bad)
    with pytest.raises(ModelError, match="not found"):
        SkelUnetSkeletonizer(tmp_path / "missing.onnx")


def test_runtime_does_not_import_torch() -> None:
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from companion.skeleton import get_skeletonizer\n"
        "free = np.zeros((64, 64), bool); free[10:50, 20:30] = True\n"
        "assert get_skeletonizer('skelunet').skeletonize(free).any()\n"
        "assert 'torch' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_join_fragments_hand_built() -> None:
    from companion.skeleton.join import join_fragments

    free = np.zeros((9, 20), dtype=bool)
    free[1:8, 1:12] = True  # region A
    free[1:8, 14:19] = True  # region B, no skeleton predicted
    prob = np.zeros(free.shape)
    prob[4, 2:11] = 0.9
    prob[4, 6] = 0.3  # a dip below the threshold splits A's ridge
    prob[2, 16] = 0.4  # B's most probable cell
    skel = (prob >= 0.5) & free
    skel[1, 1] = True  # a one-cell speck
    out = join_fragments(skel, prob, free)
    assert out[4, 2:11].all()  # the gap is bridged along the ridge, the speck dropped
    assert not out[1, 1] and out[2, 16]
    assert int(out[:, :13].sum()) == 9 and int(out[:, 13:].sum()) == 1


@pytest.mark.parametrize("gap", ["between two loose ends", "from a loop far from any end"])
def test_join_fragments_without_a_ridge(gap: str) -> None:
    """Pieces with no probability at all between them are still joined (the later, wider passes)."""
    import cv2

    from companion.skeleton.join import join_fragments

    free = np.zeros((32, 32), dtype=bool)
    free[1:31, 1:31] = True
    prob = np.zeros(free.shape)
    prob[5, 2:11] = 0.9
    if gap == "between two loose ends":
        prob[5, 15:29] = 0.9  # 5 cells of prob 0 between the two ends
    else:
        prob[16:27, 16] = prob[16:27, 26] = prob[16, 16:27] = prob[26, 16:27] = 0.9  # no ends, 11+ cells away
    skel = prob >= 0.5
    out = join_fragments(skel, prob, free)
    assert (out & skel).sum() == skel.sum()  # nothing of the prediction is lost
    assert cv2.connectedComponents(out.view(np.uint8), connectivity=8)[0] - 1 == 1
    assert out.sum() - skel.sum() <= 15  # a short link, not a flood


def test_join_fragments_across_a_long_gap() -> None:
    """Two pieces 200 cells apart along a corridor with no probability between them: the passes grow
    past the dilation radius to boxes around the minor piece, and the link is the straight corridor."""
    import cv2

    from companion.skeleton.join import join_fragments

    free = np.zeros((7, 240), dtype=bool)
    free[1:6, 1:239] = True
    prob = np.zeros(free.shape)
    prob[3, 2:20] = 0.9
    prob[3, 220:238] = 0.9
    skel = prob >= 0.5
    out = join_fragments(skel, prob, free)
    assert (out & skel).sum() == skel.sum()
    assert cv2.connectedComponents(out.view(np.uint8), connectivity=8)[0] - 1 == 1
    assert out[3, 2:238].all() and out.sum() == 236  # the cheapest link: straight along row 3


def test_regions_wider_than_the_training_maps_get_zhang_suen() -> None:
    """A hall wider than any training room is outside the network's range: that region gets Zhang-Suen,
    the other regions keep the network's skeleton."""
    from companion.skeleton.classic import zhang_suen

    maps, _ = generate_dungeons(1, seed=GATE_SEED + 3)
    skel = SkelUnetSkeletonizer()
    # The range comes from the export's metadata: the widest free space of the training maps.
    assert skel.max_wall_distance_cells == skel.runner.meta["max_wall_distance_cells"] == 25
    side = 2 * skel.max_wall_distance_cells + 20
    obstacle = np.ones((side + 2, 64 + side + 3), dtype=np.uint8)
    obstacle[1 : side + 1, 66 : 66 + side] = 0  # the hall, walled off from the dungeon
    obstacle[:64, :64] = maps[0]
    free = obstacle == 0
    out = skel.skeletonize(free)
    assert skel.fallback_regions == 1
    hall = np.zeros_like(free)
    hall[:, 65:] = True
    assert np.array_equal(out[hall], zhang_suen(free & hall)[hall])
    alone = skel.skeletonize(maps[0] == 0)  # the dungeon on its own: within range, the network's skeleton
    assert skel.fallback_regions == 0
    # Beside the hall the network sees a little more context near the shared wall, nothing else changes.
    assert (out[:64, :64] & alone).sum() >= 0.9 * (out[:64, :64] | alone).sum()


def test_validity_range_overrides(tmp_path: Path) -> None:
    """An explicit range wins over the model's; None turns the check off; a model exported without a
    recorded range gets no check; a range that is not a cell count is refused."""
    import onnx

    free = np.zeros((80, 80), dtype=bool)
    free[1:-1, 1:-1] = True  # one hall, 39 cells from the walls at its centre
    assert SkelUnetSkeletonizer(max_wall_distance_cells=40).skeletonize(free).any()
    for limit in (38, 39, 40):
        s = SkelUnetSkeletonizer(max_wall_distance_cells=limit)
        s.skeletonize(free)
        assert s.fallback_regions == int(limit < 39), limit
    off = SkelUnetSkeletonizer(max_wall_distance_cells=None)
    off.skeletonize(free)
    assert off.fallback_regions == 0
    graph = onnx.load(str(DEFAULT_MODEL_PATH))
    entry = next(p for p in graph.metadata_props if p.key == "skelunet")
    meta = json.loads(entry.value)
    for key in ("max_wall_distance_cells", "min_region_width_cells", "max_wall_share"):
        del meta[key]
    entry.value = json.dumps(meta)
    bare = tmp_path / "bare.onnx"
    onnx.save(graph, str(bare))
    unknown = SkelUnetSkeletonizer(bare)
    unknown.skeletonize(free)
    assert unknown.max_wall_distance_cells is None and unknown.fallback_regions == 0
    assert unknown.min_region_width_cells is None and unknown.max_wall_share is None
    for key, bad in (
        ("max_wall_distance_cells", "wide"),
        ("max_wall_distance_cells", -1),
        ("max_wall_distance_cells", True),
        ("min_region_width_cells", 2.5),
        ("max_wall_share", -0.1),
        ("max_wall_share", "half"),
    ):
        with pytest.raises(InputError, match=key):
            SkelUnetSkeletonizer(**{key: bad})


def _dungeon_beside(other: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(free mask: a 64² dungeon and, walled off to its right, ``other`` (a free mask); the other's cells)."""
    maps, _ = generate_dungeons(1, seed=seed)
    h, w = max(64, other.shape[0] + 2), 64 + other.shape[1] + 3
    free = np.zeros((h, w), dtype=bool)
    free[:64, :64] = maps[0] == 0
    free[1 : 1 + other.shape[0], 66 : 66 + other.shape[1]] = other
    part = np.zeros_like(free)
    part[:, 65:] = True
    return free, part


def test_regions_narrower_or_more_cluttered_than_the_training_maps_get_zhang_suen() -> None:
    """A 2-cell maze (narrower than every training region) and a field of scattered obstacles (more of
    its cells next to a wall than any training region) are outside the range: Zhang-Suen there, and the
    network's skeleton in the dungeon beside them; each bound can be turned off; fresh dungeons never
    fall back."""
    from companion.maps.maze import generate_maze
    from companion.skeleton.classic import zhang_suen

    skel = SkelUnetSkeletonizer()
    meta = skel.runner.meta
    assert skel.min_region_width_cells == meta["min_region_width_cells"] == 4
    assert skel.max_wall_share == meta["max_wall_share"] and 0.3 < skel.max_wall_share < 0.4
    maze = generate_maze(60, 2, np.random.default_rng(5)) == 0
    scatter = np.random.default_rng(6).random((60, 60)) >= 0.2
    alone = skel.skeletonize(generate_dungeons(1, seed=GATE_SEED + 4)[0][0] == 0)
    assert skel.fallback_regions == 0
    for other in (maze, scatter):
        free, part = _dungeon_beside(other, GATE_SEED + 4)
        out = skel.skeletonize(free)
        outside = int(skel.fallback_regions)
        assert outside >= 1
        assert np.array_equal(skel.outside_range(free), free & part)
        assert np.array_equal(out[part], zhang_suen(free & part)[part])
        assert (out[:64, :64] & alone).sum() >= 0.9 * (out[:64, :64] | alone).sum()
        off = SkelUnetSkeletonizer(min_region_width_cells=None, max_wall_share=None)
        off.skeletonize(free)
        assert off.fallback_regions == 0 < outside
    maze_only = SkelUnetSkeletonizer(max_wall_share=None)
    maze_only.skeletonize(_dungeon_beside(maze, GATE_SEED + 4)[0])
    assert maze_only.fallback_regions == 1  # the maze's width (1) alone puts it outside
    assert SkelUnetSkeletonizer(min_region_width_cells=1, max_wall_share=None).skeletonize(maze).any()
    many = SkelUnetSkeletonizer()
    for m in generate_dungeons(200, seed=GATE_SEED + 5)[0]:
        many.skeletonize(m == 0)
        assert many.fallback_regions == 0
