"""The MAVLink mission protocol, vehicle side, as a transport-free state machine.

Upload: MISSION_COUNT → we request each item in order (MISSION_REQUEST_INT) → MISSION_ITEM(_INT) → ...
→ MISSION_ACK. An item that is not the expected one (duplicate or out of order) is answered by requesting the
expected one again. With no answer within ``timeout_s`` (wall clock; ``[autopilot] mission_timeout_s``) the
request is repeated up to ``max_retries`` (``mission_max_retries``) times, then the upload is abandoned.
A bad item ends the upload with the MAV_MISSION_RESULT that names the fault. The stored mission changes only
when an upload completes (or on a clear): after any failed, cancelled or abandoned upload the previous
mission is intact.

Download: MISSION_REQUEST_LIST → MISSION_COUNT; each MISSION_REQUEST_INT or legacy MISSION_REQUEST is
answered with MISSION_ITEM_INT. No state is kept, so requests may come all at once (MAVProxy) and need no
final ACK.

Inputs carry a ``peer`` (link id, system id, component id); outputs are :data:`Out` values for the server.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from vehicle_sim.mission import Mission, MissionItem, MissionResult, validate_item

__all__ = [
    "Peer",
    "SendRequest",
    "SendAck",
    "SendCount",
    "SendItem",
    "Out",
    "MissionStore",
    "MissionServer",
    "UploadStats",
]

Peer = tuple[int, int, int]


@dataclass(frozen=True)
class SendRequest:
    peer: Peer
    seq: int


@dataclass(frozen=True)
class SendAck:
    peer: Peer
    result: MissionResult
    mission_type: int = 0


@dataclass(frozen=True)
class SendCount:
    peer: Peer
    count: int
    mission_type: int = 0


@dataclass(frozen=True)
class SendItem:
    peer: Peer
    item: MissionItem


Out = SendRequest | SendAck | SendCount | SendItem


@dataclass
class _Upload:
    peer: Peer
    count: int
    deadline_s: float
    items: list[MissionItem] = field(default_factory=list)
    retries: int = 0

    @property
    def expected(self) -> int:
        return len(self.items)


@dataclass
class UploadStats:
    completed: int = 0
    failed: int = 0
    abandoned: int = 0


class MissionStore(Protocol):
    """Where the stored mission lives (the autopilot's mission runner): read for downloads, replaced when an
    upload completes or on a clear."""

    @property
    def mission(self) -> Mission: ...
    def set_mission(self, mission: Mission) -> None: ...


class MissionServer:
    """Runs uploads and downloads against ``store``, which owns the stored mission; this keeps only the
    upload in progress."""

    def __init__(
        self,
        *,
        capacity: int,
        store: MissionStore,
        timeout_s: float,
        max_retries: int,
    ) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be at least 1, got {capacity!r}")
        self.capacity = capacity
        self.stats = UploadStats()
        self._store_to = store
        self._timeout_s = timeout_s
        self._max_retries = max_retries
        self._up: _Upload | None = None

    @property
    def mission(self) -> Mission:
        """The stored mission (``store``'s)."""
        return self._store_to.mission

    @property
    def uploading(self) -> bool:
        return self._up is not None

    def _store(self, mission: Mission) -> None:
        self._store_to.set_mission(mission)

    def on_count(self, peer: Peer, count: int, mission_type: int, now_s: float) -> list[Out]:
        if mission_type != 0:
            return [SendAck(peer, MissionResult.UNSUPPORTED, mission_type)]
        if self._up is not None and self._up.peer != peer:
            return [SendAck(peer, MissionResult.DENIED)]
        self._up = None
        if count == 0:
            self._store(Mission())
            return [SendAck(peer, MissionResult.ACCEPTED)]
        if count > self.capacity:
            self.stats.failed += 1
            return [SendAck(peer, MissionResult.NO_SPACE)]
        self._up = _Upload(peer, count, now_s + self._timeout_s)
        return [SendRequest(peer, 0)]

    def on_item(self, peer: Peer, item: MissionItem, now_s: float) -> list[Out]:
        up = self._up
        if up is None or up.peer != peer:
            # Not uploading (or someone else is): the item is refused, nothing changes.
            return [
                SendAck(peer, MissionResult.ERROR if up is None else MissionResult.DENIED, item.mission_type)
            ]
        if item.mission_type != 0:
            return self._fail(MissionResult.INVALID)
        if item.seq != up.expected:
            up.deadline_s = now_s + self._timeout_s
            return [SendRequest(peer, up.expected)]
        result = validate_item(item)
        if result != MissionResult.ACCEPTED:
            return self._fail(result)
        up.items.append(item)
        up.retries = 0
        up.deadline_s = now_s + self._timeout_s
        if up.expected < up.count:
            return [SendRequest(peer, up.expected)]
        self._up = None
        self.stats.completed += 1
        self._store(Mission(tuple(up.items)))
        return [SendAck(peer, MissionResult.ACCEPTED)]

    def _fail(self, result: MissionResult) -> list[Out]:
        assert self._up is not None
        peer = self._up.peer
        self._up = None
        self.stats.failed += 1
        return [SendAck(peer, result)]

    def on_ack(self, peer: Peer, mission_type: int) -> list[Out]:
        """A MISSION_ACK from the ground: it cancels that peer's upload, or ends a download."""
        if self._up is not None and self._up.peer == peer:
            self._up = None
            self.stats.abandoned += 1
        return []

    def on_request_list(self, peer: Peer, mission_type: int) -> list[Out]:
        if mission_type != 0:
            return [SendCount(peer, 0, mission_type)]
        return [SendCount(peer, len(self.mission.items))]

    def on_request(self, peer: Peer, seq: int, mission_type: int) -> list[Out]:
        if mission_type != 0 or not 0 <= seq < len(self.mission.items):
            return [SendAck(peer, MissionResult.INVALID_SEQUENCE, mission_type)]
        return [SendItem(peer, self.mission.items[seq])]

    def on_clear(self, peer: Peer, mission_type: int) -> list[Out]:
        if mission_type == 0:
            if self._up is not None and self._up.peer == peer:
                self._up = None
            self._store(Mission())
        return [SendAck(peer, MissionResult.ACCEPTED, mission_type)]

    def poll(self, now_s: float) -> list[Out]:
        """Retransmit the pending request after a timeout; give up after ``max_retries``."""
        up = self._up
        if up is None or now_s < up.deadline_s:
            return []
        up.retries += 1
        if up.retries > self._max_retries:
            self._up = None
            self.stats.abandoned += 1
            return [SendAck(up.peer, MissionResult.OPERATION_CANCELLED)]
        up.deadline_s = now_s + self._timeout_s
        return [SendRequest(up.peer, up.expected)]
