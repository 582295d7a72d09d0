"""Faults between the companion and a real ``vehicle_sim`` over real UDP: a lossy link, failed uploads, a link
that drops in flight, a companion killed and restarted in flight, bad input, signals, MAVLink signing.

The simulator runs at ``--speedup 10``; the companion is the real daemon (``python -m companion``) or its
``MissionClient`` on a real :class:`~companion.mavlink.link.MavLink`; a :class:`UdpRelay` between them drops
datagrams with a seeded RNG or cuts the link for a while.
"""

from __future__ import annotations

import math
import select
import signal
import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pymap3d
import pytest

from companion.mavlink.link import MavLink
from companion.mavlink.mission_client import MissionClient, MissionError, MissionProtocolTiming
from companion.mavlink.mission_items import MAV_CMD_NAV_WAYPOINT, MissionItem, path_mission
from tests.companion.daemon.support import (
    DEFAULT_HOME_PX,
    DaemonProcess,
    UdpRelay,
    ZenohCollector,
    local_port,
    start_sim,
    unique_id,
    vehicle_config,
    wait_until,
    write_config,
    zenoh_port,
)
from tests.vehicle_sim.support import HOME, Gcs

SPEEDUP = "10"


def _circle_mission(n_waypoints: int, *, radius_m: float = 8.0) -> list[MissionItem]:
    """A path mission (home, take-off, speed, ``n_waypoints`` on a circle around HOME, land)."""
    wps = []
    for i in range(n_waypoints):
        a = 2 * math.pi * i / n_waypoints
        lat, lon, _ = pymap3d.ned2geodetic(radius_m * math.cos(a), radius_m * math.sin(a), 0.0, *HOME)
        wps.append((float(lat), float(lon)))
    return path_mission(wps, home_geo=HOME, alt_rel_m=3.0, speed_m_s=2.0, end="land")


def _same(a: list[MissionItem], b: list[MissionItem]) -> bool:
    return len(a) == len(b) and all(x.same_as(y) for x, y in zip(a, b, strict=True))


@pytest.fixture
def relayed_link() -> Iterator[tuple[MavLink, UdpRelay]]:
    """A simulator behind a relay (20 % loss each way, seed 7) and the companion's MavLink on the other
    side; everything is stopped at teardown."""
    cport = local_port()
    link = MavLink(f"udpin:127.0.0.1:{cport}")
    relay = UdpRelay(cport, loss=0.2, seed=7)
    sim = start_sim("--mavlink", f"udpout:127.0.0.1:{relay.vehicle_port}", "--speedup", SPEEDUP)
    try:
        link.wait_heartbeat(15.0)
        yield link, relay
    finally:
        link.close()
        relay.close()
        sim.stop()


def test_lossy_upload_retries_through_20pct_loss(relayed_link: tuple[MavLink, UdpRelay]) -> None:
    link, relay = relayed_link
    items = _circle_mission(28)
    assert len(items) == 32
    client = MissionClient(link, MissionProtocolTiming(timeout_s=0.25, retries=10))
    t0 = time.monotonic()
    client.upload(items)
    got = client.verify(items)
    took_s = time.monotonic() - t0
    assert _same(items, got)
    assert client.last_upload_retries > 0  # the loss did cost retries ...
    c = relay.counts
    for way in ("up", "down"):  # ... and about a fifth of the datagrams, never the whole stream
        assert 0.1 < c[f"{way}_dropped"] / c[f"{way}_in"] < 0.3, c
    assert took_s < 30.0


def test_nacked_upload_keeps_the_previous_mission(relayed_link: tuple[MavLink, UdpRelay]) -> None:
    link, relay = relayed_link
    relay.loss = 0.0
    client = MissionClient(link, MissionProtocolTiming(timeout_s=0.3, retries=10))
    a = _circle_mission(5)
    client.upload(a)
    bad = _circle_mission(8)
    k = 6
    bad[k] = MissionItem(k, bad[k].frame, MAV_CMD_NAV_WAYPOINT, param1=7200.0, lat_deg=bad[k].lat_deg,
                         lon_deg=bad[k].lon_deg, alt_m=bad[k].alt_m)  # fmt: skip  # hold 2 h: > 3600 s
    with pytest.raises(MissionError, match="MAV_MISSION_INVALID_PARAM1") as err:
        client.upload(bad)
    assert err.value.result == 6
    assert _same(a, client.download())


