"""The companion's mission-protocol client: upload, download and verify a mission over MISSION_INT.

Upload (MAVLink mission protocol): MISSION_COUNT → the vehicle asks for each item with MISSION_REQUEST_INT
(or the legacy MISSION_REQUEST) → MISSION_ITEM_INT → the vehicle's MISSION_ACK. Every step waits
``timeout_s`` (the spec's 1.5 s by default); on a timeout the client sends its last message again (the count
before any request, else the last item), up to ``retries`` times in a row: the count of retries starts again
after each step that makes progress, so a lossy link costs time, not the upload. A requested item is
always the one sent, in whatever order the vehicle asks. A NACK ends the upload with a MissionError naming
the MAV_MISSION_RESULT; a failed or abandoned upload sends MISSION_ACK(OPERATION_CANCELLED), so a vehicle
that keeps its mission until an upload completes (ArduPilot, ``vehicle_sim``) keeps its previous one.

Download: MISSION_REQUEST_LIST → MISSION_COUNT → MISSION_REQUEST_INT for each item in order → MISSION_ACK.
"""

from __future__ import annotations

import contextlib
import functools
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from companion.errors import SkelNavError
from companion.mavlink.link import MavLink, mavlink
from companion.mavlink.mission_items import MissionItem

__all__ = [
    "MissionClient",
    "MissionError",
    "MISSION_RESULT_NAMES",
    "MissionProtocolTiming",
    "encode_mission_item",
]

MISSION_RESULT_NAMES = {
    k: v.name for k, v in mavlink.enums["MAV_MISSION_RESULT"].items() if "ENUM_END" not in v.name
}
_MISSION_TYPE = mavlink.MAV_MISSION_TYPE_MISSION


class MissionError(SkelNavError):
    """An upload or download that failed; ``result`` is the vehicle's MAV_MISSION_RESULT, or None when it
    stopped answering."""

    def __init__(self, message: str, result: int | None = None) -> None:
        super().__init__(message)
        self.result = result


@dataclass(frozen=True)
class MissionProtocolTiming:
    """How long each protocol step waits for the vehicle, and how often it is tried again."""

    timeout_s: float = 1.5
    retries: int = 5

    def __post_init__(self) -> None:
        if not 0.01 <= self.timeout_s <= 60.0:
            raise ValueError(f"mission timeout must be in [0.01, 60] s, got {self.timeout_s!r}")
        if not 0 <= self.retries <= 100:
            raise ValueError(f"mission retries must be in 0..100, got {self.retries!r}")


def encode_mission_item(
    mav, *, item: MissionItem, target: tuple[int, int]
):  # -> MAVLink_mission_item_int_message
    """``item`` as a MISSION_ITEM_INT to ``target`` (system, component), built by pymavlink object ``mav``
    (a connection's ``.mav``, or the dialect module itself for an unpacked message)."""
    return mav.mission_item_int_encode(
        target[0],
        target[1],
        item.seq,
        item.frame,
        item.command,
        item.current,
        item.autocontinue,
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        item.x_int,
        item.y_int,
        item.alt_m,
        _MISSION_TYPE,
    )


def _encode_request(mav, *, target: tuple[int, int], seq: int):  # -> MAVLink_mission_request_int_message
    return mav.mission_request_int_encode(target[0], target[1], seq, _MISSION_TYPE)


def _decode_item(msg) -> MissionItem:
    return MissionItem(
        seq=int(msg.seq),
        frame=int(msg.frame),
        command=int(msg.command),
        param1=float(msg.param1),
        param2=float(msg.param2),
        param3=float(msg.param3),
        param4=float(msg.param4),
        lat_deg=int(msg.x) / 1e7,
        lon_deg=int(msg.y) / 1e7,
        alt_m=float(msg.z),
        current=int(msg.current),
        autocontinue=int(msg.autocontinue),
    )


_UPLOAD_REPLIES = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")


class _Upload:
    """One upload's state; :meth:`on_message` runs on the link's receive thread, the rest on the caller's."""

    def __init__(self, link: MavLink, items: list[MissionItem], target: tuple[int, int]) -> None:
        self.link, self.items, self.target = link, items, target
        self.n = len(items)
        self.highest = -1  # the highest seq the vehicle asked for
        self.finished = threading.Event()
        self.refused: int | None = None  # the MAV_MISSION_RESULT of a NACK
        self.ambiguous = False
        self.resent_final = False
        self.last_activity_s = time.monotonic()
        self._lock = threading.Lock()
        ts, tc = target
        self._last: Callable[[Any], Any] = lambda mav: mav.mission_count_encode(ts, tc, self.n, _MISSION_TYPE)

    def start(self) -> None:
        self.last_activity_s = time.monotonic()
        self.link.send(self._last)

    def repeat(self) -> None:
        """After a timeout: the last message again (the count, or the last item sent)."""
        with self._lock:
            self.resent_final = self.highest == self.n - 1
            last = self._last
        self.last_activity_s = time.monotonic()
        self.link.send(last)

    def on_message(self, m: Any) -> None:
        if getattr(m, "mission_type", _MISSION_TYPE) != _MISSION_TYPE or self.finished.is_set():
            return
        with self._lock:
            self.last_activity_s = time.monotonic()
            if m.get_type() == "MISSION_ACK":
                if m.type == mavlink.MAV_MISSION_ACCEPTED:
                    if self.highest < self.n - 1:  # an ACCEPTED before every item was asked for: stale
                        return
                else:
                    self.refused = int(m.type)
                    self.ambiguous = self.resent_final
                self.finished.set()
                return
            seq = int(m.seq)
            if not 0 <= seq < self.n:
                return
            self.highest = max(self.highest, seq)
            self._last = functools.partial(encode_mission_item, item=self.items[seq], target=self.target)
            last = self._last
        self.link.send(last)


