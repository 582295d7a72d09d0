"""The command line (bad input: one line, exit code) and the Zenoh ground-truth publisher."""

from __future__ import annotations

import json
import queue
import socket

import pytest

from tests.vehicle_sim.support import Gcs, free_port
from vehicle_sim.cli import SimConfig, parse_args
from vehicle_sim.errors import ConfigError
from vehicle_sim.geo import DEFAULT_HOME


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--mavlink", "udp:127.0.0.1"], "KIND:HOST:PORT"),
        (["--mavlink", "serial:/dev/ttyS0:57600"], "kind must be one of"),
        (["--mavlink", "udpin:127.0.0.1:99999"], "port in 1..65535"),
        (["--speedup", "0"], "--speedup"),
        (["--speedup", "nan"], "--speedup"),
        (["--home-lat-deg", "95"], "latitude"),
        (["--system-id", "0"], "--system-id"),
        (["--vehicle-id", "a/b"], "--vehicle-id"),
        (["--bogus"], "unrecognized arguments"),
        (["--speedup", "fast"], "invalid float"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(start_sim, args: list[str], needle: str) -> None:
    sim = start_sim(*args)
    assert sim.proc.wait(timeout=20) == 2
    lines = sim.stop().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vehicle_sim: error: ") and needle in lines[0], lines


def test_bad_vehicle_config_and_busy_port(start_sim, tmp_path) -> None:
    bad = tmp_path / "v.toml"
    bad.write_text("[physical]\nmass_kg = 1\n")
    sim = start_sim("--vehicle-config", str(bad))
    assert sim.proc.wait(timeout=20) == 2
    assert "missing sections" in sim.stop()
    port = free_port(socket.SOCK_STREAM)
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))
        s.listen(1)
        sim = start_sim("--mavlink", f"tcpin:127.0.0.1:{port}")
        assert sim.proc.wait(timeout=20) == 3
        lines = sim.stop().strip().splitlines()
        assert len(lines) == 1 and "cannot open tcpin" in lines[0]


def test_parse_args_builds_the_config() -> None:
    cfg = parse_args(
        [
            "--mavlink",
            "udpout:127.0.0.1:14550",
            "--mavlink",
            "tcpin:127.0.0.1:5760",
            "--speedup",
            "20",
            "--home-lat-deg",
            "19.5",
            "--vehicle-id",
            "uav7",
        ]
    )
    assert cfg.mavlink == ("udpout:127.0.0.1:14550", "tcpin:127.0.0.1:5760")
    assert (cfg.speedup, cfg.home_lat_deg, cfg.vehicle_id) == (20.0, 19.5, "uav7")
    assert parse_args([]) == SimConfig()
    with pytest.raises(ConfigError):
        SimConfig(mavlink=())


def test_zenoh_ground_truth(start_sim, gcs_factory) -> None:
    zenoh = pytest.importorskip("zenoh")
    from vehicle_sim.truth_zenoh import TRUTH_SCHEMA, zenoh_config

    zport, mport = free_port(socket.SOCK_STREAM), free_port()
    endpoint = f"tcp/127.0.0.1:{zport}"
    start_sim(
        "--mavlink",
        f"udpin:127.0.0.1:{mport}",
        "--speedup",
        "4",
        "--vehicle-id",
        "truthy",
        "--zenoh-listen",
        endpoint,
        "--truth-rate-hz",
        "10",
    )
    gcs: Gcs = gcs_factory(f"udpout:127.0.0.1:{mport}")
    gcs.wait_heartbeat()  # the simulator (and its Zenoh listener) is up
    got: queue.Queue[dict] = queue.Queue()
    session = zenoh.open(zenoh_config((), (endpoint,)))
    try:
        sub = session.declare_subscriber(
            "skelnav/truthy/truth/state", lambda s: got.put(json.loads(s.payload.to_bytes()))
        )
        first = got.get(timeout=10.0)
        second = got.get(timeout=5.0)
        sub.undeclare()
    finally:
        session.close()
    assert first["schema"] == TRUTH_SCHEMA and first["version"] == 1 and first["vehicle_id"] == "truthy"
    assert first["pos_ned_m"] == [0.0, 0.0, 0.0] and first["on_ground"] is True
    assert len(first["quat_wxyz"]) == 4 and first["quat_wxyz"][0] == pytest.approx(1.0)
    assert second["t_s"] - first["t_s"] == pytest.approx(0.1, abs=1e-6)  # 10 Hz of simulated time
    home = DEFAULT_HOME
    assert first["home"] == {"lat_deg": home.lat_deg, "lon_deg": home.lon_deg, "alt_m": home.alt_m}
