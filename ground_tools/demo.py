"""``python -m ground_tools demo``: the whole mission on loopback, as ``make demo`` runs it.

Three processes, started in this order and each stopped by its PID (also on Ctrl-C or SIGTERM):

1. the companion daemon, ``python -m companion run --once`` with the bundled config: it loads the bundled
   map, builds the roadmap, and opens its Zenoh session listening on ``tcp/127.0.0.1:7447`` (any Zenoh
   subscriber can watch the flight there);
2. the ground recorder, ``python -m ground_tools record``, connected to that endpoint, writing the MCAP file;
3. ``vehicle_sim`` at ``--speedup`` with a MAVLink link to the daemon.

The daemon plans, uploads, flies the mission and exits; the recorder is stopped with SIGINT (it flushes),
the simulator with SIGTERM; then the recording is analysed (``ground_tools analyze``): the summary is
printed and the paper's Figure 1 is written beside the MCAP file.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from companion.errors import InputError, SkelNavError
from ground_tools import analyze as analyze_mod
from ground_tools.analyze import AnalyzeOptions, analyze, read_recording

__all__ = ["add_commands", "run_demo", "DEMO_ZENOH_ENDPOINT"]

REPO = Path(__file__).resolve().parents[1]
DEMO_CONFIG = REPO / "configs" / "companion.toml"
DEMO_ZENOH_ENDPOINT = "tcp/127.0.0.1:7447"


class DemoError(SkelNavError):
    """A demo process failed; the message says which and why."""


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _port_open(host: str, port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex((host, port)) == 0


def _wait(cond, timeout_s: float, what: str, procs: dict[str, subprocess.Popen]) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        for name, p in procs.items():
            if p.poll() is not None:
                raise DemoError(f"{name} exited with code {p.returncode} while waiting for {what}")
        if time.monotonic() > deadline:
            raise DemoError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(0.05)


def _stop(p: subprocess.Popen, sig: int = signal.SIGTERM, timeout_s: float = 15.0) -> None:
    if p.poll() is None:
        p.send_signal(sig)
        try:
            p.wait(timeout_s)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout_s)


def run_demo(
    out_dir: Path,
    *,
    speedup: float = 10.0,
    config: Path = DEMO_CONFIG,
    zenoh_endpoint: str = DEMO_ZENOH_ENDPOINT,
    timeout_s: float = 240.0,
) -> dict[str, Any]:
    """Fly the bundled mission; print and return the analysis (writes run.mcap, figure1.png,
    analysis.json and the three processes' logs in ``out_dir``)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    mcap, png = out_dir / "run.mcap", out_dir / "figure1.png"
    host, port = zenoh_endpoint.split("/", 1)[1].rsplit(":", 1)
    if _port_open(host, int(port)):
        raise DemoError(f"{zenoh_endpoint} is already in use: stop what listens there, or pass --zenoh")
    mav_port = _free_udp_port()
    py = sys.executable
    procs: dict[str, subprocess.Popen] = {}
    logs = {name: open(out_dir / f"{name}.log", "w") for name in ("daemon", "recorder", "vehicle_sim")}  # noqa: SIM115
    try:
        print(f"demo: companion daemon (Zenoh on {zenoh_endpoint}, MAVLink udpin:127.0.0.1:{mav_port})")
        procs["daemon"] = subprocess.Popen(
            [py, "-m", "companion", "run", "--config", str(config), "--once",
             "--mavlink", f"udpin:127.0.0.1:{mav_port}", "--zenoh-listen", zenoh_endpoint],
            cwd=REPO, stdout=logs["daemon"], stderr=subprocess.STDOUT,
        )  # fmt: skip
        _wait(lambda: _port_open(host, int(port)), 60.0, "the daemon's Zenoh endpoint", procs)
        print(f"demo: ground recorder -> {mcap}")
        procs["recorder"] = subprocess.Popen(
            [py, "-m", "ground_tools", "record", "--zenoh-connect", zenoh_endpoint, "--out", str(mcap),
             "--overwrite"],
            cwd=REPO, stdout=logs["recorder"], stderr=subprocess.STDOUT,
        )  # fmt: skip
        time.sleep(1.0)  # the recorder's session and subscriber come up (it also fetches map and plan late)
        print(f"demo: vehicle_sim at {speedup:g}x")
        procs["vehicle_sim"] = subprocess.Popen(
            [py, "-m", "vehicle_sim", "--mavlink", f"udpout:127.0.0.1:{mav_port}",
             "--speedup", f"{speedup:g}"],
            cwd=REPO, stdout=logs["vehicle_sim"], stderr=subprocess.STDOUT,
        )  # fmt: skip
        try:
            code = procs["daemon"].wait(timeout_s)
        except subprocess.TimeoutExpired:
            raise DemoError(
                f"the mission did not end within {timeout_s:g} s (see {out_dir}/daemon.log)"
            ) from None
        if code != 0:
            raise DemoError(f"the daemon exited with code {code}: {_tail(out_dir / 'daemon.log')}")
        time.sleep(0.5)
        _stop(procs["recorder"], signal.SIGINT)
        if procs["recorder"].returncode not in (0, 130):
            raise DemoError(f"the recorder exited with code {procs['recorder'].returncode}")
    finally:
        for name in ("vehicle_sim", "recorder", "daemon"):
            if name in procs:
                _stop(procs[name], signal.SIGINT if name == "recorder" else signal.SIGTERM)
        for f in logs.values():
            f.close()
    rec = read_recording(mcap)
    report, _ = analyze(rec)
    report["plot"] = str(png)
    (out_dir / "analysis.json").write_text(json.dumps(report, indent=1, allow_nan=False))
    plan = rec.plan_payload or {}
    print("\n== SkelNav demo: the mission flown ==")
    print(
        f"plan: {len(plan.get('path_px', []))} path points, {plan.get('length_m', float('nan')):.2f} m, "
        f"{len(plan.get('waypoints_px', []))} waypoints ({plan.get('method')}, "
        f"{plan.get('roadmap', {}).get('vertices')} roadmap vertices)"
    )
    analyze_mod.run(AnalyzeOptions(recording=mcap, plot=png))  # prints the analysis and draws Figure 1
    print(f"files: {mcap}, {png}, {out_dir / 'analysis.json'}, logs in {out_dir}")
    return report


def _tail(path: Path, n: int = 3) -> str:
    with contextlib.suppress(OSError):
        return " | ".join(path.read_text().strip().splitlines()[-n:])
    return ""


def _cmd_demo(args: argparse.Namespace) -> int:
    if not args.speedup > 0:
        raise InputError(f"--speedup must be > 0, got {args.speedup}")

    def on_term(*_: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)
    run_demo(args.out, speedup=args.speedup, zenoh_endpoint=args.zenoh, config=args.config)
    return 0


def add_commands(sub: Any) -> None:
    p = sub.add_parser(
        "demo", help="fly the bundled mission on loopback: simulator, daemon, recorder, analysis"
    )
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default out/demo)")
    p.add_argument("--speedup", type=float, default=10.0, help="simulated seconds per wall second")
    p.add_argument("--zenoh", default=DEMO_ZENOH_ENDPOINT, help="the daemon's Zenoh listen endpoint")
    p.add_argument("--config", type=Path, default=DEMO_CONFIG, help="the companion config to fly")
    p.set_defaults(func=_cmd_demo)
