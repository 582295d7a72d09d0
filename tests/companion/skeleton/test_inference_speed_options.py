"""Device selection of the onnxruntime runner (CPU-only machine: auto → CPU, cuda → a clear error)."""

import cv2
import numpy as np
import onnxruntime as ort
import pytest

from companion.cli import main
from companion.errors import InputError
from companion.maps.dungeon import generate_dungeons
from companion.maps.regions import free_regions
from companion.roadmap.planners import PlannerOptions, make_planner
from companion.skeleton.inference import (
    CPU_PROVIDER,
    CUDA_PROVIDER,
    DEFAULT_DEVICE,
    DEVICES,
    OnnxSkelUnet,
    load_runner,
    select_providers,
)
from companion.skeleton.skelunet import DEFAULT_MODEL_PATH, SkelUnetSkeletonizer

HAS_CUDA = CUDA_PROVIDER in ort.get_available_providers()
needs_no_cuda = pytest.mark.skipif(HAS_CUDA, reason="this onnxruntime has the CUDA provider")


def test_select_providers_rules():
    cpu_only = [CPU_PROVIDER]
    with_cuda = ["TensorrtExecutionProvider", CUDA_PROVIDER, CPU_PROVIDER]
    assert select_providers("auto", cpu_only) == ("cpu", [CPU_PROVIDER])
    assert select_providers("cpu", with_cuda) == ("cpu", [CPU_PROVIDER])
    assert select_providers("auto", with_cuda) == ("cuda", [CUDA_PROVIDER, CPU_PROVIDER])
    assert select_providers("cuda", with_cuda) == ("cuda", [CUDA_PROVIDER, CPU_PROVIDER])
    with pytest.raises(InputError, match="no CUDAExecutionProvider.*CPUExecutionProvider"):
        select_providers("cuda", cpu_only)
    with pytest.raises(InputError, match="device must be one of"):
        select_providers("gpu", with_cuda)
    assert DEFAULT_DEVICE == "auto" and set(DEVICES) == {"auto", "cpu", "cuda"}


@needs_no_cuda
def test_runner_auto_is_cpu_here_and_cuda_is_refused():
    runner = OnnxSkelUnet(DEFAULT_MODEL_PATH)
    assert runner.device == "cpu"
    assert runner.session.get_providers() == [CPU_PROVIDER]
    with pytest.raises(InputError, match="device cuda"):
        OnnxSkelUnet(DEFAULT_MODEL_PATH, device="cuda")
    with pytest.raises(InputError, match="device cuda"):
        SkelUnetSkeletonizer(device="cuda")
    with pytest.raises(InputError, match="device must be one of"):
        load_runner(DEFAULT_MODEL_PATH, device="tpu")


def test_cpu_and_auto_give_the_same_skeleton_here():
    maps, _ = generate_dungeons(3, seed=11)
    for m in maps:
        free = m == 0
        a = SkelUnetSkeletonizer(device="cpu").skeletonize(free)
        b = SkelUnetSkeletonizer(device="auto").skeletonize(free)
        if not HAS_CUDA:
            assert np.array_equal(a, b)
        assert a.any() and not (a & ~free).any()


def test_planner_options_device():
    assert PlannerOptions().skelunet_device == DEFAULT_DEVICE
    with pytest.raises(InputError, match="device must be one of"):
        PlannerOptions(skelunet_device="gpu")
    planner = make_planner("skelunet", PlannerOptions(skelunet_device="cpu"))
    assert planner.options.skelunet_device == "cpu"


def test_planner_options_threads_reach_the_session():
    assert PlannerOptions().skelunet_threads == 1
    for bad in (0, -1, 1.5, True):
        with pytest.raises(InputError, match="threads must be"):
            PlannerOptions(skelunet_threads=bad)
    runner = load_runner(DEFAULT_MODEL_PATH, device="cpu", threads=2)
    assert runner.session.get_session_options().intra_op_num_threads == 2
    free = generate_dungeons(1, seed=12)[0][0] == 0
    one = SkelUnetSkeletonizer(device="cpu", threads=1).skeletonize(free)
    assert np.array_equal(SkelUnetSkeletonizer(device="cpu", threads=2).skeletonize(free), one)


@pytest.fixture()
def room_png(tmp_path):
    room = np.ones((32, 48), np.uint8)
    room[2:14, 2:20] = 0
    room[8:11, 20:30] = 0
    room[2:20, 30:46] = 0
    path = tmp_path / "room.png"
    cv2.imwrite(str(path), room * 255)
    return path


def _plan(room_png, capsys, *extra):
    argv = ["plan", "--map", str(room_png), "--start", "5,5", "--goal", "40,15", "--json", *extra]
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_plan_device_cpu_runs(room_png, capsys):
    code, out, _ = _plan(room_png, capsys, "--method", "skelunet", "--device", "cpu")
    assert code == 0 and '"status": "ok"' in out


