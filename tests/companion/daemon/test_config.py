"""The companion config: the bundled file loads, every key is checked, unknown keys are refused."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.daemon.config import DEFAULT_CONFIG, load_config
from companion.daemon.daemon import prepare_planner
from companion.errors import InputError


def _write(tmp_path: Path, text: str) -> Path:
    (tmp_path / "map.png").write_bytes(Path(__file__).resolve().parents[3].joinpath(
        "companion", "data", "default_map.png").read_bytes())  # fmt: skip
    p = tmp_path / "c.toml"
    p.write_text(text)
    return p


def test_bundled_config_loads() -> None:
    cfg = load_config(DEFAULT_CONFIG)
    assert cfg.map.file.is_file() and cfg.map.file.name == "default_map.png"
    assert cfg.planner.method == "skelunet"
    assert cfg.mission.goal is not None and cfg.placement.home_px is not None
    assert cfg.zenoh.listen == ("tcp/127.0.0.1:7447",)


def test_planner_device_and_threads_reach_the_planner(tmp_path: Path) -> None:
    text = '[map]\nfile = "map.png"\n[placement]\nhome_px = [8, 108]\n'
    text += '[planner]\ndevice = "cpu"\nthreads = 2\n'
    cfg = load_config(_write(tmp_path, text))
    assert (cfg.planner.device, cfg.planner.threads) == ("cpu", 2)
    _, planner, _ = prepare_planner(cfg)
    assert (planner.options.skelunet_device, planner.options.skelunet_threads) == ("cpu", 2)
    assert planner.roadmap is not None and len(planner.roadmap.vertices_rc) > 0


def test_relative_paths_are_from_the_file(tmp_path: Path) -> None:
    cfg = load_config(_write(tmp_path, '[map]\nfile = "map.png"\n[placement]\nhome_px = [8, 108]\n'))
    assert cfg.map.file == tmp_path / "map.png"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('[map]\nfile = "map.png"\ncolour = 3\n[placement]\nhome_px = [1, 1]\n', "unknown key map.colour"),
        ('[map]\nfile = "map.png"\n[placement]\nhome_px = [1, 1]\n[nope]\n', "unknown key nope"),
        ('[map]\nfile = "map.png"\n[placement]\nhome_px = [1, 1]\n[mission]\nalt_rel_m = "high"\n',
         "mission.alt_rel_m must be a number"),
        ('[map]\nfile = "map.png"\n[placement]\nhome_px = [1, 1]\n[mission]\nalt_rel_m = -2\n', "alt_rel_m"),
        ('[map]\nfile = "map.png"\n[placement]\nhome_px = [1, 1]\n[mavlink]\nurl = "udp:nowhere"\n',
         "bad MAVLink URL"),
        ('[map]\nfile = "map.png"\n[placement]\nhome_px = [1, 1]\n[planner]\nmethod = "rrt"\n', "method"),
        ('[map]\nfile = "map.png"\n[placement]\nhome_px = [1, 1]\n[planner]\nthreads = 0\n', "threads"),
        ('[map]\nfile = "map.png"\n[placement]\nhome_px = [1, 1]\n[planner]\ndevice = "gpu"\n', "device"),
        ('[map]\nfile = "map.png"\n[placement]\nhome_px = [1, 1]\n[planner]\nmethod = "astar"\n'
         'device = "cpu"\n', "device is for method skelunet"),
        ('[map]\nfile = "missing.png"\n[placement]\nhome_px = [1, 1]\n', "map file not found"),
        ('[map]\nfile = "map.png"\n[placement]\nhome_px = [1, 1]\nanchor_geo = [1, 2]\n', "exactly one"),
        ("[map]\nfile = \"map.png\"\n[placement]\nhome_px = [1, 1]\n[mission]\ngoal_px = [1, 2, 3]\n",
         "2 entries"),
        ('vehicle_id = "a/b"\n[map]\nfile = "map.png"\n[placement]\nhome_px = [1, 1]\n', "vehicle id"),
        ('[map]\nfile = "map.png"\n[placement]\nhome_px = [1, 1]\n[zenoh]\nmode = "client"\n', "router"),
        ("[map\n", "not valid TOML"),
    ],
)  # fmt: skip
def test_bad_configs_are_refused_with_the_key(tmp_path: Path, text: str, match: str) -> None:
    with pytest.raises(InputError, match=match):
        load_config(_write(tmp_path, text))


def test_missing_config_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        load_config(tmp_path / "none.toml")
