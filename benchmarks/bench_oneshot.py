"""One-shot latency: a whole ``python -m companion plan`` process, start to exit, as a user asking for one
path waits for it.

Each repeat runs, in turn (interleaved, so that load from other processes hits all alike): the peer, a
Python process that reads the same map with OpenCV and takes scikit-image's Zhang-Suen skeleton of it
(what the classic skeleton alone costs a one-shot process); ``plan`` with each method on the bundled map
and query (configs/companion.toml's start and goal); and a bare interpreter (``python -c pass``) for the
floor. Prints the median wall time of each and its ratio to the peer. The numba cache must be warm (the
first run of a fresh checkout compiles the kernels: docs/architecture.md); one untimed round warms it.

    python benchmarks/bench_oneshot.py [--repeats 7] [--out t.md]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from timing import emit  # benchmarks/timing.py, beside this script

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "companion" / "data" / "default_map.png"
START, GOAL = "13,53", "77,120"
PEER = (
    "import cv2\n"
    "from skimage.morphology import skeletonize\n"
    f"img = cv2.imread({str(MAP)!r}, cv2.IMREAD_GRAYSCALE)\n"
    "skeletonize(img < 128, method='zhang')\n"
)


def commands() -> dict[str, list[str]]:
    py = sys.executable
    out = {"scikit-image Zhang-Suen, one-shot (peer)": [py, "-c", PEER]}
    for method in ("skelunet", "zhang-suen", "astar"):
        plan = [py, "-m", "companion", "plan", "--map", str(MAP), "--start", START, "--goal", GOAL]
        out[f"plan --method {method}"] = [*plan, "--method", method]
    out["python -c pass"] = [py, "-c", "pass"]
    return out


def _wall_s(cmd: list[str]) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, timeout=300)
    return time.perf_counter() - t


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed rounds (default 7)")
    parser.add_argument("--out", type=Path, help="also write the table here")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    cmds = commands()
    for cmd in cmds.values():  # warm the numba cache and the file cache
        _wall_s(cmd)
    times: dict[str, list[float]] = {name: [] for name in cmds}
    for _ in range(args.repeats):
        for name, cmd in cmds.items():
            times[name].append(_wall_s(cmd))
    peer = float(np.median(next(iter(times.values()))))
    lines = ["| one-shot process (median s) | wall | / peer |", "|---|---|---|"]
    for name, ts in times.items():
        med = float(np.median(ts))
        lines.append(f"| {name} | {med:.3f} | {med / peer:.2f}× |")
    emit("\n".join(lines), args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
