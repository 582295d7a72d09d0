"""The vehicle's MAVLink 2 endpoint: links, telemetry streams, commands, mission and parameter protocols.

Threads: the transport's receive thread parses bytes into messages (per-link codec, under the link's lock),
puts them on :attr:`MavlinkServer.inbox` and calls ``on_inbox`` (the simulation's wake-up). Everything else
runs on the simulation thread: it drains the inbox at the start of each frame (:meth:`process_inbox`) and,
woken by ``on_inbox``, between frames (:meth:`serve`: the replies go out within a millisecond, simulated
time stands still); after each frame it sends events and streams (:meth:`tick`). So the vehicle and this
server have a single writer and need no lock. Nothing inbound can raise out of a handler: a malformed or
out-of-range message is answered with the right NACK and counted.
"""

from __future__ import annotations

import logging
import math
import queue
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from vehicle_sim import mavlink_codec as codec_mod
from vehicle_sim.autopilot import CmdResult, ItemReached, Mode, StatusText
from vehicle_sim.geo import geodetic_to_ned
from vehicle_sim.mavlink_codec import (
    STREAM_IDS,
    Snapshot,
    decode_command,
    decode_mission_item,
    encode_autopilot_version,
    encode_mission_item_int,
    encode_param_value,
    encode_statustext,
    encode_stream,
    mavlink,
    new_codec,
)
from vehicle_sim.mission import MissionResult
from vehicle_sim.mission_protocol import MissionServer, Out, Peer, SendAck, SendCount, SendItem, SendRequest
from vehicle_sim.param_protocol import ParamProtocol
from vehicle_sim.streams import StreamSchedule
from vehicle_sim.telemetry import take_snapshot
from vehicle_sim.transport import Channel
from vehicle_sim.vehicle import Vehicle

__all__ = ["MavlinkServer", "LinkStats"]

log = logging.getLogger(__name__)
M = mavlink