def test_plan_threads_flag(room_png, capsys):
    code, out, _ = _plan(room_png, capsys, "--method", "skelunet", "--threads", "2")
    assert code == 0 and '"status": "ok"' in out
    code, _, err = _plan(room_png, capsys, "--method", "skelunet", "--threads", "0")
    assert code == 2 and "threads must be at least 1" in err and "Traceback" not in err


@needs_no_cuda
def test_plan_device_cuda_unavailable_is_exit_2(room_png, capsys):
    code, _, err = _plan(room_png, capsys, "--method", "skelunet", "--device", "cuda")
    assert code == 2
    assert "CUDAExecutionProvider" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_plan_device_bad_choice_and_wrong_method(room_png, capsys):
    with pytest.raises(SystemExit) as exc:  # argparse's own refusal of a choice: exit 2
        _plan(room_png, capsys, "--method", "skelunet", "--device", "gpu")
    assert exc.value.code == 2 and "invalid choice" in capsys.readouterr().err
    code, _, err = _plan(room_png, capsys, "--method", "astar", "--device", "cuda")
    assert code == 2 and "--device cuda is for --method skelunet" in err


def test_the_wall_distance_read_off_the_input_plane_matches_a_fresh_distance_transform():
    """The input plane's chessboard distance is the distance transform's, clipped at CLIP_CELLS (maps
    with halls wider than the clip included), and the probabilities from the planes are the runner's."""
    from companion.skeleton.features import CLIP_CELLS, wall_distance_cells

    runner = OnnxSkelUnet(DEFAULT_MODEL_PATH, device="cpu")
    maps, _ = generate_dungeons(20, seed=31)
    for free in [*(m == 0 for m in maps), _hall(), _hall(101)[:, :90]]:
        planes = runner.input_planes(free)
        dist = runner.wall_distance_of_input(planes, free.shape)
        assert dist.shape == free.shape
        assert np.array_equal(dist, np.minimum(wall_distance_cells(free), CLIP_CELLS))
        assert np.array_equal(runner.probability_of_input(planes, free.shape), runner.probability(free))
    assert dist.max() == CLIP_CELLS  # the last hall is wider than the clip


def _outside(skel: SkelUnetSkeletonizer, free: np.ndarray) -> tuple[np.ndarray, int] | None:
    """(the cells of the regions outside the range, how many regions), None if none is; from the
    skeletonizer's own distance transform (no input plane)."""
    flags, regions = skel._out_of_range(free)
    return None if flags is None else (flags[regions[0]], int(flags.sum()))


def _reference_skeleton(skel: SkelUnetSkeletonizer, free: np.ndarray) -> np.ndarray:
    """The runtime skeleton the long way: the network on the whole map always, its own distance transform
    for the range, probability 0 outside the regions in range."""
    from companion.skeleton.classic import zhang_suen
    from companion.skeleton.join import join_fragments

    prob = skel.runner.probability(free)
    wide = _outside(skel, free)
    if wide is not None:
        prob = np.where(free & ~wide[0], prob, np.float32(0.0))
    raw = (prob >= 0.5) & free
    if wide is not None:
        raw[wide[0]] = zhang_suen(free & wide[0])[wide[0]]
    return join_fragments(raw, prob, free)


def _hall(side: int = 96) -> np.ndarray:
    hall = np.zeros((side, side), bool)
    hall[4 : side - 4, 4 : side - 4] = True  # 44 cells from the walls at 96: wider than the 25-cell range
    return hall


def test_skeletonize_with_the_planes_distance_equals_the_two_transform_path():
    """The validity check read off the input plane gives the same skeleton, fallback included."""
    skel = SkelUnetSkeletonizer(device="cpu")
    maps, _ = generate_dungeons(10, seed=32)
    for free in [_hall(), *(m == 0 for m in maps)]:
        expected = _reference_skeleton(skel, free)
        assert np.array_equal(skel.skeletonize(free), expected)
        wide = _outside(skel, free)
        assert skel.fallback_regions == (0 if wide is None else wide[1])
    skel.skeletonize(_hall())
    assert skel.fallback_regions == 1


class _CountingSession:
    """The runner's onnxruntime session, recording the shape of every input it runs on."""

    def __init__(self, session) -> None:
        self.session, self.shapes = session, []

    def run(self, outputs, feeds):
        self.shapes.append(next(iter(feeds.values())).shape[2:])
        return self.session.run(outputs, feeds)