def test_upload_cut_mid_way_keeps_the_previous_mission(relayed_link: tuple[MavLink, UdpRelay]) -> None:
    link, relay = relayed_link
    relay.loss = 0.0
    client = MissionClient(link, MissionProtocolTiming(timeout_s=0.3, retries=4))
    a = _circle_mission(5)
    client.upload(a)
    relay.pause_when = lambda m: m.get_type() == "MISSION_ITEM_INT" and m.seq >= 20
    with pytest.raises(MissionError, match="no answer from the vehicle") as err:
        client.upload(_circle_mission(36))
    assert err.value.result is None
    relay.pause_when = None
    relay.resume()
    assert _same(a, client.download())


# -- the daemon in flight -------------------------------------------------------------------------------
class Flight:
    """A simulator behind a relay, a Zenoh collector the daemon connects to, and the daemon's config.

    The simulator's GCS failsafe (5 s of ground-link silence, as ArduPilot's FS_GCS_TIMEOUT) is moved to
    20 s here: these tests cut the companion off for 5 s or restart it, and check that the *companion*
    rides that out; the failsafe's own behaviour is vehicle_sim's to test.
    """

    def __init__(
        self,
        tmp: Path,
        *,
        speed_m_s: float = 0.25,
        autopilot: dict[str, float] | None = None,
        mavlink: dict[str, Any] | None = None,
    ):
        self.cport = local_port()
        self.zport = zenoh_port()
        self.vehicle_id = vehicle_id = unique_id("fault")
        self.relay = UdpRelay(self.cport)
        self.zenoh = ZenohCollector(listen=(f"tcp/127.0.0.1:{self.zport}",))
        self.daemons: list[DaemonProcess] = []
        vcfg = vehicle_config(tmp / "vehicle.toml", **{"gcs_timeout_s": 20.0, **(autopilot or {})})
        self.sim = start_sim(
            "--mavlink", f"udpout:127.0.0.1:{self.relay.vehicle_port}", "--speedup", SPEEDUP,
            "--vehicle-config", str(vcfg),
        )  # fmt: skip
        self.config = write_config(
            tmp / "companion.toml",
            url=f"udpin:127.0.0.1:{self.cport}",
            vehicle_id=vehicle_id,
            zenoh={"mode": "peer", "connect": [f"tcp/127.0.0.1:{self.zport}"], "listen": []},
            mission={"speed_m_s": speed_m_s},
            mavlink=mavlink,
        )

    def daemon(self, *args: str) -> DaemonProcess:
        d = DaemonProcess("run", "--config", str(self.config), *args)
        self.daemons.append(d)
        return d

    def away_px(self) -> float:
        """How far the latest pose is from the home cell, in cells (0 before any pose)."""
        key = f"skelnav/{self.vehicle_id}/telemetry/pose"
        poses = [s.body for s in self.zenoh.snapshot() if s.key == key and s.body.get("pos_px")]
        return math.dist(poses[-1]["pos_px"], DEFAULT_HOME_PX) if poses else 0.0

    def wait_event(self, kind: str, timeout_s: float) -> dict:
        return self.zenoh.wait_event(self.vehicle_id, kind, timeout_s)

    def close(self) -> None:
        for d in self.daemons:
            d.stop()
        self.sim.stop()
        self.relay.close()
        self.zenoh.close()


@pytest.fixture
def flight(tmp_path: Path) -> Iterator[Flight]:
    f = Flight(tmp_path)
    try:
        yield f
    finally:
        f.close()


