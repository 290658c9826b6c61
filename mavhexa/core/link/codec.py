"""MAVLink framing for one peer, on pymavlink's sans-I/O parser (bytes in, messages out).

pymavlink's parser keeps a partial frame across calls, so garbage at the end of one datagram
would corrupt the next good one. :meth:`PeerCodec.decode` therefore resets the parser at
every datagram boundary: a UDP datagram carries whole frames or nothing. Frames with an
unknown message id (``UNKNOWN_n``, decoded without a CRC check) and frames that fail the
CRC or length checks are dropped and counted; nothing here raises on hostile input.

Outgoing frames are MAVLink 2, except to a peer whose latest frame was MAVLink 1, which is
answered in MAVLink 1 (messages with an id above 255 still go out as MAVLink 2).

Signing (:mod:`mavhexa.core.link.signing`): every codec of a vehicle shares one
:class:`~mavhexa.core.link.signing.Signing`. With a key set, each decoded frame is checked (signature,
stream timestamp, read-only policy; a ``trusted`` codec, on a link the operator trusts, lets
unsigned frames pass as ArduPilot's USB channel does) and a refused one is dropped and counted
like a malformed one; outgoing MAVLink 2 frames are signed with the codec's ``link_id``.

Encoding never raises either. A message whose values do not fit their wire types (a speed
beyond int16 cm/s when the simulation diverges, a current beyond int16 cA) is sent with each
field saturated to its type (:func:`saturated`, counted in ``CodecStats.saturated``), so the
GCS keeps seeing SYS_STATUS and ATTITUDE whatever the state; one that still cannot be packed
is not sent, and ``on_fault(where, exc)`` is told, so no message of ours can stop the vehicle.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.link.signing import Signing, Verdict, read_only

MAGIC_V1 = mavlink.PROTOCOL_MARKER_V1  # 0xFE
FLT_MAX = 3.4028234663852886e38         # the largest float32
_INT_RANGES = {f"{sign}int{bits}_t": ((0, 2**bits - 1) if sign else (-2**(bits - 1), 2**(bits - 1) - 1))
               for sign in ("u", "") for bits in (8, 16, 32, 64)}
_INT_RANGES["uint8_t_mavlink_version"] = (0, 255)


def _saturate(value: Any, ftype: str) -> Any:
    if isinstance(value, list):
        return [_saturate(v, ftype) for v in value]
    limits = _INT_RANGES.get(ftype)
    if limits is not None:
        if isinstance(value, float):
            value = int(value) if math.isfinite(value) else 0
        return min(max(value, limits[0]), limits[1]) if isinstance(value, int) else value
    if ftype == "float" and isinstance(value, float) and math.isfinite(value) and abs(value) > FLT_MAX:
        return math.copysign(math.inf, value)
    return value


def saturated(msg: mavlink.MAVLink_message) -> mavlink.MAVLink_message:
    """A copy of ``msg`` with every number clipped to its wire type (integers to their range,
    floats beyond float32 to infinity)."""
    out = copy.copy(msg)
    for name, ftype in zip(msg.fieldnames, msg.fieldtypes):
        setattr(out, name, _saturate(getattr(msg, name), ftype))
    return out


@dataclass
class CodecStats:
    """Counters of one peer's traffic."""

    datagrams: int = 0
    messages: int = 0
    malformed: int = 0  # bad prefix, length, CRC or payload
    unknown: int = 0    # a message id this dialect does not know
    unsigned: int = 0   # refused by signing: unsigned and not read-only
    bad_signature: int = 0
    replay: int = 0     # refused by signing: an old timestamp (replayed or stale)
    sent: int = 0
    saturated: int = 0   # our messages sent with values clipped to their wire types
    unsendable: int = 0  # our messages that could not be packed (told to on_fault)

    @property
    def rejected(self) -> int:
        """Frames dropped for any reason."""
        return self.malformed + self.unknown + self.unsigned + self.bad_signature + self.replay


#: a refusing signing verdict -> the CodecStats counter (and reject reason) it counts as
_REFUSAL = {Verdict.UNSIGNED: "unsigned", Verdict.BAD_SIGNATURE: "bad_signature",
            Verdict.REPLAY: "replay", Verdict.STALE: "replay"}


