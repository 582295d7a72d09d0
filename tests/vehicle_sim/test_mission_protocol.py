"""Mission items, the home-item rule, and the mission protocol state machine (no sockets)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from vehicle_sim.geo import DEFAULT_HOME
from vehicle_sim.mission import (
    Mission,
    MissionItem,
    MissionResult,
    is_home_placeholder,
    item_target_ned,
    validate_item,
)
from vehicle_sim.mission_protocol import MissionServer, SendAck, SendCount, SendItem, SendRequest

HOME = DEFAULT_HOME
A = (0, 255, 190)
B = (1, 250, 1)


def wp(
    seq: int,
    *,
    frame: int = 6,
    command: int = 16,
    lat: float = -35.3632,
    lon: float = 149.1652,
    alt: float = 10.0,
    **kw: float,
) -> MissionItem:
    base = dict(
        seq=seq,
        frame=frame,
        command=command,
        current=0,
        autocontinue=1,
        param1=0.0,
        param2=1.0,
        param3=0.0,
        param4=math.nan,
        lat_deg=lat,
        lon_deg=lon,
        alt_m=alt,
    )
    base.update(kw)
    return MissionItem(**base)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("item", "result"),
    [
        (wp(0), MissionResult.ACCEPTED),
        (wp(0, frame=3), MissionResult.ACCEPTED),
        (wp(0, frame=0, alt=594.0), MissionResult.ACCEPTED),
        (wp(0, frame=5), MissionResult.ACCEPTED),
        (wp(0, frame=1), MissionResult.UNSUPPORTED_FRAME),  # MAV_FRAME_LOCAL_NED
        (wp(0, command=31000), MissionResult.UNSUPPORTED),
        (wp(0, lat=math.nan), MissionResult.INVALID_PARAM5_X),
        (wp(0, lat=91.0), MissionResult.INVALID_PARAM5_X),
        (wp(0, lon=-180.5), MissionResult.INVALID_PARAM6_Y),
        (wp(0, alt=math.inf), MissionResult.INVALID_PARAM7),
        (wp(0, alt=1e6), MissionResult.INVALID_PARAM7),
        (wp(0, param1=-1.0), MissionResult.INVALID_PARAM1),
        (wp(0, param2=math.nan), MissionResult.INVALID_PARAM2),
        (wp(0, command=22, alt=0.0), MissionResult.INVALID_PARAM7),
        (wp(0, command=20, frame=2, lat=math.nan, lon=math.nan, alt=math.nan), MissionResult.ACCEPTED),
        (wp(0, command=178, frame=2, param1=1.0, param2=3.0, alt=math.nan), MissionResult.ACCEPTED),
        (wp(0, command=178, frame=2, param2=-5.0), MissionResult.INVALID_PARAM2),
        (wp(0, mission_type=1), MissionResult.UNSUPPORTED),
    ],
)
def test_validate_item(item: MissionItem, result: MissionResult) -> None:
    assert validate_item(item) == result


def test_home_placeholder_rule() -> None:
    # QGroundControl / MAVProxy: seq 0 is a NAV_WAYPOINT in MAV_FRAME_GLOBAL (0) — home, not flown.
    assert is_home_placeholder(wp(0, frame=0))
    assert is_home_placeholder(wp(0, frame=5))
    # MAVSDK: seq 0 is a real waypoint in frame 6; later frame-0 items are real too.
    assert not is_home_placeholder(wp(0, frame=6))
    assert not is_home_placeholder(wp(0, frame=3))
    assert not is_home_placeholder(wp(1, frame=0))
    assert not is_home_placeholder(wp(0, frame=0, command=22))
    m = Mission((wp(0, frame=0), wp(1), wp(2)))
    assert (m.first_flown_seq, m.flown_count) == (1, 2)
    m = Mission((wp(0), wp(1)))
    assert (m.first_flown_seq, m.flown_count) == (0, 2)
    assert Mission((wp(0, frame=0),)).empty


def test_item_target_frames() -> None:
    rel = item_target_ned(wp(0, lat=HOME.lat_deg, lon=HOME.lon_deg, alt=12.0), HOME, (5.0, 6.0, -1.0))
    assert rel == pytest.approx((0.0, 0.0, -12.0), abs=1e-6)
    absolute = item_target_ned(wp(0, frame=0, lat=HOME.lat_deg, lon=HOME.lon_deg, alt=600.0), HOME, (0, 0, 0))
    assert absolute[2] == pytest.approx(-16.0)
    here = item_target_ned(wp(0, lat=0.0, lon=0.0, alt=3.0), HOME, (5.0, 6.0, -1.0))
    assert here == (5.0, 6.0, -3.0)


class Recorder:
    """A mission store (the autopilot's part) that records every mission set."""

    def __init__(self) -> None:
        self.commits: list[Mission] = []
        self.mission = Mission()

    def set_mission(self, m: Mission) -> None:
        self.commits.append(m)
        self.mission = m


def server(capacity: int = 10) -> tuple[MissionServer, Recorder]:
    rec = Recorder()
    return MissionServer(capacity=capacity, store=rec, timeout_s=1.5, max_retries=3), rec


def upload(ms: MissionServer, items: list[MissionItem], peer=A, t: float = 0.0) -> list:
    outs = ms.on_count(peer, len(items), 0, t)
    for it in items:
        outs = ms.on_item(peer, it, t)
    return outs


def test_upload_requests_each_item_in_order_and_commits_once() -> None:
    ms, rec = server()
    assert ms.on_count(A, 3, 0, 0.0) == [SendRequest(A, 0)]
    assert ms.on_item(A, wp(0), 0.1) == [SendRequest(A, 1)]
    assert ms.on_item(A, wp(1), 0.2) == [SendRequest(A, 2)]
    assert rec.commits == []
    assert ms.on_item(A, wp(2), 0.3) == [SendAck(A, MissionResult.ACCEPTED)]
    assert len(rec.commits) == 1 and len(ms.mission.items) == 3


def test_duplicate_and_out_of_order_items_re_request_the_expected_one() -> None:
    ms, rec = server()
    ms.on_count(A, 3, 0, 0.0)
    ms.on_item(A, wp(0), 0.0)
    assert ms.on_item(A, wp(0), 0.0) == [SendRequest(A, 1)]  # duplicate
    assert ms.on_item(A, wp(2), 0.0) == [SendRequest(A, 1)]  # skipped ahead
    assert ms.on_item(A, wp(1), 0.0) == [SendRequest(A, 2)]
    assert ms.on_item(A, wp(2), 0.0) == [SendAck(A, MissionResult.ACCEPTED)]
    assert [i.seq for i in ms.mission.items] == [0, 1, 2]


def test_bad_item_is_refused_and_the_previous_mission_kept() -> None:
    ms, rec = server()
    upload(ms, [wp(0), wp(1)])
    before = ms.mission
    ms.on_count(A, 3, 0, 0.0)
    ms.on_item(A, wp(0), 0.0)
    assert ms.on_item(A, wp(1, lat=math.nan), 0.0) == [SendAck(A, MissionResult.INVALID_PARAM5_X)]
    assert ms.on_item(A, wp(2), 0.0) == [SendAck(A, MissionResult.ERROR)]  # the upload is over
    assert ms.mission is before and len(rec.commits) == 1


def test_count_zero_clears_and_beyond_capacity_is_no_space() -> None:
    ms, rec = server(capacity=4)
    upload(ms, [wp(0), wp(1)])
    kept = ms.mission
    assert ms.on_count(A, 5, 0, 0.0) == [SendAck(A, MissionResult.NO_SPACE)]
    assert ms.mission is kept and not ms.uploading
    assert ms.on_count(A, 0, 0, 0.0) == [SendAck(A, MissionResult.ACCEPTED)]
    assert ms.mission.items == () and rec.commits[-1].items == ()


def test_timeouts_retransmit_then_abandon_keeping_the_old_mission() -> None:
    ms, _ = server()
    upload(ms, [wp(0)])
    kept = ms.mission
    ms.on_count(A, 2, 0, 10.0)
    ms.on_item(A, wp(0), 10.0)
    assert ms.poll(11.0) == []  # not yet 1.5 s
    assert ms.poll(11.6) == [SendRequest(A, 1)]
    assert ms.poll(13.2) == [SendRequest(A, 1)]
    assert ms.poll(14.8) == [SendRequest(A, 1)]
    assert ms.poll(16.4) == [SendAck(A, MissionResult.OPERATION_CANCELLED)]
    assert ms.mission is kept and not ms.uploading and ms.stats.abandoned == 1


def test_a_late_item_after_a_retransmission_still_completes() -> None:
    ms, _ = server()
    ms.on_count(A, 2, 0, 0.0)
    ms.on_item(A, wp(0), 0.0)
    assert ms.poll(2.0) == [SendRequest(A, 1)]
    assert ms.on_item(A, wp(1), 2.1) == [SendAck(A, MissionResult.ACCEPTED)]


def test_other_peers_are_denied_during_an_upload_and_cancel_works() -> None:
    ms, _ = server()
    ms.on_count(A, 2, 0, 0.0)
    assert ms.on_count(B, 2, 0, 0.0) == [SendAck(B, MissionResult.DENIED)]
    assert ms.on_item(B, wp(0), 0.0) == [SendAck(B, MissionResult.DENIED)]
    ms.on_ack(A, 0)  # the ground station cancels
    assert not ms.uploading and ms.stats.abandoned == 1
    assert ms.on_count(B, 1, 0, 0.0) == [SendRequest(B, 0)]


def test_stray_item_without_upload_is_an_error_and_changes_nothing() -> None:
    ms, rec = server()
    assert ms.on_item(A, wp(0), 0.0) == [SendAck(A, MissionResult.ERROR)]
    assert rec.commits == []


def test_download_is_stateless_and_checks_the_sequence() -> None:
    ms, _ = server()
    upload(ms, [wp(0, frame=0), wp(1), wp(2)])
    assert ms.on_request_list(A, 0) == [SendCount(A, 3)]
    # MAVProxy asks for everything at once, in any order, without a final ACK
    assert ms.on_request(A, 2, 0) == [SendItem(A, ms.mission.items[2])]
    assert ms.on_request(A, 0, 0) == [SendItem(A, ms.mission.items[0])]
    assert ms.on_request(A, 3, 0) == [SendAck(A, MissionResult.INVALID_SEQUENCE)]
    assert ms.on_request_list(A, 1) == [SendCount(A, 0, 1)]  # no fence stored


def test_other_mission_types_are_unsupported_for_upload() -> None:
    ms, _ = server()
    assert ms.on_count(A, 2, 1, 0.0) == [SendAck(A, MissionResult.UNSUPPORTED, 1)]
    assert not ms.uploading


def test_items_are_stored_exactly_as_uploaded() -> None:
    ms, _ = server()
    items = [wp(0, frame=0, current=1), dataclasses.replace(wp(1), param1=2.5)]
    upload(ms, items)
    assert list(ms.mission.items) == items
