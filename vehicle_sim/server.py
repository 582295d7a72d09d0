"""The vehicle's MAVLink 2 endpoint: links, telemetry streams, commands, mission and parameter protocols.

Threads: the transport's receive thread parses bytes into domain messages (each link's
:class:`~vehicle_sim.mavlink_codec.LinkCodec`, which locks its parser and packer), puts them on
:attr:`MavlinkServer.inbox` and calls ``on_inbox`` (the simulation's wake-up). Everything else runs on the
simulation thread: it drains the inbox at the start of each frame (:meth:`process_inbox`) and, woken by
``on_inbox``, between frames (:meth:`serve`: the replies go out within a millisecond, simulated time stands
still); after each frame it sends events and streams (:meth:`tick`). So the vehicle and this server have a
single writer and need no lock. Nothing inbound can raise out of a handler: a malformed or out-of-range
message is answered with the right NACK and counted.
"""

from __future__ import annotations

import logging
import math
import queue
from collections.abc import Callable
from dataclasses import dataclass

from vehicle_sim.autopilot import CmdResult, ItemReached, Mode, Severity, StatusText
from vehicle_sim.geo import geodetic_to_ned
from vehicle_sim.mavlink_codec import (
    STREAM_IDS,
    CommandRequest,
    LinkCodec,
    MissionAckIn,
    MissionClearAllIn,
    MissionCountIn,
    MissionItemIn,
    MissionRequestIn,
    MissionRequestListIn,
    MissionSetCurrentIn,
    ParamRequestListIn,
    ParamRequestReadIn,
    ParamSetIn,
    PositionTargetGlobalIn,
    PositionTargetLocalIn,
    Received,
    RequestDataStreamIn,
    SetModeRequest,
    Snapshot,
    TimesyncIn,
    WireMessage,
    encode_autopilot_version,
    encode_command_ack,
    encode_mission_item_reached,
    encode_mission_out,
    encode_param_value,
    encode_statustext,
    encode_stream,
    encode_timesync_reply,
    mavlink,
    new_codec,
)
from vehicle_sim.mission import MAX_ALT_M, MissionResult
from vehicle_sim.mission_protocol import MissionServer, Out, Peer, SendAck
from vehicle_sim.param_protocol import ParamProtocol
from vehicle_sim.streams import StreamSchedule
from vehicle_sim.telemetry import take_snapshot
from vehicle_sim.transport import Channel
from vehicle_sim.vehicle import Vehicle

__all__ = ["MavlinkServer", "LinkStats", "HEARTBEAT_MAX_WALL_GAP_S"]

log = logging.getLogger(__name__)
M = mavlink

_FORCE_MAGIC = 21196.0  # COMPONENT_ARM_DISARM's param2 that forces (ArduPilot's number)
HEARTBEAT_MAX_WALL_GAP_S = 1.0
"""Wall-clock seconds after which a link gets a HEARTBEAT whatever its simulated rate (clients drop a link
after ~3 s without one)."""
_MISSION_REQUESTS = (
    MissionCountIn,
    MissionItemIn,
    MissionRequestIn,
    MissionRequestListIn,
    MissionClearAllIn,
    MissionAckIn,
    MissionSetCurrentIn,
)
_PARAM_REQUESTS = (ParamRequestListIn, ParamRequestReadIn, ParamSetIn)


@dataclass
class LinkStats:
    """Counters over all links."""

    packets_in: int = 0
    bad_packets: int = 0
    unsigned_rejected: int = 0
    badsig_rejected: int = 0
    handler_errors: int = 0
    ignored_other_target: int = 0


@dataclass
class _Link:
    channel: Channel
    codec: LinkCodec
    streams: StreamSchedule
    stream_transport: bool
    last_heartbeat_wall_s: float = -math.inf


