"""``load_map``: one entry point, the format chosen by the extension."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.errors import InputError, MapFormatError
from companion.maps import OccupancyGrid, load_map, save_ros_map

OBSTACLE = np.array([[1, 0], [0, 0]], dtype=np.uint8)


def test_dispatch_on_every_extension(tmp_path: Path, data_dir: Path) -> None:
    cv2.imwrite(str(tmp_path / "m.png"), OBSTACLE * 255)
    cv2.imwrite(str(tmp_path / "m.BMP"), OBSTACLE * 255)
    np.save(tmp_path / "m.npy", OBSTACLE)
    (tmp_path / "m.map").write_text("type octile\nheight 2\nwidth 2\nmap\n@.\n..\n")
    save_ros_map(
        OccupancyGrid(free=OBSTACLE == 0, resolution_m=0.05, origin_m=(1.0, 2.0)), tmp_path / "r.yml"
    )
    for name in ("m.png", "m.BMP", "m.npy", "m.map", "r.yml"):
        np.testing.assert_array_equal(load_map(tmp_path / name).free, OBSTACLE == 0, err_msg=name)
    assert load_map(tmp_path / "r.yml").origin_m == (1.0, 2.0)
    g = load_map(tmp_path / "m.png", invert=True, resolution_m=0.2, origin_m=(3.0, 4.0))
    np.testing.assert_array_equal(g.free, OBSTACLE == 1)
    assert g.resolution_m == 0.2 and g.origin_m == (3.0, 4.0)
    assert load_map(data_dir / "ros_maps/nav2_testmap/testmap.yaml").shape == (10, 10)


def test_options_a_format_does_not_take(tmp_path: Path, data_dir: Path) -> None:
    yaml = data_dir / "ros_maps/nav2_testmap/testmap.yaml"
    with pytest.raises(InputError, match="negate"):
        load_map(yaml, invert=True)
    with pytest.raises(InputError, match="resolution"):
        load_map(yaml, resolution_m=0.125)
    with pytest.raises(InputError, match="MovingAI"):
        load_map(data_dir / "movingai/maze-32-32-2.map", invert=True)


@pytest.mark.parametrize(
    ("name", "message"), [("a.pgm", "ambiguous"), ("a.scen", "scenario"), ("a.tif", "unknown")]
)
def test_refused_extensions(tmp_path: Path, name: str, message: str) -> None:
    with pytest.raises(MapFormatError, match=message):
        load_map(tmp_path / name)
