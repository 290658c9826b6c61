"""MAVLink framing for one peer, on pymavlink's sans-I/O parser (bytes in, messages out).

pymavlink's parser keeps a partial frame across calls, so garbage at the end of one datagram
would corrupt the next good one. :meth:`PeerCodec.decode` therefore resets the parser at
every datagram boundary: a UDP datagram carries whole frames or nothing. Frames with an
unknown message id (``UNKNOWN_n``, decoded without a CRC check) and frames that fail the
CRC or length checks are dropped and counted; nothing here raises on hostile input.

Outgoing frames are MAVLink 2, except to a peer whose latest frame was MAVLink 1, which is
answered in MAVLink 1 (messages with an id above 255 still go out as MAVLink 2).
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

MAGIC_V1 = mavlink.PROTOCOL_MARKER_V1  # 0xFE


@dataclass
class CodecStats:
    """Counters of one peer's traffic."""

    datagrams: int = 0
    messages: int = 0
    malformed: int = 0  # bad prefix, length, CRC or payload
    unknown: int = 0    # a message id this dialect does not know
    sent: int = 0


class PeerCodec:
    """Frames for one peer: decode its datagrams, encode messages to it with our identity."""

    def __init__(self, sysid: int, compid: int = mavlink.MAV_COMP_ID_AUTOPILOT1) -> None:
        self._parser = mavlink.MAVLink(None, sysid, compid)
        self._parser.robust_parsing = True
        self._tx = mavlink.MAVLink(None, sysid, compid)
        self.mavlink1 = False  # the peer's latest frame was MAVLink 1
        self.stats = CodecStats()

    def decode(self, data: bytes) -> list[mavlink.MAVLink_message]:
        """The valid messages in one datagram; everything else is counted and dropped."""
        p = self._parser
        p.buf, p.buf_index = bytearray(), 0  # a datagram boundary is a frame boundary
        p.expected_length = mavlink.HEADER_LEN_V1 + 2
        p.have_prefix_error = False
        self.stats.datagrams += 1
        out: list[mavlink.MAVLink_message] = []
        try:
            msgs = p.parse_buffer(data) or []
        except Exception:  # pymavlink raises a few non-MAVError types on mangled frames
            self.stats.malformed += 1
            return out
        for msg in msgs:
            if isinstance(msg, mavlink.MAVLink_bad_data):
                self.stats.malformed += 1
            elif isinstance(msg, mavlink.MAVLink_unknown):
                self.stats.unknown += 1
            else:
                self.mavlink1 = msg.get_msgbuf()[0] == MAGIC_V1
                out.append(msg)
        if p.buf_len() > 0:  # a truncated frame at the end of the datagram
            self.stats.malformed += 1
        self.stats.messages += len(out)
        return out

    def encode(self, msg: mavlink.MAVLink_message) -> bytes:
        """One frame carrying ``msg`` from us, with this peer's next sequence number."""
        tx = self._tx
        v1 = self.mavlink1 and msg.get_msgId() < 256
        buf = msg.pack(tx, force_mavlink1=v1)
        tx.seq = (tx.seq + 1) % 256
        self.stats.sent += 1
        return bytes(buf)