class PeerCodec:
    """Frames for one peer: decode its datagrams, encode messages to it with our identity.

    ``signing``: the vehicle's shared signing state (default: a private one, off);
    ``link_id``: the link id our signed frames carry (the runtime's link index);
    ``trusted``: unsigned frames pass even with a key set; ``on_fault(where, exc)``: told of a
    message that could not be encoded.
    """

    def __init__(self, sysid: int, compid: int = mavlink.MAV_COMP_ID_AUTOPILOT1,
                 signing: Signing | None = None, link_id: int = 0, trusted: bool = False,
                 on_fault: Callable[[str, Exception], None] | None = None) -> None:
        self._parser = mavlink.MAVLink(None, sysid, compid)
        self._parser.robust_parsing = True  # no key here: signatures are checked by `signing`
        self._tx = mavlink.MAVLink(None, sysid, compid)
        self.signing = signing if signing is not None else Signing()
        self.link_id = link_id
        self.trusted = trusted
        self.on_fault = on_fault
        self.mavlink1 = False  # the peer's latest frame was MAVLink 1
        self.stats = CodecStats()
        self.dropped: dict[str, int] = {}  # reason -> frames dropped from the latest datagram

    def decode(self, data: bytes) -> list[mavlink.MAVLink_message]:
        """The valid messages in one datagram; everything else is counted and dropped."""
        p = self._parser
        p.buf, p.buf_index = bytearray(), 0  # a datagram boundary is a frame boundary
        p.expected_length = mavlink.HEADER_LEN_V1 + 2
        p.have_prefix_error = False
        self.stats.datagrams += 1
        self.dropped = {}
        out: list[mavlink.MAVLink_message] = []
        try:
            msgs = p.parse_buffer(data) or []
        except Exception:  # pymavlink raises a few non-MAVError types on mangled frames
            self._drop("malformed")
            return out
        signing = self.signing
        for msg in msgs:
            if isinstance(msg, mavlink.MAVLink_bad_data):
                self._drop("malformed")
            elif isinstance(msg, mavlink.MAVLink_unknown):
                self._drop("unknown")
            else:
                frame = msg.get_msgbuf()
                if signing.active:
                    verdict = signing.check(bytes(frame), msg.get_srcSystem(), msg.get_srcComponent(),
                                            read_only(msg), self.trusted)
                    if not verdict.accepted:
                        self._drop(_REFUSAL[verdict])
                        continue
                    msg._signed = verdict is Verdict.SIGNED  # as pymavlink's own check sets it
                self.mavlink1 = frame[0] == MAGIC_V1
                out.append(msg)
        if p.buf_len() > 0:  # a truncated frame at the end of the datagram
            self._drop("malformed")
        self.stats.messages += len(out)
        return out

    def _drop(self, reason: str) -> None:
        setattr(self.stats, reason, getattr(self.stats, reason) + 1)
        self.dropped[reason] = self.dropped.get(reason, 0) + 1

    def encode(self, msg: mavlink.MAVLink_message) -> bytes | None:
        """One frame carrying ``msg`` from us, with this peer's next sequence number; None
        (counted, ``on_fault`` told) if it cannot be packed."""
        tx = self._tx
        v1 = self.mavlink1 and msg.get_msgId() < 256
        sign = tx.signing
        sign.sign_outgoing = self.signing.active and not v1  # MAVLink 1 cannot be signed
        try:
            if sign.sign_outgoing:
                sign.secret_key, sign.link_id = self.signing.key, self.link_id
                sign.timestamp = self.signing.next_timestamp()
            try:
                buf = msg.pack(tx, force_mavlink1=v1)
            except (OverflowError, ValueError, TypeError, mavlink.struct.error):
                buf = saturated(msg).pack(tx, force_mavlink1=v1)
                self.stats.saturated += 1
        except Exception as exc:  # noqa: BLE001 - one bad message must not stop the vehicle
            self.stats.unsendable += 1
            if self.on_fault is not None:
                self.on_fault(f"sending {msg.get_type()}", exc)
            return None
        tx.seq = (tx.seq + 1) % 256
        self.stats.sent += 1
        return bytes(buf)
