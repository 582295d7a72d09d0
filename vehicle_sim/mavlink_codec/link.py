"""One link's MAVLink 2 parser and packer (pymavlink's ``MAVLink`` object), its signing, and its counters."""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field
from typing import TypeAlias

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicle_sim.mavlink_codec.requests import Received, decode

__all__ = ["mavlink", "WireMessage", "LinkCodec", "ParseResult", "new_codec", "SIGNING_EPOCH_S"]

log = logging.getLogger(__name__)

WireMessage: TypeAlias = mavlink.MAVLink_message
"""An encoded outbound message: built by this package's ``encode_*`` functions, packed by
:meth:`LinkCodec.pack`; opaque everywhere else."""

SIGNING_EPOCH_S = 1420070400
"""2015-01-01 00:00 UTC, the origin of MAVLink 2 signing timestamps (units of 10 µs)."""


@dataclass
class ParseResult:
    """What one chunk of bytes held: decoded messages and, since the previous chunk, the packets refused."""

    messages: list[Received] = field(default_factory=list)
    bad_packets: int = 0
    """Packets that failed to parse (CRC, framing, signature), each counted once."""
    unsigned_rejected: int = 0
    badsig_rejected: int = 0


class LinkCodec:
    """Parses and packs for one link; thread-safe (parse and pack share the signing timestamp, so both hold
    one lock). With ``signing_key`` it signs everything it sends and rejects unsigned or wrongly signed
    packets and replays."""

    def __init__(self, system_id: int, component_id: int, *, signing_key: bytes | None, link_id: int) -> None:
        mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        mav.robust_parsing = True
        if signing_key is not None:
            mav.signing.secret_key = signing_key
            mav.signing.sign_outgoing = True
            mav.signing.link_id = link_id & 0xFF
            mav.signing.timestamp = int((time.time() - SIGNING_EPOCH_S) * 100_000)
            mav.signing.allow_unsigned_callback = lambda _mav, _msgid: False
        self._mav = mav
        self._lock = threading.Lock()
        self._rejected = 0
        self._badsig = 0

    def reset_parser(self) -> None:
        """Forget any partial packet: the parser then waits for a new start-of-frame byte."""
        self._mav.buf = bytearray()
        self._mav.buf_index = 0
        self._mav.expected_length = 8

    def parse(self, data: bytes, *, datagram: bool) -> ParseResult:
        """Every message in ``data``, decoded. ``datagram``: ``data`` is a whole UDP datagram, so a truncated
        packet left over from the previous one must not swallow the start of this one."""
        out = ParseResult()
        with self._lock:
            if datagram:
                self.reset_parser()
            try:
                msgs = self._mav.parse_buffer(data) or []
            except Exception:  # pymavlink can raise on pathological input even in robust mode
                msgs = []
                out.bad_packets += 1
                self.reset_parser()
            rej, bad = self._mav.signing.reject_count, self._mav.signing.badsig_count
            # reject_count counts every refused packet, badsig_count those with a wrong signature or a replay
            out.badsig_rejected = bad - self._badsig
            out.unsigned_rejected = (rej - self._rejected) - out.badsig_rejected
            self._rejected, self._badsig = rej, bad
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                out.bad_packets += 1
                continue
            try:
                out.messages.append(decode(m))
            except Exception:  # a field pymavlink let through that no decoder expects: refuse the packet
                log.exception("cannot decode %s", m.get_type())
                out.bad_packets += 1
        return out

    def pack(self, msg: WireMessage) -> bytes:
        """The bytes of ``msg`` (signed if signing is on), with this link's next sequence number."""
        with self._lock:
            buf = bytes(msg.pack(self._mav))
            self._mav.seq = (self._mav.seq + 1) % 256
        return buf


def new_codec(system_id: int, component_id: int, *, signing_key: bytes | None, link_id: int) -> LinkCodec:
    """A MAVLink 2 parser/packer for one link (see :class:`LinkCodec`)."""
    return LinkCodec(system_id, component_id, signing_key=signing_key, link_id=link_id)
