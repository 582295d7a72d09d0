"""MAVSDK-Python (the native ``mavsdk`` 4.x binding) flies a five-waypoint mission on the simulator."""

from __future__ import annotations

import asyncio
import math
import threading
import time

import pymap3d
import pytest

from tests.vehicle_sim.support import HOME, free_port

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.mission import MissionAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402
from mavsdk.plugins.mission import MissionItem, MissionPlan  # noqa: E402

WAYPOINTS_NE_M = [(15.0, 0.0), (15.0, 15.0), (0.0, 15.0), (-10.0, 5.0), (5.0, -5.0)]
ALT_M = 10.0
RADIUS_M = 1.0


def _item(north_m: float, east_m: float) -> MissionItem:
    lat, lon, _ = pymap3d.ned2geodetic(north_m, east_m, 0.0, *HOME)
    return MissionItem(
        latitude_deg=float(lat),
        longitude_deg=float(lon),
        relative_altitude_m=ALT_M,
        speed_m_s=5.0,
        is_fly_through=False,
        acceptance_radius_m=RADIUS_M,
    )


async def _fly(port: int) -> tuple[float, float, float]:
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=15.0)
        assert system is not None, "MAVSDK found no autopilot"
        telemetry, action, mission = TelemetryAsync(system), ActionAsync(system), MissionAsync(system)

        async def healthy() -> None:
            async for ok in telemetry.subscribe_health_all_ok():
                if ok:
                    return

        await asyncio.wait_for(healthy(), timeout=15.0)
        await mission.upload_mission(MissionPlan([_item(n, e) for n, e in WAYPOINTS_NE_M]))
        downloaded = await mission.download_mission()
        assert len(downloaded.mission_items) == len(WAYPOINTS_NE_M)
        await action.arm()
        await mission.start_mission()
        deadline = time.monotonic() + 60.0
        while not await mission.is_mission_finished():
            assert time.monotonic() < deadline, "mission did not finish"
            await asyncio.sleep(0.25)

        async def position():
            async for p in telemetry.subscribe_position():
                return p

        pos = await asyncio.wait_for(position(), timeout=5.0)
        return float(pos.latitude_deg), float(pos.longitude_deg), float(pos.relative_altitude_m)


def test_mavsdk_flies_a_five_waypoint_mission(start_sim, gcs_factory) -> None:
    port, watch_port = free_port(), free_port()
    sim = start_sim(
        "--mavlink",
        f"udpout:127.0.0.1:{port}",
        "--mavlink",
        f"udpin:127.0.0.1:{watch_port}",
        "--speedup",
        "6",
    )
    # A pymavlink observer on a second link collects MISSION_ITEM_REACHED while MAVSDK flies.
    watcher = gcs_factory(f"udpout:127.0.0.1:{watch_port}")
    watcher.wait_heartbeat()
    reached: list[int] = []
    stop = threading.Event()

    def watch() -> None:
        while not stop.is_set():
            m = watcher.wait("MISSION_ITEM_REACHED", timeout_s=0.5)
            if m is not None:
                reached.append(int(m.seq))

    t = threading.Thread(target=watch, daemon=True)
    t.start()
    try:
        lat, lon, rel_alt = asyncio.run(_fly(port))
    finally:
        stop.set()
        t.join(timeout=5.0)
    # MAVSDK adds no home item and follows each waypoint with a DO_CHANGE_SPEED (its speed_m_s): ten items,
    # waypoints at even seq. All are flown, in order, from seq 0.
    assert reached == list(range(2 * len(WAYPOINTS_NE_M)))
    n, e, _ = pymap3d.geodetic2ned(lat, lon, HOME[2], *HOME)
    last_n, last_e = WAYPOINTS_NE_M[-1]
    # 1e-7° GLOBAL_POSITION_INT quantisation is ~1 cm: the check is really within the acceptance radius.
    assert math.dist((n, e, rel_alt), (last_n, last_e, ALT_M)) <= RADIUS_M
    log = sim.stop()
    assert "handler errors 0" in log
