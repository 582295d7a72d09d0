"""MAVProxy (unmodified, console only) loads a QGC WPL mission with home at seq 0, lists it, and flies it."""

from __future__ import annotations

import queue
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.vehicle_sim.support import free_port

MAVPROXY = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent)) or shutil.which("mavproxy.py")
pytestmark = pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed")

MISSION = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t-35.363261\t149.165230\t584.000000\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t6.000000\t1
2\t0\t3\t16\t0\t1\t0\t0\t-35.363150\t149.165230\t6.000000\t1
3\t0\t3\t16\t0\t1\t0\t0\t-35.363150\t149.165350\t6.000000\t1
"""


class Console:
    def __init__(self, args: list[str], cwd: Path) -> None:
        self.proc = subprocess.Popen(
            args,
            cwd=cwd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def send(self, line: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout_s: float = 15.0) -> re.Match[str]:
        deadline = time.monotonic() + timeout_s
        rx = re.compile(pattern)
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=max(0.05, deadline - time.monotonic()))
            except queue.Empty:
                break
            self.seen.append(line)
            m = rx.search(line)
            if m:
                return m
        raise AssertionError(f"MAVProxy never printed {pattern!r}; last lines: {self.seen[-15:]}")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)


def test_mavproxy_wp_load_list_and_fly(start_sim, tmp_path: Path) -> None:
    port = free_port(socket.SOCK_STREAM)
    start_sim("--mavlink", f"tcpin:127.0.0.1:{port}", "--speedup", "4")
    (tmp_path / "mission.txt").write_text(MISSION)
    assert MAVPROXY is not None
    deadline = time.monotonic() + 10.0
    while True:  # wait for the simulator's TCP server
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1.0).close()
            break
        except OSError:
            assert time.monotonic() < deadline
            time.sleep(0.2)
    con = Console(
        [sys.executable, MAVPROXY, f"--master=tcp:127.0.0.1:{port}", f"--state-basedir={tmp_path}"], tmp_path
    )
    try:
        con.expect(r"Detected vehicle 1:1")
        con.expect(r"Mode LOITER")
        con.send("wp load mission.txt")
        con.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
        con.send("wp list")
        con.expect(r"Requesting 4 waypoints")
        rows = [con.expect(r"^(16|22) (\d) (-?[\d.]+) (-?[\d.]+) ([\d.]+) ") for _ in range(4)]
        assert [(r.group(1), r.group(2)) for r in rows] == [
            ("16", "0"),
            ("22", "3"),
            ("16", "3"),
            ("16", "3"),
        ]
        assert float(rows[0].group(5)) == pytest.approx(584.0)  # the home item comes back unchanged
        assert float(rows[3].group(4)) == pytest.approx(149.16535)
        con.expect(r"Saved 4 waypoints")
        con.send("mode guided")
        con.expect(r"Mode GUIDED")
        con.send("arm throttle")
        con.expect(r"ARMED")
        con.send("takeoff 6")
        con.expect(r"NAV_TAKEOFF: ACCEPTED")
        time.sleep(2.0)
        con.send("mode auto")
        con.expect(r"Mode AUTO")
        # MAVProxy prints MISSION_CURRENT changes: the take-off (1) is done already, then 2 and 3 are flown
        con.expect(r"^waypoint 3$", timeout_s=20.0)
        con.expect(r"AP: Mission complete", timeout_s=20.0)
        assert not any(line == "waypoint 0" for line in con.seen)  # the home item is never current
    finally:
        con.close()
