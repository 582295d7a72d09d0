"""The daemon's command line without a vehicle: signals end every wait at once, bad input exits 2."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.companion.daemon.test_flight import write_config
from tests.vehicle_sim.support import REPO, free_port


def test_sigterm_ends_the_wait_for_a_heartbeat(tmp_path: Path) -> None:
    cfg = write_config(tmp_path, mav_port=free_port(), zenoh_port=free_port())
    proc = subprocess.Popen(
        [sys.executable, "-m", "companion", "run", "--config", str(cfg), "--once"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        line = ""
        while "started" not in line and time.monotonic() < deadline:  # the roadmap is built, the link open
            line = proc.stderr.readline() if proc.stderr else ""
        time.sleep(0.5)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=10)
        assert time.monotonic() - t0 < 8.0  # not the 30 s connect timeout (a loaded machine takes a few s)
        assert proc.returncode == 130, err
        assert "Traceback" not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)


def test_fly_without_a_goal_is_refused(tmp_path: Path) -> None:
    cfg = write_config(tmp_path, mav_port=free_port(), zenoh_port=free_port())
    text = cfg.read_text().replace("goal_px = [77, 120]", "# no goal")
    cfg.write_text(text)
    p = subprocess.run([sys.executable, "-m", "companion", "fly", "--config", str(cfg)], cwd=REPO,
                       capture_output=True, text=True, timeout=60)  # fmt: skip
    assert p.returncode == 2 and "fly needs a goal" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