def test_link_drop_in_flight_is_ridden_out(flight: Flight) -> None:
    d = flight.daemon("--once")
    flight.wait_event("takeoff", 60.0)
    time.sleep(0.5)
    flight.relay.pause()
    t_cut = time.time()
    time.sleep(5.0)
    flight.relay.resume()
    assert d.wait(90.0) == 0, d.stderr
    events = flight.zenoh.events(flight.vehicle_id)
    kinds = [e["kind"] for e in events]
    assert "link_lost" in kinds and "link_restored" in kinds, kinds
    i_lost, i_back = kinds.index("link_lost"), kinds.index("link_restored")
    assert kinds.index("takeoff") < i_lost < i_back < kinds.index("mission_done")
    # HEARTBEAT_TIMEOUT_S (3 s) after the last heartbeat, which came 0-1 s before the cut (margin for load)
    assert 1.5 < events[i_lost]["t_wall_s"] - t_cut < 5.0
    assert "fault" not in kinds, events
    assert any("no heartbeat from the vehicle" in line for line in d.lines)
    assert len(flight.relay.sent("MISSION_COUNT")) == 1  # one upload: the mission was kept, not re-sent
    assert kinds.count("upload_done") == 1


def test_link_lost_past_the_vehicle_failsafe_ends_in_a_fault(tmp_path: Path) -> None:
    """Cut 8 s with the vehicle's own failsafe at 5 s: it holds, returns to launch and lands by itself. The
    companion says so and exits 1 once the vehicle has disarmed, rather than waiting out the mission's
    half-hour timeout (regression: it waited for a mission end that could no longer come)."""
    f = Flight(tmp_path, autopilot={"gcs_timeout_s": 5.0, "rtl_alt_m": 3.0})  # RTL at 3 m: a short descent
    try:
        d = f.daemon("--once")
        f.wait_event("takeoff", 60.0)
        time.sleep(0.5)
        f.relay.pause()
        time.sleep(8.0)
        f.relay.resume()
        assert d.wait(60.0) == 1, d.stderr
        faults = [e["message"] for e in f.zenoh.events(f.vehicle_id) if e["kind"] == "fault"]
        assert any("left AUTO for RTL" in m for m in faults), faults
        assert any("disarmed in RTL before its mission ended" in m for m in faults), faults
        assert "mission_done" not in f.zenoh.kinds(f.vehicle_id)
        assert "Traceback" not in d.stderr
        assert len(f.relay.sent("MISSION_COUNT")) == 1
    finally:
        f.close()


def test_upload_cut_before_take_off_exits_1_without_arming(tmp_path: Path) -> None:
    """The link dies in the middle of the first upload: a link fault (exit 1, ``upload_failed``), not "no
    path" (exit 3, regression), and the vehicle is never armed."""
    flight = Flight(tmp_path, mavlink={"mission_timeout_s": 0.3, "mission_retries": 3})
    try:
        flight.relay.pause_when = lambda m: m.get_type() == "MISSION_ITEM_INT" and m.seq >= 4
        d = flight.daemon("--once")
        rc = d.wait(60.0)
        failed = flight.wait_event("upload_failed", 5.0)
        assert "no answer from the vehicle" in failed["message"]
        assert rc == 1, d.stderr
        assert "Traceback" not in d.stderr
        assert not flight.relay.sent("COMMAND_LONG", cond=lambda m: m.command == 400)  # no ARM tried
    finally:
        flight.close()


def test_restart_in_flight_resumes_without_upload_or_arming(flight: Flight) -> None:
    first = flight.daemon("--once")
    flight.wait_event("takeoff", 60.0)
    wait_until(lambda: flight.away_px() > 20.0, 30.0, "the vehicle 20 cells on its way")
    first.kill()  # SIGKILL: no clean-up at all
    t_kill = time.time()
    assert len(flight.relay.sent("MISSION_COUNT")) == 1
    assert {400, 22, 300} <= {m.command for m in flight.relay.sent("COMMAND_LONG")}  # the first one flew
    second = flight.daemon("--once")
    resumed = flight.wait_event("mission_resumed", 30.0)
    assert resumed["items"] == flight.wait_event("upload_done", 1.0)["items"]  # the first one's mission
    assert second.wait(90.0) == 0, second.stderr
    assert flight.relay.sent("MISSION_REQUEST_LIST", since=t_kill)  # it read the mission back ...
    assert flight.relay.sent("MISSION_COUNT", since=t_kill) == []  # ... and never uploaded one
    commands = [m.command for m in flight.relay.sent("COMMAND_LONG", since=t_kill)]
    for never in (400, 22, 300):  # ARM_DISARM, NAV_TAKEOFF, MISSION_START
        assert never not in commands, commands
    later = [e["kind"] for e in flight.zenoh.events(flight.vehicle_id) if e["t_wall_s"] >= t_kill]
    assert "mission_done" in later and "takeoff" not in later, later


