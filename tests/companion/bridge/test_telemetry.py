"""TelemetryBridge on a real Zenoh session (loopback only, no endpoints): it publishes each vehicle pose, and
close() stops it cleanly while the MAVLink receive thread is still delivering (a put racing the undeclare
used to raise inside zenoh, "already mutably borrowed", on a daemon's SIGTERM)."""

from __future__ import annotations

import json
import threading
import time
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.bridge.payloads import Keys
from companion.bridge.telemetry import TelemetryBridge
from companion.mavlink.link import LinkHealth
from tests.companion.daemon.support import zenoh_conf


class _Link:
    """The part of MavLink the bridge uses: listeners, the latest message of a type, the link health."""

    target_component = 1

    def __init__(self) -> None:
        self.listeners: list[Any] = []

    def add_listener(self, fn: Any) -> None:
        self.listeners.append(fn)

    def remove_listener(self, fn: Any) -> None:
        self.listeners.remove(fn)

    def latest(self, _type: str) -> None:
        return None

    def health(self) -> LinkHealth:
        return LinkHealth(True, 0.1, 10, 0, 0)


def _pose_msg(t_ms: int) -> Any:
    return mavlink.MAVLink_global_position_int_message(
        t_ms, -353632610, 1491652300, 584000, 10000, 100, -50, 0, 9000
    )


def test_publishes_poses_and_close_stops_a_delivering_receive_thread() -> None:
    import zenoh

    session = zenoh.open(zenoh_conf())
    got: list[dict[str, Any]] = []
    keys = Keys("bridge-test")
    sub = session.declare_subscriber(keys.pose, lambda s: got.append(json.loads(s.payload.to_bytes())))
    try:
        link = _Link()
        bridge = TelemetryBridge(link, session, keys)  # type: ignore[arg-type]
        assert link.listeners == [bridge._on_message]
        bridge._on_message(_pose_msg(1000))
        deadline = time.monotonic() + 5.0
        while not got and time.monotonic() < deadline:
            time.sleep(0.01)
        assert got and got[0]["vehicle_id"] == "bridge-test"
        assert abs(got[0]["lat_deg"] + 35.363261) < 1e-9 and got[0]["alt_rel_m"] == 10.0

        errors: list[BaseException] = []
        running, stop = threading.Event(), threading.Event()

        def deliver() -> None:  # the receive thread: poses as fast as it can, through close() and after
            running.set()
            for t_ms in range(2000, 2_000_000):
                if stop.is_set():
                    return
                try:
                    bridge._on_message(_pose_msg(t_ms))
                except BaseException as exc:  # noqa: BLE001 - collected for the assertion below
                    errors.append(exc)
                    return

        rx = threading.Thread(target=deliver, daemon=True)
        rx.start()
        assert running.wait(5.0)
        time.sleep(0.05)
        bridge.close()
        time.sleep(0.05)  # deliveries go on after close(), as the receive thread's last ones may
        stop.set()
        rx.join(10.0)
        assert not rx.is_alive()
        assert errors == []
        assert link.listeners == []  # the link no longer calls the bridge
        published = bridge.published["pose"]
        bridge._on_message(_pose_msg(300000))  # a call already under way when close() ran: no put
        assert bridge.published["pose"] == published
    finally:
        sub.undeclare()
        session.close()