def test_the_network_runs_only_around_the_regions_in_range():
    """Zhang-Suen replaces the network's output in the too-wide regions: the network runs on a window
    around the regions in range (not at all where there are none), and the skeleton is the one the long
    way gives."""
    skel = SkelUnetSkeletonizer(device="cpu")
    skel.runner = OnnxSkelUnet(DEFAULT_MODEL_PATH, device="cpu")  # a private one: its session is wrapped
    counting = _CountingSession(skel.runner.session)
    skel.runner.session = counting
    maps, _ = generate_dungeons(12, seed=33)
    scaled = [np.kron(m, np.ones((4, 4), m.dtype)) == 0 for m in maps[:8]]  # 256² dungeons, rooms 4× wider
    two_halls = np.zeros((96, 200), bool)
    two_halls[4:92, 4:96] = two_halls[4:92, 104:196] = True
    hall_and_room = np.zeros((200, 140), bool)
    hall_and_room[4:92, 4:92] = hall_and_room[150:170, 100:130] = True  # the room is in range
    pocket = _hall(256)
    pocket[100:124, 100:124] = False
    pocket[106:118, 106:118] = True  # a pocket of free space inside a pillar of the hall (in range)
    corners = np.zeros((320, 320), bool)
    corners[60:260, 60:260] = True  # a hall, and a room in range in two far corners
    corners[2:22, 2:30] = corners[290:316, 296:318] = True
    skipped = windowed = several = 0
    for free in [_hall(), two_halls, hall_and_room, pocket, corners, *scaled, *(m == 0 for m in maps)]:
        wide = _outside(skel, free)
        in_range = free if wide is None else free & ~wide[0]
        before = len(counting.shapes)
        out = skel.skeletonize(free)
        runs = counting.shapes[before:]
        padded = tuple(-(-n // 8) * 8 for n in free.shape)
        if wide is None:
            assert runs == [padded]  # the whole map, once
        else:
            assert bool(runs) == in_range.any()
            cells = sum(h * w for h, w in runs)
            assert cells <= padded[0] * padded[1]
            windowed += int(0 < cells < padded[0] * padded[1])
            several += int(len(runs) > 1)
        skipped += int(not runs)
        assert np.array_equal(out, _reference_skeleton(skel, free))
        assert skel.fallback_regions == (0 if wide is None else wide[1])
    assert skipped >= 10, skipped  # the halls and the scaled dungeons
    assert windowed >= 3, windowed  # the room beside a hall, the pocket in a pillar, the corners
    assert several >= 1, several  # the corners: a window each
    assert skel.fallback_regions == 0  # the last case, a dungeon, is in range


def test_a_window_gives_the_whole_maps_probabilities_bit_for_bit():
    """The probabilities of a few cells from a window of the input planes (their receptive radius around
    them) equal the whole map's exactly; with less context around them they do not."""
    runner = OnnxSkelUnet(DEFAULT_MODEL_PATH, device="cpu")
    rng = np.random.default_rng(34)
    maps, _ = generate_dungeons(16, seed=34)
    free = (np.block([[maps[4 * i + j] for j in range(4)] for i in range(4)]) == 0)[:250, :243]
    planes = runner.input_planes(free)
    whole = runner.probability_of_input(planes, free.shape)
    for k in range(16):
        within = np.zeros_like(free)
        for _ in range(1 + k % 4):  # one to four pieces: a window each, or one around them all
            r, c = rng.integers(0, free.shape[0]), rng.integers(0, free.shape[1])
            within[r : r + rng.integers(1, 40), c : c + rng.integers(1, 40)] = True
        part = runner.probability_of_input(planes, free.shape, pieces=free_regions(within, connectivity=8))
        assert np.array_equal(part[within], whole[within])
        assert not part[~within].any()
    none = free_regions(np.zeros_like(free), connectivity=8)
    assert not runner.probability_of_input(planes, free.shape, pieces=none).any()
    close = planes[:, :, 96:160, 96:160]  # 24 cells around the 16² block at 120..136
    near = runner.session.run(None, {"map": np.ascontiguousarray(close)})[0][0, 0, 24:40, 24:40]
    assert not np.array_equal(near, whole[120:136, 120:136])
    assert runner.arch.receptive_radius_px == 50


def test_a_model_without_the_chessboard_plane_still_checks_its_range():
    from companion.skeleton.skelunet import MODELS_DIR

    paper = SkelUnetSkeletonizer(MODELS_DIR / "skelunet-paper.onnx", device="cpu")
    hall = np.zeros((96, 96), bool)
    hall[4:92, 4:92] = True
    planes = paper.runner.input_planes(hall)
    assert paper.runner.wall_distance_of_input(planes, hall.shape) is None  # its one plane: the obstacle map
    paper.skeletonize(hall)
    assert paper.fallback_regions == 1
    hall_and_room = np.zeros((96, 140), bool)
    hall_and_room[4:92, 4:92] = hall_and_room[10:30, 100:130] = True  # its graph runs on the whole map
    assert np.array_equal(paper.skeletonize(hall_and_room), _reference_skeleton(paper, hall_and_room))
    assert paper.fallback_regions == 1