# -- bad input: exit 2 before the vehicle is touched ------------------------------------------------------
def _bad_map(tmp: Path) -> Path:
    p = tmp / "broken.png"
    p.write_bytes(b"this is not a PNG image\n")
    return p


BAD_INPUT: dict[str, tuple[dict[str, Any], list[str], str]] = {
    "bad map file": ({"map_file": _bad_map}, [], "broken.png"),
    "unknown config key": ({"mavlink": {"retry_forever": True}}, [], "unknown key mavlink.retry_forever"),
    "bad url": ({"url": "udpout:127.0.0.1"}, [], "bad MAVLink URL"),
    "goal in an obstacle": ({}, ["--goal", "1,1"], "lies in an obstacle"),
    "goal outside the map": ({}, ["--goal", "500,20"], "goal"),
}


def _vehicle_port() -> socket.socket:
    """A UDP socket where the vehicle would be: a daemon that opened its link (``udpout`` to here) sends its
    first HEARTBEAT at once."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", local_port()))
    return sock


def _config_for(case: str, tmp: Path, port: int) -> Path:
    kw = dict(BAD_INPUT[case][0]) if case in BAD_INPUT else {}
    if "map_file" in kw:
        kw["map_file"] = kw["map_file"](tmp)
    url = kw.pop("url", f"udpout:127.0.0.1:{port}")
    return write_config(tmp / "c.toml", url=str(url), **kw)


@pytest.mark.parametrize("case", list(BAD_INPUT))
def test_bad_input_exits_2_before_touching_the_vehicle(case: str, tmp_path: Path) -> None:
    _, args, needle = BAD_INPUT[case]
    sock = _vehicle_port()
    d = None
    try:
        cfg = _config_for(case, tmp_path, sock.getsockname()[1])
        d = DaemonProcess("run", "--config", str(cfg), "--once", *args)
        rc = d.wait(60.0)
        assert rc == 2, d.stderr
        assert len(d.lines) == 1 and d.lines[0].startswith("error: "), d.lines
        assert needle in d.lines[0]
        assert "Traceback" not in d.stderr
        ready, _, _ = select.select([sock], [], [], 0.3)
        assert not ready, "the companion sent something to the vehicle"
    finally:
        if d is not None:
            d.stop()
        sock.close()


def test_good_input_does_reach_the_vehicle_port(tmp_path: Path) -> None:
    """The control of the test above: the same set-up with a good config does send to the vehicle."""
    sock = _vehicle_port()
    d = None
    try:
        cfg = _config_for("good", tmp_path, sock.getsockname()[1])
        d = DaemonProcess("run", "--config", str(cfg), "--once")
        ready, _, _ = select.select([sock], [], [], 30.0)
        assert ready, d.stderr
        data = sock.recv(65535)
        assert data[:1] == b"\xfd"  # a MAVLink 2 packet (its HEARTBEAT)
    finally:
        if d is not None:
            d.stop()
        sock.close()


# -- signals in flight ------------------------------------------------------------------------------------
def _wait(gcs: Gcs, mtype: str, timeout_s: float, cond: Callable[[Any], bool] | None = None) -> Any:
    """``gcs.wait`` with the message typed as what it is (a pymavlink message, or None)."""
    return gcs.wait(mtype, timeout_s=timeout_s, cond=cond)


def _tcp_gcs(port: int) -> Gcs:
    deadline = time.monotonic() + 15.0
    while True:  # the simulator's TCP server may still be starting
        try:
            return Gcs(f"tcp:127.0.0.1:{port}")
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_in_flight_leaves_the_vehicle_loitering(signum: int, tmp_path: Path) -> None:
    cport, tport, zport = local_port(), zenoh_port(), zenoh_port()
    vid = unique_id("signal")
    zen = ZenohCollector(listen=(f"tcp/127.0.0.1:{zport}",))
    sim = start_sim(
        "--mavlink", f"udpout:127.0.0.1:{cport}", "--mavlink", f"tcpin:127.0.0.1:{tport}",
        "--speedup", SPEEDUP,
    )  # fmt: skip
    cfg = write_config(
        tmp_path / "c.toml",
        url=f"udpin:127.0.0.1:{cport}",
        vehicle_id=vid,
        zenoh={"mode": "peer", "connect": [f"tcp/127.0.0.1:{zport}"], "listen": []},
        mission={"speed_m_s": 0.5},
    )
    d = DaemonProcess("run", "--config", str(cfg), "--once")
    gcs = None
    try:
        gcs = _tcp_gcs(tport)
        zen.wait_event(vid, "takeoff", 60.0)
        time.sleep(0.5)
        d.send_signal(signum)
        rc = d.wait(20.0)
        assert rc in (0, 130), d.stderr
        assert "Traceback" not in d.stderr
        stopped = zen.wait_event(vid, "stopped", 5.0)
        assert "LOITER" in stopped["message"]
        # The TCP stream is read in order from where the test left it: skip to the first armed LOITER.
        hb = _wait(
            gcs,
            "HEARTBEAT",
            10.0,
            lambda m: m.get_srcComponent() == 1 and m.custom_mode == 5 and m.base_mode & 128,
        )
        assert hb is not None, "the vehicle never reported an armed LOITER"
        t_boot_ms = None
        while True:  # it holds there, in the air, for 2 s of wall clock (20 s simulated)
            pos = _wait(gcs, "GLOBAL_POSITION_INT", 3.0)
            assert pos is not None
            assert pos.relative_alt > 1500, pos  # mm above home: still at ~2 m
            t_boot_ms = pos.time_boot_ms if t_boot_ms is None else t_boot_ms
            if pos.time_boot_ms - t_boot_ms > 20000:
                break
        hb = _wait(gcs, "HEARTBEAT", 3.0, lambda m: m.get_srcComponent() == 1)
        assert hb is not None and hb.custom_mode == 5 and hb.base_mode & 128, hb
    finally:
        d.stop()
        if gcs is not None:
            gcs.close()
        sim.stop()
        zen.close()


# -- MAVLink 2 signing ------------------------------------------------------------------------------------
def test_signed_link_flies_and_a_wrong_key_is_refused(tmp_path: Path) -> None:
    key = tmp_path / "signing.key"
    key.write_text("a1" * 32 + "\n")
    wrong = tmp_path / "wrong.key"
    wrong.write_text("b2" * 32 + "\n")
    cport = local_port()
    sim = start_sim("--mavlink", f"udpout:127.0.0.1:{cport}", "--speedup", SPEEDUP, "--signing-key", str(key))
    try:
        bad_cfg = write_config(
            tmp_path / "wrong.toml",
            url=f"udpin:127.0.0.1:{cport}",
            mavlink={"signing_key_file": wrong, "connect_timeout_s": 3.0},
        )
        bad = DaemonProcess("run", "--config", str(bad_cfg), "--once")
        assert bad.wait(30.0) == 1, bad.stderr
        assert "Traceback" not in bad.stderr
        assert bad.lines[-1].startswith("error: no heartbeat"), bad.lines
        assert "refused for their signature" in bad.lines[-1]
        cfg = write_config(
            tmp_path / "signed.toml", url=f"udpin:127.0.0.1:{cport}", mavlink={"signing_key_file": key}
        )
        good = DaemonProcess("run", "--config", str(cfg), "--once")
        assert good.wait(90.0) == 0, good.stderr
        assert any("mission complete" in line for line in good.lines), good.lines
    finally:
        summary = sim.stop()
    bad_sigs = int(summary.split("bad signatures ", 1)[1].split(",", 1)[0])
    assert bad_sigs > 0, summary  # the wrong key's packets reached the simulator and were refused there
