"""ROS map_server YAML + image loading with nav2 semantics, and the map_saver-style writer."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.errors import MapFormatError
from companion.maps import OccupancyGrid, load_ros_map, load_ros_occupancy, save_ros_map
from companion.maps.ros import parse_map_yaml, read_map_yaml
from tests.shared_data import SHARED_DATA

ROS_YAMLS = sorted((SHARED_DATA / "ros_maps").glob("*/*.yaml"))


def _imread(path: Path, flags: int) -> np.ndarray:
    image = cv2.imread(str(path), flags)
    assert image is not None, path
    return np.asarray(image)


def _expected_nav2(data_dir: Path) -> np.ndarray:
    return np.loadtxt(data_dir / "ros_maps/nav2_testmap/testmap_expected_occupancy.txt", dtype=np.int64)


def _write_yaml(path: Path, image: str, **overrides: object) -> Path:
    keys = {
        "image": image,
        "resolution": 0.1,
        "origin": "[0.0, 0.0, 0.0]",
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    keys.update(overrides)
    path.write_text("".join(f"{k}: {v}\n" for k, v in keys.items() if v is not None))
    return path


def test_nav2_testmap_png_matches_nav2_expected_occupancy(data_dir: Path) -> None:
    occ, info = load_ros_occupancy(data_dir / "ros_maps/nav2_testmap/testmap.yaml")
    assert occ.dtype == np.int8
    np.testing.assert_array_equal(occ, _expected_nav2(data_dir))
    assert info.resolution_m == 0.1 and info.origin_m == (2.0, 3.0) and info.yaw_rad == 1.0
    assert info.mode == "trinary" and not info.negate


def test_nav2_testmap_pgm_matches_too_with_an_absolute_image_path(data_dir: Path, tmp_path: Path) -> None:
    pgm = data_dir / "ros_maps/nav2_testmap/testmap.pgm"
    yaml = _write_yaml(tmp_path / "abs.yaml", str(pgm), origin="[2.0, 3.0, 1.0]", mode="trinary")
    occ, _ = load_ros_occupancy(yaml)
    np.testing.assert_array_equal(occ, _expected_nav2(data_dir))


def test_grid_is_nav2_occupancy_flipped_to_image_rows(data_dir: Path) -> None:
    grid = load_ros_map(data_dir / "ros_maps/nav2_testmap/testmap.yaml")
    expected = _expected_nav2(data_dir)[::-1]  # row 0 = top of the image
    np.testing.assert_array_equal(grid.free, expected == 0)
    assert grid.unknown is not None and not grid.unknown.any()
    assert grid.origin_m == (2.0, 3.0) and grid.resolution_m == 0.1


@pytest.mark.parametrize("yaml_path", ROS_YAMLS, ids=[p.parent.name for p in ROS_YAMLS])
def test_every_reference_map_loads(yaml_path: Path) -> None:
    info = read_map_yaml(yaml_path)
    grid = load_ros_map(yaml_path)
    image = _imread(info.image_path, cv2.IMREAD_GRAYSCALE)
    assert grid.shape == image.shape
    assert grid.resolution_m == info.resolution_m and grid.origin_m == info.origin_m
    assert grid.unknown is not None and not (grid.unknown & grid.free).any()
    assert grid.free.any()
    if not info.negate:  # map_saver's levels: 254 free, 205 unknown, 0 occupied
        np.testing.assert_array_equal(grid.free, image >= 254)


def test_reference_house_map_metadata(data_dir: Path) -> None:
    grid = load_ros_map(data_dir / "ros_maps/small_house/map.yaml")
    assert grid.shape == (500, 500) and grid.resolution_m == 0.05 and grid.origin_m == (-12.5, -12.5)
    assert grid.unknown is not None and grid.unknown.any()


def test_negate_makes_white_occupied(data_dir: Path) -> None:
    yaml = data_dir / "ros_maps/negated_testmap2/testmap2.yaml"
    info = read_map_yaml(yaml)
    assert info.negate and info.mode == "trinary" and info.occupied_thresh == 0.5 and info.free_thresh == 0.2
    gray = _imread(info.image_path, cv2.IMREAD_GRAYSCALE)
    assert set(np.unique(gray)) == {0, 255}
    grid = load_ros_map(yaml)
    np.testing.assert_array_equal(grid.free, gray == 0)


# pixel values and their nav2 value with occupied_thresh 0.65, free_thresh 0.196, negate 0 (occ = 1 - v/255):
#   v=0 occ 1.0, v=50 .804, v=100 .608, v=128 .498, v=200 .216, v=205 .196078, v=254 .004, v=255 0
LEVELS = np.array([[0, 50, 100, 128, 200, 205, 254, 255]], dtype=np.uint8)


@pytest.mark.parametrize(
    ("mode", "expected"),
    [
        ("trinary", [100, 100, -1, -1, -1, -1, 0, 0]),
        # scale: rint((occ - .196) / (.65 - .196) * 100) in the band: v=100 → 90.71, 128 → 66.53, 200 → 4.34,
        # 205 → 0.017 (0; its occ .196078 lies just above free_thresh, so it is in the band)
        ("scale", [100, 100, 91, 67, 4, 0, 0, 0]),
        # raw: the gray value itself where it lies in 0..100
        ("raw", [0, 50, 100, -1, -1, -1, -1, -1]),
    ],
)
def test_modes_on_gray_levels(tmp_path: Path, mode: str, expected: list[int]) -> None:
    cv2.imwrite(str(tmp_path / "levels.png"), LEVELS)
    occ, _ = load_ros_occupancy(_write_yaml(tmp_path / "m.yaml", "levels.png", mode=mode))
    assert occ.tolist() == [expected]


def test_trinary_averages_alpha_and_scale_marks_transparent_unknown(tmp_path: Path) -> None:
    bgra = np.zeros((1, 3, 4), dtype=np.uint8)
    bgra[0, :, :3] = 254
    bgra[0, :, 3] = [255, 0, 128]
    cv2.imwrite(str(tmp_path / "a.png"), bgra)
    occ, _ = load_ros_occupancy(_write_yaml(tmp_path / "t.yaml", "a.png"))
    # alpha 0: shade = 3*254/4/255 = .747, occ .253 → unknown; alpha 128: shade .872, occ .128 → free
    assert occ.tolist() == [[0, -1, 0]]
    occ, _ = load_ros_occupancy(_write_yaml(tmp_path / "s.yaml", "a.png", mode="scale"))
    assert occ.tolist() == [[0, -1, -1]]


def test_colour_image_uses_the_channel_mean(tmp_path: Path) -> None:
    bgr = np.array([[[255, 255, 0], [0, 0, 255]]], dtype=np.uint8)  # mean 170 → occ .333; mean 85 → occ .667
    cv2.imwrite(str(tmp_path / "c.png"), bgr)
    occ, _ = load_ros_occupancy(_write_yaml(tmp_path / "c.yaml", "c.png"))
    assert occ.tolist() == [[-1, 100]]


def test_save_then_load_round_trips_exactly(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    free = rng.random((37, 53)) < 0.6
    unknown = ~free & (rng.random(free.shape) < 0.5)
    grid = OccupancyGrid(free=free, resolution_m=0.05, origin_m=(-3.25, 7.1), unknown=unknown)
    yaml = save_ros_map(grid, tmp_path / "out.yaml")
    assert (tmp_path / "out.pgm").is_file()
    back = load_ros_map(yaml)
    np.testing.assert_array_equal(back.free, grid.free)
    assert back.unknown is not None
    np.testing.assert_array_equal(back.unknown, unknown)
    assert back.resolution_m == 0.05 and back.origin_m == (-3.25, 7.1)
    pgm = _imread(tmp_path / "out.pgm", cv2.IMREAD_UNCHANGED)
    assert set(np.unique(pgm)) == {0, 205, 254}
    info = read_map_yaml(yaml)
    assert (info.occupied_thresh, info.free_thresh, info.negate, info.mode) == (0.65, 0.196, False, "trinary")


def test_save_without_unknown_mask_and_as_png(tmp_path: Path) -> None:
    grid = OccupancyGrid(
        free=np.array([[True, False], [False, True]]), resolution_m=0.1, origin_m=(1e-5, -2.0)
    )
    back = load_ros_map(save_ros_map(grid, tmp_path / "m.yaml", image_name="m.png"))
    np.testing.assert_array_equal(back.free, grid.free)
    assert back.unknown is not None and not back.unknown.any() and back.origin_m == (1e-5, -2.0)


def test_yaml_subset_parser() -> None:
    doc = parse_map_yaml(
        '# a comment\nimage: "my map#1.pgm"  # trailing\nresolution: 5e-2\norigin: [ -1, 2.5 ,0 ]\n'
        "negate: false\nmode: 'raw'\nname: bare string\n\n"
    )
    assert doc == {
        "image": "my map#1.pgm",
        "resolution": 0.05,
        "origin": [-1, 2.5, 0],
        "negate": False,
        "mode": "raw",
        "name": "bare string",
    }


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("image: a.pgm\nimage: b.pgm\n", "duplicate key"),
        ("image: a\n  nested: 1\n", "nested"),
        ("image:\n", "empty value"),
        ("- a\n", "expected 'key: value'"),
        ("origin: [1, 2\n", "unterminated list"),
        ('image: "a.pgm\n', "badly quoted"),
        ("# only a comment\n", "no 'key: value'"),
        ("image: &anchor a\n", "unsupported"),
    ],
)
def test_yaml_parser_rejects(text: str, message: str) -> None:
    with pytest.raises(MapFormatError, match=message):
        parse_map_yaml(text, source="x.yaml")


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"resolution": None}, "missing required key 'resolution'"),
        ({"negate": None}, "missing required key 'negate'"),
        ({"free_thresh": None}, "missing required key 'free_thresh'"),
        ({"image": '""'}, "'image' must be a non-empty"),
        ({"origin": "[1.0, 2.0]"}, "3 numbers"),
        ({"origin": "[1.0, a, 0]"}, "finite numbers"),
        ({"resolution": -0.1}, "positive"),
        ({"resolution": "fine"}, "finite number"),
        ({"mode": "fancy"}, "'mode' must be one of"),
        ({"free_thresh": 0.7}, "free_thresh < occupied_thresh"),
        ({"image": "missing.pgm"}, "does not exist"),
    ],
)
def test_bad_yaml_raises_map_format_error_naming_the_file(
    tmp_path: Path, overrides: dict[str, object], message: str
) -> None:
    cv2.imwrite(str(tmp_path / "ok.pgm"), np.full((2, 2), 254, np.uint8))
    kwargs: dict[str, object] = {"image": "ok.pgm"}
    kwargs.update(overrides)
    image = str(kwargs.pop("image"))
    yaml = _write_yaml(tmp_path / "bad.yaml", image, **kwargs)
    with pytest.raises(MapFormatError, match=message) as info:
        load_ros_map(yaml)
    assert "bad.yaml" in str(info.value)


def test_missing_empty_and_corrupt_files(tmp_path: Path) -> None:
    with pytest.raises(MapFormatError, match="does not exist"):
        load_ros_map(tmp_path / "nope.yaml")
    (tmp_path / "empty.yaml").write_text("")
    with pytest.raises(MapFormatError, match="empty"):
        load_ros_map(tmp_path / "empty.yaml")
    (tmp_path / "junk.pgm").write_bytes(b"not an image at all")
    with pytest.raises(MapFormatError, match="not a readable image"):
        load_ros_map(_write_yaml(tmp_path / "j.yaml", "junk.pgm"))
    (tmp_path / "bin.yaml").write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(MapFormatError, match="bin.yaml"):
        load_ros_map(tmp_path / "bin.yaml")


@pytest.mark.parametrize(
    "pgm",
    [
        b"P5\n# maxval 100, as some tools write\n3 1\n100\n\x00\x64\x32",
        b"P2\n3 1\n100\n0 100\n50\n",
        b"P5 3 1 65535\n\x00\x00\xff\xff\x80\x00",
    ],
    ids=["P5-maxval100", "P2-ascii", "P5-16bit"],
)
def test_pgm_samples_are_scaled_by_maxval(tmp_path: Path, pgm: bytes) -> None:
    (tmp_path / "m.pgm").write_bytes(pgm)
    occ, _ = load_ros_occupancy(_write_yaml(tmp_path / "m.yaml", "m.pgm"))
    assert occ.tolist() == [[100, 0, -1]]  # black, white, mid-gray


@pytest.mark.parametrize(
    ("pgm", "message"),
    [
        (b"P5\n3 1\n255\n\x00", "expected 3"),
        (b"P5\n3 1\n", "truncated PGM header"),
        (b"P5\n3 x 255\n\x00\x00\x00", "bad PGM header"),
        (b"P2\n2 1\n10\n0 11\n", "exceeds maxval"),
    ],
)
def test_malformed_pgm(tmp_path: Path, pgm: bytes, message: str) -> None:
    (tmp_path / "m.pgm").write_bytes(pgm)
    with pytest.raises(MapFormatError, match=message):
        load_ros_map(_write_yaml(tmp_path / "m.yaml", "m.pgm"))
