"""The whole chain on loopback: vehicle_sim, ``python -m companion run --once`` (the daemon connects to the
recorder's Zenoh listener), ``python -m ground_tools record``, then ``analyze`` of the file it wrote."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from tests.companion.daemon.test_flight import write_config
from tests.ground_tools.zenoh_support import REPO, free_tcp_port, start_tool
from tests.vehicle_sim.support import SimProcess, free_port


@pytest.mark.slow
def test_a_flown_mission_is_recorded_and_analysed(tmp_path) -> None:
    mav_port, z_port = free_port(), free_tcp_port()
    cfg = write_config(tmp_path, mav_port=mav_port, zenoh_port=z_port)
    out = tmp_path / "flight.mcap"
    rec = start_tool("record", "--zenoh-listen", f"tcp/127.0.0.1:{z_port}", "--out", str(out))
    sim = daemon = None
    try:
        rec.wait_line("recording")
        sim = SimProcess(["--mavlink", f"udpout:127.0.0.1:{mav_port}", "--speedup", "20"])
        daemon = subprocess.Popen(
            [sys.executable, "-m", "companion", "run", "--config", str(cfg), "--once"],
            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        _, err = daemon.communicate(timeout=180)
        assert daemon.returncode == 0, err
        time.sleep(0.5)
        rec.signal()
        assert rec.wait(30) == 0, rec.lines
    finally:
        if daemon is not None and daemon.poll() is None:
            daemon.kill()
            daemon.wait(10)
        if sim is not None:
            sim.stop()
        rec.stop()
    png = tmp_path / "fig1.png"
    an = start_tool("analyze", str(out), "--json", "--plot", str(png))
    try:
        assert an.wait(120) == 0, an.lines
    finally:
        an.stop()
    doc = json.loads(an.stdout)
    assert doc["plan"]["method"] == "skelunet" and doc["flight"]["n_flying"] > 20
    assert (
        doc["tracking"]["rms_m"] < 0.5 and doc["flight"]["distance_flown_m"] > 0.5 * doc["plan"]["length_m"]
    )
    assert doc["metrics"]["flown"]["paper"]["distance_to_closest_obstacle"] > 0
    assert png.stat().st_size > 10_000
    print(rec.lines[-1])
    print(an.stdout)