class MissionClient:
    """Mission transfers with the vehicle behind ``link``."""

    def __init__(self, link: MavLink, timing: MissionProtocolTiming | None = None) -> None:
        self.link = link
        self.timing = MissionProtocolTiming() if timing is None else timing
        self.last_upload_retries = 0

    @property
    def _target(self) -> tuple[int, int]:
        return (self.link.target_system or 1, self.link.target_component)

    def upload(self, items: list[MissionItem]) -> None:
        """Upload ``items`` (seq 0..n-1, in order); MissionError on a NACK or when the vehicle stops
        answering.

        Each request is answered on the link's receive thread as soon as it is parsed (no hand-over to
        this thread per item); this thread waits for the end and sends the repeats after a timeout.
        """
        for i, it in enumerate(items):
            if it.seq != i:
                raise ValueError(f"mission item {i} has seq {it.seq}: items must be numbered 0..n-1")
        up = _Upload(self.link, items, self._target)
        t = self.timing
        self.last_upload_retries = 0
        with self.link.subscription(_UPLOAD_REPLIES, handler=up.on_message):
            try:
                up.start()
                tries = 0
                while not up.finished.wait(max(0.0, up.last_activity_s + t.timeout_s - time.monotonic())):
                    if time.monotonic() < up.last_activity_s + t.timeout_s:
                        tries = 0  # the vehicle answered meanwhile
                        continue
                    tries += 1
                    self.last_upload_retries += 1
                    if tries > t.retries:
                        where = "the count" if up.highest < 0 else f"item {up.highest}"
                        raise MissionError(
                            f"mission upload: no answer from the vehicle after {where} "
                            f"({t.retries} retries of {t.timeout_s:g} s)"
                        )
                    up.repeat()
            finally:
                if not up.finished.is_set():
                    with contextlib.suppress(Exception):
                        self.link.send(
                            lambda mav: mav.mission_ack_encode(
                                up.target[0], up.target[1], mavlink.MAV_MISSION_OPERATION_CANCELLED,
                                _MISSION_TYPE,
                            )
                        )  # fmt: skip
        if up.refused is None:
            return
        if not up.ambiguous:
            name = MISSION_RESULT_NAMES.get(up.refused, str(up.refused))
            raise MissionError(f"mission upload refused by the vehicle: {name}", up.refused)
        # Our last item went out again because its ACK was lost: the NACK may answer the repeat of an upload
        # that had completed. The vehicle's mission tells.
        try:
            self.verify(items)
        except MissionError as exc:
            raise MissionError(f"mission upload failed: the final ACK was lost and {exc}") from None

    def _ask(self, q: queue.Queue[Any], send: Callable[[Any], Any], accept: Callable[[Any], Any]) -> Any:
        """Send ``send`` and wait for a message ``accept`` maps to a value (not None), asking again after
        each timeout; None when every try timed out."""
        t = self.timing
        for _ in range(t.retries + 1):
            self.link.send(send)
            deadline = time.monotonic() + t.timeout_s
            while (left := deadline - time.monotonic()) > 0:
                try:
                    m = q.get(timeout=left)
                except queue.Empty:
                    break
                if getattr(m, "mission_type", _MISSION_TYPE) != _MISSION_TYPE:
                    continue
                value = accept(m)
                if value is not None:
                    return value
        return None

    def download(self) -> list[MissionItem]:
        """The vehicle's mission, item 0 first; MissionError when it stops answering or refuses."""
        ts, tc = self._target

        def item_or_refusal(m: Any, seq: int) -> MissionItem | None:
            if m.get_type() == "MISSION_ACK":
                if m.type != mavlink.MAV_MISSION_ACCEPTED:
                    name = MISSION_RESULT_NAMES.get(m.type, str(m.type))
                    raise MissionError(f"mission download refused: {name}", int(m.type))
                return None
            return _decode_item(m) if int(m.seq) == seq else None

        with self.link.subscription(["MISSION_COUNT"]) as q:
            count = self._ask(
                q, lambda mav: mav.mission_request_list_encode(ts, tc, _MISSION_TYPE), lambda m: int(m.count)
            )
        if count is None:
            raise MissionError("mission download: the vehicle sent no MISSION_COUNT")
        items: list[MissionItem] = []
        with self.link.subscription(["MISSION_ITEM_INT", "MISSION_ACK"]) as q:
            for seq in range(count):
                item = self._ask(
                    q,
                    functools.partial(_encode_request, target=(ts, tc), seq=seq),
                    functools.partial(item_or_refusal, seq=seq),
                )
                if item is None:
                    raise MissionError(f"mission download: no item {seq} of {count}")
                items.append(item)
        self.link.send(
            lambda mav: mav.mission_ack_encode(ts, tc, mavlink.MAV_MISSION_ACCEPTED, _MISSION_TYPE)
        )
        return items

    def verify(self, items: list[MissionItem]) -> list[MissionItem]:
        """Download the mission and check it holds exactly ``items``; MissionError naming the first
        difference. Returns the downloaded items."""
        got = self.download()
        if len(got) != len(items):
            raise MissionError(f"mission check: the vehicle holds {len(got)} items, {len(items)} were sent")
        for a, b in zip(items, got, strict=True):
            if not a.same_as(b):
                raise MissionError(f"mission check: item {a.seq} differs: sent {a}, the vehicle holds {b}")
        return got
