"""``python -m ground_tools demo`` (what ``make demo`` runs): the whole mission on loopback, then analysis."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader

REPO = Path(__file__).resolve().parents[2]


def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_demo_flies_records_and_analyses(tmp_path: Path) -> None:
    port = _free_tcp_port()
    out = tmp_path / "demo"
    proc = subprocess.run(
        [sys.executable, "-m", "ground_tools", "demo", "--out", str(out), "--speedup", "20",
         "--zenoh", f"tcp/127.0.0.1:{port}"],
        cwd=REPO, capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "the mission flown" in proc.stdout and "cross-track error" in proc.stdout
    report = json.loads((out / "analysis.json").read_text())
    assert report["plan"]["method"] == "skelunet"
    assert report["flight"]["n_flying"] > 50 and report["flight"]["distance_flown_m"] > 20
    assert (out / "figure1.png").stat().st_size > 10_000
    with (out / "run.mcap").open("rb") as f:  # an independent reader: the mcap package's
        topics = {ch.topic for _, ch, _ in make_reader(f).iter_messages()}
    for t in ("skelnav/sim1/telemetry/pose", "skelnav/sim1/plan", "skelnav/sim1/map", "skelnav/sim1/events"):
        assert t in topics
    # every process stopped: nothing listens on the endpoint any more (SO_REUSEADDR: closed connections may
    # linger in TIME_WAIT, a listener may not)
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
        s.listen()
