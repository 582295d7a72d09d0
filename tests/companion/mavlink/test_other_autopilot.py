"""The companion's upload against an autopilot that is not vehicle_sim: MAVSDK's own mission server
(MAVSDK-Python configured as an AUTOPILOT component, its MissionRawServer and TelemetryServer plugins, C++
inside). ``python -m companion upload`` plans, uploads and downloads to check; the server's received items
must be exactly the mission the companion built."""

from __future__ import annotations

import asyncio
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from companion.mavlink.mission_items import MissionItem
from companion.mavlink.wpl import read_wpl

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.mission_raw_server import MissionRawServerAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry_server import TelemetryServerAsync  # noqa: E402
from mavsdk.plugins.telemetry_server import Position  # noqa: E402

REPO = Path(__file__).resolve().parents[3]
# At altitude 0: MAVSDK 4.1's TelemetryServer.publish_home sends HOME_POSITION.altitude = 0 whatever it is
# given (seen on the wire with pymavlink), and the placement depends on the home altitude.
HOME = (47.397742, 8.545594, 0.0)


def _port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _autopilot(port: int, stop: threading.Event, out: list) -> None:
    cfg = Configuration.create_with_component_type(ComponentType.AUTOPILOT)
    async with Mavsdk(cfg) as sdk:
        await sdk.add_any_connection(f"udpout://127.0.0.1:{port}")
        server = await sdk.server_component()
        mission, telemetry = MissionRawServerAsync(server), TelemetryServerAsync(server)

        async def incoming() -> None:
            async for _result, plan in mission.subscribe_incoming_mission():
                out.append(list(plan.mission_items))
                return

        task = asyncio.ensure_future(incoming())
        for _ in range(300):  # at most 60 s; the companion waits for HOME_POSITION
            if stop.is_set():
                break
            await telemetry.publish_home(Position(HOME[0], HOME[1], HOME[2], 0.0))
            await asyncio.sleep(0.2)
        await asyncio.sleep(1.0)  # the companion's check (a download) after the upload
        task.cancel()


def _same(ours: MissionItem, theirs) -> bool:
    return (
        (ours.seq, ours.frame, ours.command, ours.autocontinue, ours.x_int, ours.y_int)
        == (theirs.seq, theirs.frame, theirs.command, theirs.autocontinue, theirs.x, theirs.y)
        and abs(ours.alt_m - theirs.z) < 1e-3
        and all(
            abs(a - b) < 1e-6 or (a != a and b != b)  # NaN (param4: keep the heading) equals NaN
            for a, b in zip(
                (ours.param1, ours.param2, ours.param3, ours.param4),
                (theirs.param1, theirs.param2, theirs.param3, theirs.param4),
                strict=True,
            )
        )
    )


def test_upload_to_mavsdk_mission_server(tmp_path: Path) -> None:
    port = _port()
    stop, received = threading.Event(), []
    t = threading.Thread(target=lambda: asyncio.run(_autopilot(port, stop, received)), daemon=True)
    t.start()
    args = ["--map", "companion/data/default_map.png", "--start", "13,53", "--goal", "77,120"]
    try:
        up = subprocess.run(
            [sys.executable, "-m", "companion", "upload", *args, "--mavlink", f"udpin:127.0.0.1:{port}",
             "--timeout-s", "20"],
            cwd=REPO, capture_output=True, text=True, timeout=90,
        )  # fmt: skip
    finally:
        stop.set()
        t.join(timeout=20)
    assert up.returncode == 0, up.stderr
    assert "uploaded and checked" in up.stdout
    assert len(received) == 1
    # The same plan written as a file with the same placement (the start cell at home) is the reference.
    f = tmp_path / "m.waypoints"
    dry = subprocess.run(
        [sys.executable, "-m", "companion", "upload", *args, "--dry-run", str(f), "--home",
         f"{HOME[0]},{HOME[1]},{HOME[2]}"],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert dry.returncode == 0, dry.stderr
    ours = read_wpl(f)
    theirs = received[0]
    assert len(theirs) == len(ours) > 4
    bad = [(a, b) for a, b in zip(ours, theirs, strict=True) if not _same(a, b)]
    assert not bad, [(a, (b.seq, b.frame, b.command, b.x, b.y, b.z)) for a, b in bad[:3]]
