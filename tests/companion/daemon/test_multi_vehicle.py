"""Two vehicles, two companions, one ground: every process a Zenoh client of one router on 127.0.0.1.

Two ``vehicle_sim`` (system ids 1 and 2, homes 200 m apart) at ``--speedup 10``, two ``python -m companion
run`` with their own vehicle ids, start cells and goals on the bundled map, a Zenoh router session
(mode ``router``) on a free port, and a ground subscriber on ``skelnav/**``: each vehicle flies its own
mission to the end, and each one's data arrives under its own keys only. The daemons serve on after their
missions (no ``--once``), so that both still answer a late ``get`` however their start-ups interleave, and are
stopped with SIGTERM.
"""

from __future__ import annotations

import math
import signal
from pathlib import Path
from typing import Any

from tests.companion.daemon.support import (
    DaemonProcess,
    ZenohCollector,
    local_port,
    start_sim,
    unique_id,
    write_config,
    zenoh_conf,
)

SPEEDUP = "10"


def test_two_vehicles_through_one_router_keep_to_their_own_keys(tmp_path: Path) -> None:
    import zenoh

    rport = local_port()
    router_ep = f"tcp/127.0.0.1:{rport}"
    router = zenoh.open(zenoh_conf(mode="router", listen=(router_ep,)))
    ground = None
    sims, daemons = [], []
    fleet: dict[str, dict[str, Any]] = {
        unique_id("a"): {"sysid": 1, "lat": -35.363261, "home_px": (13, 53), "goal_px": (77, 120)},
        unique_id("b"): {"sysid": 2, "lat": -35.361461, "home_px": (90, 50), "goal_px": (20, 40)},
    }
    try:
        ground = ZenohCollector(mode="client", connect=(router_ep,))
        for vid, v in fleet.items():
            port = local_port()
            sims.append(
                start_sim(
                    "--mavlink",
                    f"udpout:127.0.0.1:{port}",
                    "--speedup",
                    SPEEDUP,
                    "--system-id",
                    str(v["sysid"]),
                    "--home-lat-deg",
                    str(v["lat"]),
                )  # fmt: skip
            )
            cfg = write_config(
                tmp_path / f"{vid}.toml",
                url=f"udpin:127.0.0.1:{port}",
                vehicle_id=vid,
                zenoh={"mode": "client", "connect": [router_ep], "listen": []},
                mission={"goal_px": list(v["goal_px"])},
                placement={"home_px": list(v["home_px"]), "heading_deg": 0.0},
            )
            daemons.append(DaemonProcess("run", "--config", str(cfg)))
        for vid in fleet:
            ground.wait_event(vid, "mission_done", 90.0)
        # a ground tool joining late gets both maps and plans through the router
        for what in ("map", "plan"):
            replies = ground.get(f"skelnav/*/{what}")
            assert sorted(k for k, _ in replies if k.split("/")[1] in fleet) == sorted(
                f"skelnav/{vid}/{what}" for vid in fleet
            ), what
            assert all(body["vehicle_id"] == k.split("/")[1] for k, body in replies)
        for d in daemons:
            d.send_signal(signal.SIGTERM)
        for d in daemons:
            assert d.wait(30.0) == 0, d.stderr
            assert "Traceback" not in d.stderr
        samples = ground.snapshot()
        for vid, v in fleet.items():
            mine = [s for s in samples if s.key.startswith(f"skelnav/{vid}/")]
            assert all(s.body["vehicle_id"] == vid for s in mine), vid
            kinds = [s.body["kind"] for s in mine if s.key.endswith("/events")]
            assert "mission_done" in kinds and "fault" not in kinds, (vid, kinds)
            connected = next(
                s.body for s in mine if s.key.endswith("/events") and s.body["kind"] == "connected"
            )
            assert f"vehicle system {v['sysid']} " in connected["message"]
            (plan,) = [s.body for s in mine if s.key.endswith("/plan")]
            items = next(
                s.body["items"] for s in mine if s.key.endswith("/events") and s.body["kind"] == "upload_done"
            )
            reached = [
                s.body["seq"]
                for s in mine
                if s.key.endswith("/events") and s.body["kind"] == "waypoint_reached"
            ]
            assert reached == list(range(1, items)), (vid, reached)  # each flown item, once, in order
            assert plan["start_px"] == list(v["home_px"]) and plan["goal_px"] == list(v["goal_px"])
            poses = [s.body for s in mine if s.key.endswith("/telemetry/pose")]
            assert len(poses) > 50
            assert all(abs(p["lat_deg"] - v["lat"]) < 5e-4 for p in poses)  # within ~55 m of its own home
            for p, want in ((poses[0], v["home_px"]), (poses[-1], v["goal_px"])):
                assert math.hypot(p["pos_px"][0] - want[0], p["pos_px"][1] - want[1]) < 8.0, (
                    vid,
                    p["pos_px"],
                )
        a, b = fleet
        pa = [s.body["pos_px"] for s in samples if s.key == f"skelnav/{a}/telemetry/pose"]
        pb = [s.body["pos_px"] for s in samples if s.key == f"skelnav/{b}/telemetry/pose"]
        assert math.dist(pa[0], pb[0]) > 50 and math.dist(pa[-1], pb[-1]) > 50
    finally:
        for d in daemons:
            d.stop()
        for sim in sims:
            sim.stop()
        if ground is not None:
            ground.close()
        router.close()