_FORCE_MAGIC = 21196.0
_MISSION_MSGS = frozenset(
    {
        "MISSION_COUNT",
        "MISSION_ITEM_INT",
        "MISSION_ITEM",
        "MISSION_REQUEST_INT",
        "MISSION_REQUEST",
        "MISSION_REQUEST_LIST",
        "MISSION_CLEAR_ALL",
        "MISSION_ACK",
        "MISSION_SET_CURRENT",
    }
)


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
    codec: mavlink.MAVLink
    streams: StreamSchedule
    stream_transport: bool
    counted: dict[str, int] = field(default_factory=lambda: {"reject": 0, "badsig": 0})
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
        mission_timeout_s: float = 1.5,
        mission_retries: int = 5,
        on_inbox: Callable[[], None] | None = None,
    ) -> None:
        self.vehicle = vehicle
        self._on_inbox = on_inbox
        self.system_id = system_id
        self.component_id = component_id
        self.signing_key = signing_key
        self.inbox: queue.Queue[tuple[_Link, mavlink.MAVLink_message]] = queue.Queue()
        self.stats = LinkStats()
        self._links: dict[int, _Link] = {}
        self.missions = MissionServer(
            capacity=vehicle.params.autopilot.mission_capacity,
            commit=vehicle.autopilot.set_mission,
            timeout_s=mission_timeout_s,
            max_retries=mission_retries,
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
        with channel.lock:
            c = link.codec
            if not link.stream_transport:  # a datagram is whole: never let a truncated one swallow the next
                c.buf = bytearray()
                c.buf_index = 0
                c.expected_length = 8
            try:
                msgs = c.parse_buffer(data) or []
            except Exception:  # pymavlink can raise on pathological input even in robust mode
                msgs = []
                self.stats.bad_packets += 1
                c.buf = bytearray()
                c.buf_index = 0
                c.expected_length = 8
            rej, bad = c.signing.reject_count, c.signing.badsig_count
            self.stats.badsig_rejected += bad - link.counted["badsig"]
            self.stats.unsigned_rejected += (rej - link.counted["reject"]) - (bad - link.counted["badsig"])
            link.counted["reject"], link.counted["badsig"] = rej, bad
        valid = False
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                self.stats.bad_packets += 1
            else:
                valid = True
                self.inbox.put((link, m))
        if valid and self._on_inbox is not None:
            self._on_inbox()
        return valid

    # -- sending --------------------------------------------------------------------------------------------
    def _send(self, link: _Link, msg: mavlink.MAVLink_message) -> None:
        with link.channel.lock:
            buf = msg.pack(link.codec)
            link.codec.seq = (link.codec.seq + 1) % 256
        link.channel.send(buf)

    def _broadcast(self, msg: mavlink.MAVLink_message) -> None:
        for link in list(self._links.values()):
            self._send(link, msg)

    # -- the simulation thread ------------------------------------------------------------------------------
    def process_inbox(self, wall_s: float) -> None:
        """Handle every message received since the last call."""
        while True:
            try:
                link, msg = self.inbox.get_nowait()
            except queue.Empty:
                return
            self.stats.packets_in += 1
            try:
                self._handle(link, msg, wall_s)
            except Exception:  # last line of defence: count it, keep flying
                self.stats.handler_errors += 1
                log.exception("error handling %s", msg.get_type())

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
        encoded: dict[int, mavlink.MAVLink_message] = {}  # each message built once per frame, packed per link
        hb = M.MAVLINK_MSG_ID_HEARTBEAT
        for link in list(self._links.values()):
            due = link.streams.due(now)
            # Clients drop a link without a heartbeat for ~3 s of *wall* clock: keep ≥ 1 Hz at any speedup.
            if hb not in due and wall_s - link.last_heartbeat_wall_s >= 1.0:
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
                self._broadcast(M.MAVLink_mission_item_reached_message(ev.seq))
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
    def _handle(self, link: _Link, msg: mavlink.MAVLink_message, wall_s: float) -> None:
        src_sys, src_comp = msg.get_srcSystem(), msg.get_srcComponent()
        if src_sys == self.system_id and src_comp == self.component_id:
            return  # our own packets echoed back
        if src_sys != self.system_id:
            self.vehicle.autopilot.gcs_seen(wall_s)
        tsys = getattr(msg, "target_system", 0)
        tcomp = getattr(msg, "target_component", 0)
        if tsys not in (0, self.system_id) or tcomp not in (0, self.component_id):
            self.stats.ignored_other_target += 1
            return
        t = msg.get_type()
        peer: Peer = (link.channel.cid, src_sys, src_comp)
        if t in ("COMMAND_LONG", "COMMAND_INT"):
            cmd = decode_command(msg)
            result, replies = self._command(link, cmd)
            # The ACK comes first (ArduPilot's order), from our own ids, to the sender's ids.
            self._send(link, M.MAVLink_command_ack_message(cmd.command, int(result), 0, 0, src_sys, src_comp))
            for r in replies:
                self._send(link, r)
        elif t == "SET_MODE":  # ArduPilot answers with a COMMAND_ACK whose command is the message id, 11
            result = self._set_mode(float(msg.base_mode), float(msg.custom_mode))
            ack = M.MAVLink_command_ack_message(
                M.MAVLINK_MSG_ID_SET_MODE, int(result), 0, 0, src_sys, src_comp
            )
            self._send(link, ack)
        elif t in _MISSION_MSGS:
            self._mission(peer, msg, wall_s)
        elif t in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            self._param(link, msg)
        elif t == "REQUEST_DATA_STREAM":
            link.streams.request_data_stream(
                int(msg.req_stream_id), int(msg.req_message_rate), bool(msg.start_stop), self.vehicle.t_s
            )
        elif t == "SET_POSITION_TARGET_LOCAL_NED":
            if int(msg.coordinate_frame) == M.MAV_FRAME_LOCAL_NED:
                self.vehicle.autopilot.goto((float(msg.x), float(msg.y), float(msg.z)))
        elif t == "SET_POSITION_TARGET_GLOBAL_INT":
            self._goto_global(msg.lat_int / 1e7, msg.lon_int / 1e7, float(msg.alt), int(msg.coordinate_frame))
        elif t == "TIMESYNC":
            if msg.tc1 == 0:
                self._send(link, M.MAVLink_timesync_message(time.time_ns(), msg.ts1))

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
            and abs(alt_m) <= 10000.0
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

    def _command(
        self, link: _Link, c: codec_mod.CommandRequest
    ) -> tuple[CmdResult, list[mavlink.MAVLink_message]]:
        """The MAV_RESULT for command ``c`` and any messages to send after its ACK."""
        if c.command == M.MAV_CMD_REQUEST_MESSAGE:
            return self._request_message(c.param1)
        if c.command == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return CmdResult.ACCEPTED, [encode_autopilot_version(self.system_id)]
        if c.command == M.MAV_CMD_GET_HOME_POSITION:
            return CmdResult.ACCEPTED, [encode_stream(M.MAVLINK_MSG_ID_HOME_POSITION, self.snapshot())]
        return self._action(link, c), []

    def _action(self, link: _Link, c: codec_mod.CommandRequest) -> CmdResult:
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

    def _request_message(self, msg_id_f: float) -> tuple[CmdResult, list[mavlink.MAVLink_message]]:
        if not math.isfinite(msg_id_f):
            return CmdResult.DENIED, []
        msg_id = int(msg_id_f)
        if msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return CmdResult.ACCEPTED, [encode_autopilot_version(self.system_id)]
        if msg_id in STREAM_IDS:
            return CmdResult.ACCEPTED, [encode_stream(msg_id, self.snapshot())]
        return CmdResult.UNSUPPORTED, []

    # -- mission protocol -----------------------------------------------------------------------------------
    def _mission(self, peer: Peer, msg: mavlink.MAVLink_message, wall_s: float) -> None:
        t = msg.get_type()
        mt = int(getattr(msg, "mission_type", 0))
        ms = self.missions
        if t == "MISSION_COUNT":
            out = ms.on_count(peer, int(msg.count), mt, wall_s)
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM") and msg.current == 2 and not ms.uploading:
            # ArduPilot's guided "fly to" (MAVProxy's `guided`): a lone item with current = 2.
            it = decode_mission_item(msg)
            ok = self._goto_global(it.lat_deg, it.lon_deg, it.alt_m, it.frame) == CmdResult.ACCEPTED
            out = [SendAck(peer, MissionResult.ACCEPTED if ok else MissionResult.ERROR, mt)]
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            out = ms.on_item(peer, decode_mission_item(msg), wall_s)
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            out = ms.on_request(peer, int(msg.seq), mt)
        elif t == "MISSION_REQUEST_LIST":
            out = ms.on_request_list(peer, mt)
        elif t == "MISSION_CLEAR_ALL":
            out = ms.on_clear(peer, mt)
        elif t == "MISSION_ACK":
            out = ms.on_ack(peer, mt)
        else:  # MISSION_SET_CURRENT
            ok = self.vehicle.autopilot.set_current(int(msg.seq))
            if not ok:
                self._broadcast(encode_statustext(4, f"Mission: no item {int(msg.seq)}"))
            self._broadcast(encode_stream(M.MAVLINK_MSG_ID_MISSION_CURRENT, self.snapshot()))
            out = []
        self._emit(out)

    def _emit(self, outs: list[Out]) -> None:
        for o in outs:
            link = self._links.get(o.peer[0])
            if link is None:
                continue
            _, sysid, compid = o.peer
            if isinstance(o, SendRequest):
                m: mavlink.MAVLink_message = M.MAVLink_mission_request_int_message(sysid, compid, o.seq, 0)
            elif isinstance(o, SendAck):
                m = M.MAVLink_mission_ack_message(sysid, compid, int(o.result), o.mission_type)
            elif isinstance(o, SendCount):
                m = M.MAVLink_mission_count_message(sysid, compid, o.count, o.mission_type)
            elif isinstance(o, SendItem):
                m = encode_mission_item_int(o.item, sysid, compid)
            self._send(link, m)

    # -- parameter protocol ---------------------------------------------------------------------------------
    def _param(self, link: _Link, msg: mavlink.MAVLink_message) -> None:
        t = msg.get_type()
        if t == "PARAM_REQUEST_LIST":
            for r in self.params.list_all():
                self._send(link, encode_param_value(r.name, r.value, r.index, r.count))
            return
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode("ascii", "replace")
        if t == "PARAM_REQUEST_READ":
            one = self.params.read(name, int(msg.param_index))
            if one is not None:
                self._send(link, encode_param_value(one.name, one.value, one.index, one.count))
        else:  # PARAM_SET
            reply, notice = self.params.set(name, float(msg.param_value))
            if notice is not None:
                self._broadcast(encode_statustext(4, notice[:50]))
            if reply is not None:  # success or not, the current value goes back
                self._broadcast(encode_param_value(reply.name, reply.value, reply.index, reply.count))