class MavlinkServer:
    """Serves one :class:`~vehicle_sim.vehicle.Vehicle` over any number of links."""

    def __init__(
        self,
        vehicle: Vehicle,
        *,
        system_id: int,
        component_id: int,
        signing_key: bytes | None,
        on_inbox: Callable[[], None] | None = None,
    ) -> None:
        self.vehicle = vehicle
        self._on_inbox = on_inbox
        self.system_id = system_id
        self.component_id = component_id
        self.signing_key = signing_key
        self.inbox: queue.Queue[tuple[_Link, Received]] = queue.Queue()
        self.stats = LinkStats()
        self._links: dict[int, _Link] = {}
        self.missions = MissionServer(
            capacity=vehicle.params.autopilot.mission_capacity,
            store=vehicle.autopilot,
            timeout_s=vehicle.params.autopilot.mission_timeout_s,
            max_retries=vehicle.params.autopilot.mission_max_retries,
        )
        self._last_mission_report: tuple[int, int] | None = None
        self.params = ParamProtocol(vehicle)

    # -- receive side (transport thread) --------------------------------------------------------------------
    def on_open(self, channel: Channel) -> None:
        link = _Link(
            channel,
            new_codec(self.system_id, self.component_id, signing_key=self.signing_key, link_id=channel.cid),
            StreamSchedule(self.vehicle.params.telemetry),
            stream_transport=channel.name.startswith("tcpin"),
        )
        self._links[channel.cid] = link

    def on_close(self, channel: Channel) -> None:
        self._links.pop(channel.cid, None)

    def on_data(self, channel: Channel, data: bytes) -> bool:
        """Parse ``data``; True if it held a valid (and, with signing, correctly signed) message."""
        link = self._links.get(channel.cid)
        if link is None:
            return False
        res = link.codec.parse(data, datagram=not link.stream_transport)
        self.stats.bad_packets += res.bad_packets
        self.stats.unsigned_rejected += res.unsigned_rejected
        self.stats.badsig_rejected += res.badsig_rejected
        for r in res.messages:
            self.inbox.put((link, r))
        valid = bool(res.messages)
        if valid and self._on_inbox is not None:
            self._on_inbox()
        return valid

    # -- sending --------------------------------------------------------------------------------------------
    def _send(self, link: _Link, msg: WireMessage) -> None:
        link.channel.send(link.codec.pack(msg))

    def _broadcast(self, msg: WireMessage) -> None:
        for link in list(self._links.values()):
            self._send(link, msg)

    # -- the simulation thread ------------------------------------------------------------------------------
    def process_inbox(self, wall_s: float) -> None:
        """Handle every message received since the last call."""
        while True:
            try:
                link, rx = self.inbox.get_nowait()
            except queue.Empty:
                return
            self.stats.packets_in += 1
            try:
                self._handle(link, rx, wall_s)
            except Exception:  # last line of defence: count it, keep flying
                self.stats.handler_errors += 1
                log.exception("error handling %s", type(rx.request).__name__)

    def serve(self, wall_s: float) -> None:
        """Between frames: handle the inbox and send the autopilot's events and any new mission progress now
        (simulated time does not move; the streams wait for the next :meth:`tick`)."""
        self.process_inbox(wall_s)
        self._send_events()
        self._report_mission()

    def tick(self, wall_s: float) -> None:
        """After a frame: autopilot events, mission retransmissions, due streams."""
        self._send_events()
        self._emit(self.missions.poll(wall_s))
        now = self.vehicle.t_s
        snap = self._report_mission()
        encoded: dict[int, WireMessage] = {}  # each message built once per frame, packed per link
        hb = M.MAVLINK_MSG_ID_HEARTBEAT
        for link in list(self._links.values()):
            due = link.streams.due(now)
            # Clients drop a link without a heartbeat for ~3 s of *wall* clock: keep ≥ 1 Hz at any speedup.
            if hb not in due and wall_s - link.last_heartbeat_wall_s >= HEARTBEAT_MAX_WALL_GAP_S:
                due.append(hb)
            if hb in due:
                link.last_heartbeat_wall_s = wall_s
            if due:
                if snap is None:
                    snap = self.snapshot()
                for mid in due:
                    msg = encoded.get(mid)
                    if msg is None:
                        msg = encoded[mid] = encode_stream(mid, snap)
                    self._send(link, msg)

    def _send_events(self) -> None:
        ap = self.vehicle.autopilot
        for ev in ap.events:
            if isinstance(ev, ItemReached):
                self._broadcast(encode_mission_item_reached(ev.seq))
            elif isinstance(ev, StatusText):
                self._broadcast(encode_statustext(ev.severity, ev.text))
        ap.events.clear()

    def _report_mission(self) -> Snapshot | None:
        """MISSION_CURRENT to every link when the current item or the mission state changed (the snapshot)."""
        runner = self.vehicle.autopilot.runner
        report = (runner.current_seq, int(runner.state))
        if report == self._last_mission_report:
            return None
        self._last_mission_report = report
        snap = self.snapshot()
        self._broadcast(encode_stream(M.MAVLINK_MSG_ID_MISSION_CURRENT, snap))
        return snap

    def snapshot(self) -> Snapshot:
        s = self.stats
        return take_snapshot(
            self.vehicle,
            comm_errors=s.bad_packets,
            unsigned_rejected=s.unsigned_rejected,
            badsig_rejected=s.badsig_rejected,
        )

    # -- dispatch -------------------------------------------------------------------------------------------
    def _handle(self, link: _Link, rx: Received, wall_s: float) -> None:
        src_sys, src_comp = rx.src_system, rx.src_component
        if src_sys == self.system_id and src_comp == self.component_id:
            return  # our own packets echoed back
        if src_sys != self.system_id:
            self.vehicle.autopilot.gcs_seen(wall_s)
        if rx.target_system not in (0, self.system_id) or rx.target_component not in (0, self.component_id):
            self.stats.ignored_other_target += 1
            return
        req = rx.request
        peer: Peer = (link.channel.cid, src_sys, src_comp)
        if isinstance(req, CommandRequest):
            result, replies = self._command(link, req)
            # The ACK comes first (ArduPilot's order), from our own ids, to the sender's ids.
            self._send(link, encode_command_ack(req.command, int(result), src_sys, src_comp))
            for r in replies:
                self._send(link, r)
        elif isinstance(req, SetModeRequest):  # ArduPilot answers with a COMMAND_ACK whose command is 11
            result = self._set_mode(req.base_mode, req.custom_mode)
            self._send(link, encode_command_ack(M.MAVLINK_MSG_ID_SET_MODE, int(result), src_sys, src_comp))
        elif isinstance(req, _MISSION_REQUESTS):
            self._mission(peer, req, wall_s)
        elif isinstance(req, _PARAM_REQUESTS):
            self._param(link, req)
        elif isinstance(req, RequestDataStreamIn):
            link.streams.request_data_stream(req.stream_id, req.rate_hz, req.start, self.vehicle.t_s)
        elif isinstance(req, PositionTargetLocalIn):
            if req.frame == M.MAV_FRAME_LOCAL_NED:
                self.vehicle.autopilot.goto(req.pos_ned_m)
        elif isinstance(req, PositionTargetGlobalIn):
            self._goto_global(req.lat_deg, req.lon_deg, req.alt_m, req.frame)
        elif isinstance(req, TimesyncIn):
            if req.tc1_ns == 0:
                self._send(link, encode_timesync_reply(req.ts1_ns))

    def _goto_global(self, lat_deg: float, lon_deg: float, alt_m: float, frame: int) -> CmdResult:
        """GUIDED fly-to; ``alt_m`` above home in frames 3/6, above mean sea level in frames 0/5."""
        v = self.vehicle
        if frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT):
            alt_m -= v.home.alt_m
        elif frame not in (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            return CmdResult.UNSUPPORTED
        if not (
            math.isfinite(lat_deg)
            and math.isfinite(lon_deg)
            and math.isfinite(alt_m)
            and abs(lat_deg) <= 90.0
            and abs(lon_deg) <= 180.0
            and abs(alt_m) <= MAX_ALT_M
        ):
            return CmdResult.DENIED
        n, e, _ = geodetic_to_ned(lat_deg, lon_deg, v.home.alt_m, v.home)
        return v.autopilot.goto((n, e, -alt_m))

    def _set_mode(self, base_mode: float, custom_mode: float) -> CmdResult:
        if not (math.isfinite(base_mode) and math.isfinite(custom_mode)):
            return CmdResult.DENIED
        if not int(base_mode) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return CmdResult.DENIED
        try:
            mode = Mode(int(custom_mode))
        except ValueError:
            return CmdResult.DENIED
        return self.vehicle.autopilot.set_mode(mode)

    def _command(self, link: _Link, c: CommandRequest) -> tuple[CmdResult, list[WireMessage]]:
        """The MAV_RESULT for command ``c`` and any messages to send after its ACK."""
        if c.command == M.MAV_CMD_REQUEST_MESSAGE:
            return self._request_message(c.param1)
        if c.command == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return CmdResult.ACCEPTED, [encode_autopilot_version(self.system_id)]
        if c.command == M.MAV_CMD_GET_HOME_POSITION:
            return CmdResult.ACCEPTED, [encode_stream(M.MAVLINK_MSG_ID_HOME_POSITION, self.snapshot())]
        return self._action(link, c), []

    def _action(self, link: _Link, c: CommandRequest) -> CmdResult:
        ap = self.vehicle.autopilot
        if c.command == M.MAV_CMD_COMPONENT_ARM_DISARM:
            force = c.param2 == _FORCE_MAGIC
            if c.param1 == 1.0:
                return ap.arm(force=force)
            if c.param1 == 0.0:
                return ap.disarm(force=force)
            return CmdResult.DENIED
        if c.command == M.MAV_CMD_NAV_TAKEOFF:
            return ap.takeoff(c.param7)
        if c.command == M.MAV_CMD_NAV_LAND:
            return ap.set_mode(Mode.LAND)
        if c.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return ap.set_mode(Mode.RTL)
        if c.command == M.MAV_CMD_DO_SET_MODE:
            return self._set_mode(c.param1, c.param2)
        if c.command == M.MAV_CMD_MISSION_START:
            first = c.param1
            if not math.isfinite(first) or first < 0 or first != int(first):
                return CmdResult.DENIED
            return ap.mission_start(int(first) if first > 0 else None)
        if c.command == M.MAV_CMD_DO_SET_MISSION_CURRENT:
            if not math.isfinite(c.param1) or c.param1 < 0:
                return CmdResult.DENIED
            return CmdResult.ACCEPTED if ap.set_current(int(c.param1)) else CmdResult.DENIED
        if c.command == M.MAV_CMD_DO_CHANGE_SPEED:
            return ap.set_speed(c.param2)
        if c.command == M.MAV_CMD_DO_REPOSITION:
            if math.isfinite(c.param2) and int(c.param2) & 1 and ap.mode != Mode.GUIDED:
                ap.set_mode(Mode.GUIDED)
            # COMMAND_INT carries its frame; COMMAND_LONG has none: its altitude is taken above home.
            frame = c.frame if c.is_int else M.MAV_FRAME_GLOBAL_RELATIVE_ALT
            return self._goto_global(c.param5, c.param6, c.param7, frame)
        if c.command == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not math.isfinite(c.param1):
                return CmdResult.DENIED
            ok = link.streams.set_interval_us(int(c.param1), c.param2, self.vehicle.t_s)
            return CmdResult.ACCEPTED if ok else CmdResult.DENIED
        return CmdResult.UNSUPPORTED

    def _request_message(self, msg_id_f: float) -> tuple[CmdResult, list[WireMessage]]:
        if not math.isfinite(msg_id_f):
            return CmdResult.DENIED, []
        msg_id = int(msg_id_f)
        if msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return CmdResult.ACCEPTED, [encode_autopilot_version(self.system_id)]
        if msg_id in STREAM_IDS:
            return CmdResult.ACCEPTED, [encode_stream(msg_id, self.snapshot())]
        return CmdResult.UNSUPPORTED, []

    # -- mission protocol -----------------------------------------------------------------------------------
    def _mission(self, peer: Peer, req: object, wall_s: float) -> None:
        ms = self.missions
        out: list[Out]
        if isinstance(req, MissionCountIn):
            out = ms.on_count(peer, req.count, req.mission_type, wall_s)
        elif isinstance(req, MissionItemIn) and req.item.current == 2 and not ms.uploading:
            # ArduPilot's guided "fly to" (MAVProxy's `guided`): a lone item with current = 2.
            it = req.item
            ok = self._goto_global(it.lat_deg, it.lon_deg, it.alt_m, it.frame) == CmdResult.ACCEPTED
            out = [SendAck(peer, MissionResult.ACCEPTED if ok else MissionResult.ERROR, it.mission_type)]
        elif isinstance(req, MissionItemIn):
            out = ms.on_item(peer, req.item, wall_s)
        elif isinstance(req, MissionRequestIn):
            out = ms.on_request(peer, req.seq, req.mission_type)
        elif isinstance(req, MissionRequestListIn):
            out = ms.on_request_list(peer, req.mission_type)
        elif isinstance(req, MissionClearAllIn):
            out = ms.on_clear(peer, req.mission_type)
        elif isinstance(req, MissionAckIn):
            out = ms.on_ack(peer, req.mission_type)
        elif isinstance(req, MissionSetCurrentIn):
            ok = self.vehicle.autopilot.set_current(req.seq)
            if not ok:
                self._broadcast(encode_statustext(Severity.WARNING, f"Mission: no item {req.seq}"))
            self._broadcast(encode_stream(M.MAVLINK_MSG_ID_MISSION_CURRENT, self.snapshot()))
            out = []
        else:
            raise TypeError(f"not a mission request: {req!r}")
        self._emit(out)

    def _emit(self, outs: list[Out]) -> None:
        for o in outs:
            link = self._links.get(o.peer[0])
            if link is not None:
                self._send(link, encode_mission_out(o))

    # -- parameter protocol ---------------------------------------------------------------------------------
    def _param(self, link: _Link, req: object) -> None:
        if isinstance(req, ParamRequestListIn):
            for r in self.params.list_all():
                self._send(link, encode_param_value(r.name, r.value, r.index, r.count))
        elif isinstance(req, ParamRequestReadIn):
            one = self.params.read(req.name, req.index)
            if one is not None:
                self._send(link, encode_param_value(one.name, one.value, one.index, one.count))
        elif isinstance(req, ParamSetIn):
            reply, notice = self.params.set(req.name, req.value)
            if notice is not None:
                self._broadcast(encode_statustext(Severity.WARNING, notice))
            if reply is not None:  # success or not, the current value goes back
                self._broadcast(encode_param_value(reply.name, reply.value, reply.index, reply.count))
