"""MAVLink 2 message signing, pure: keys, frames and timestamps are arguments.

The rules are the MAVLink guide's (mavlink.io, "Message Signing"):

- a signed frame carries 13 more bytes: link id, a 48-bit timestamp (10 us units since
  2015-01-01 GMT) and sha256(key + the frame up to and including the timestamp)[:6];
- the timestamps of a stream, ``(sysid, compid, link id)``, must increase: a frame whose
  timestamp is not after its stream's last is a replay;
- a new stream is accepted if its timestamp is at most one minute behind the local one;
- the local timestamp becomes that of every correctly signed frame that is ahead of it (never
  that of a badly signed one) and goes up by one per frame sent; the shell also moves it to the
  wall clock (:meth:`Signing.advance_clock`), since this module reads no clock.

Unlike pymavlink's ``MAVLink.check_signature``, the signature is verified *before* the stream
table is touched, so a forged frame can neither poison a stream with a future timestamp nor
move the clock. With a key set, :func:`read_only` decides which unsigned messages may still
pass (HEARTBEAT and requests that change nothing); everything else must be signed.
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import re
import struct
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

KEY_LEN = 32
SIGNATURE_BLOCK_LEN = 13           # link id (1) + timestamp (6) + signature (6)
SIGNATURE_LEN = 6
IFLAG_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
MAVLINK_EPOCH_UNIX_S = 1_420_070_400  # 2015-01-01 00:00:00 GMT
TIMESTAMP_PER_S = 100_000             # timestamp units (10 us) per second
NEW_STREAM_BEHIND_MAX = 60 * TIMESTAMP_PER_S  # a new stream may lag the local timestamp this much
STREAMS_MAX = 256                     # streams remembered; the least recently heard goes first
TIMESTAMP_MAX = 2**48 - 1             # the field is 48 bits wide; ours saturates here
#: the largest initial_timestamp SETUP_SIGNING may set: a year short of the end (the year
#: 2103), so the vehicle's own timestamps keep rising for a year
SETUP_TIMESTAMP_MAX = TIMESTAMP_MAX - 365 * 86400 * TIMESTAMP_PER_S

#: messages that change nothing on the vehicle: with a key set they may still come unsigned
READ_ONLY_MESSAGES = frozenset({
    "HEARTBEAT", "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "MISSION_REQUEST_LIST",
    "MISSION_REQUEST_INT", "MISSION_REQUEST", "TIMESYNC", "RADIO_STATUS", "LOG_REQUEST_LIST",
    "LOG_REQUEST_DATA", "LOG_REQUEST_END"})
#: commands (COMMAND_LONG / COMMAND_INT) that only ask for information
READ_ONLY_COMMANDS = frozenset({
    mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL,
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, mavlink.MAV_CMD_REQUEST_PROTOCOL_VERSION})

_TIMESTAMP = struct.Struct("<Q")  # the 48-bit timestamp, read through 8 bytes


class SigningKeyError(ValueError):
    """A key file or key that cannot be used; the message says why."""


class Verdict(enum.Enum):
    """What :meth:`Signing.check` decided about one frame."""

    OFF = "off"                      # accepted: no key is set
    SIGNED = "signed"                # accepted: a good signature and a fresh timestamp
    READ_ONLY = "read_only"          # accepted: unsigned, but it changes nothing
    TRUSTED = "trusted"              # accepted: unsigned, from a trusted link (ArduPilot's USB)
    UNSIGNED = "unsigned"            # refused: unsigned (or MAVLink 1) and it would change state
    BAD_SIGNATURE = "bad_signature"  # refused: the signature does not match the key
    REPLAY = "replay"                # refused: not after its stream's last timestamp
    STALE = "stale"                  # refused: a new stream more than a minute behind

    @property
    def accepted(self) -> bool:
        return self in (Verdict.OFF, Verdict.SIGNED, Verdict.READ_ONLY, Verdict.TRUSTED)


@dataclass
class SigningStats:
    """Frames checked, by verdict name."""

    counts: dict[str, int] = field(default_factory=lambda: {v.value: 0 for v in Verdict})

    @property
    def refused(self) -> int:
        return sum(n for name, n in self.counts.items() if not Verdict(name).accepted)


def timestamp_from_unix(unix_s: float) -> int:
    """A signing timestamp (10 us units since 2015-01-01 GMT) from Unix time (s)."""
    return max(0, int((unix_s - MAVLINK_EPOCH_UNIX_S) * TIMESTAMP_PER_S))


def frame_signature(key: bytes, signed_part: bytes) -> bytes:
    """The 6-byte signature of a frame: ``signed_part`` ends with the link id and timestamp."""
    return hashlib.sha256(key + signed_part).digest()[:SIGNATURE_LEN]


def is_signed(frame: bytes) -> bool:
    """True for a MAVLink 2 frame with the signed flag set."""
    return len(frame) > 2 and frame[0] == mavlink.PROTOCOL_MARKER_V2 and bool(frame[2] & IFLAG_SIGNED)


def read_only(msg: Any) -> bool:
    """True for a message that changes nothing on the vehicle (it may pass unsigned)."""
    name = msg.get_type()
    if name in READ_ONLY_MESSAGES:
        return True
    return name in ("COMMAND_LONG", "COMMAND_INT") and msg.command in READ_ONLY_COMMANDS


def parse_key(data: bytes, what: str = "key") -> bytes:
    """A 32-byte secret from 32 raw bytes or 64 hex digits (surrounding whitespace ignored)."""
    if len(data) == KEY_LEN:
        key = bytes(data)
    elif re.fullmatch(rb"[0-9A-Fa-f]{64}", data.strip()):
        key = bytes.fromhex(data.strip().decode())
    else:
        raise SigningKeyError(f"{what}: expected 32 raw bytes or 64 hex digits, got {len(data)} bytes")
    if key == bytes(KEY_LEN):
        raise SigningKeyError(f"{what}: an all-zero key means 'signing off'; use a random key")
    return key


def unsigned_frame(msg: Any) -> bytes:
    """The frame of ``msg`` without its signature (flag cleared, CRC recomputed), for logs:
    signatures are kept out of tlogs, as the MAVLink guide asks."""
    frame = bytes(msg.get_msgbuf())
    if not is_signed(frame):
        return frame
    body = bytearray(frame[:-(SIGNATURE_BLOCK_LEN + 2)])
    body[2] &= ~IFLAG_SIGNED
    crc = mavlink.x25crc(body[1:])
    crc.accumulate(bytes((msg.crc_extra,)))
    return bytes(body) + struct.pack("<H", crc.crc)


class Signing:
    """One vehicle's signing state: the key (None: off), the local timestamp, the streams.

    ``unsigned_read_only``: with a key set, unsigned :func:`read_only` messages still pass
    (the default); False refuses every unsigned frame. Shared by every peer's codec.
    """

    def __init__(self, key: bytes | None = None, *, timestamp: int = 0,
                 unsigned_read_only: bool = True) -> None:
        self._key: bytes | None = None
        self.timestamp = timestamp
        self.unsigned_read_only = unsigned_read_only
        self.streams: OrderedDict[tuple[int, int, int], int] = OrderedDict()
        self.stats = SigningStats()
        self.set_key(key)

    @property
    def key(self) -> bytes | None:
        return self._key

    @property
    def active(self) -> bool:
        return self._key is not None

    def set_key(self, key: bytes | None, timestamp: int = 0) -> None:
        """A new key (None: signing off); the stream table starts afresh and the local
        timestamp becomes at least ``timestamp`` (0..TIMESTAMP_MAX)."""
        if key is not None and len(key) != KEY_LEN:
            raise SigningKeyError(f"a signing key is {KEY_LEN} bytes, not {len(key)}")
        if not 0 <= timestamp <= TIMESTAMP_MAX:
            raise SigningKeyError(f"a signing timestamp is 48 bits, not {timestamp}")
        self._key = bytes(key) if key is not None else None
        self.streams.clear()
        self.advance_clock(timestamp)

    def advance_clock(self, timestamp: int) -> None:
        """Move the local timestamp forward to ``timestamp`` (never back, never past 48 bits)."""
        if timestamp > self.timestamp:
            self.timestamp = min(timestamp, TIMESTAMP_MAX)

    def next_timestamp(self) -> int:
        """The timestamp for the next frame sent: one more than the last, saturating at
        TIMESTAMP_MAX (the year 2104 by the wall clock)."""
        self.timestamp = min(self.timestamp + 1, TIMESTAMP_MAX)
        return self.timestamp

    def check(self, frame: bytes, src_system: int, src_component: int, read_only: bool,
              trusted: bool = False) -> Verdict:
        """Whether one whole, CRC-checked frame may be handled (and count it). ``trusted``: it
        came over a trusted link, where unsigned frames pass (signed ones are still checked)."""
        verdict = self._verdict(frame, src_system, src_component, read_only, trusted)
        self.stats.counts[verdict.value] += 1
        return verdict

    def _verdict(self, frame: bytes, src_system: int, src_component: int, read_only: bool,
                 trusted: bool) -> Verdict:
        key = self._key
        if key is None:
            return Verdict.OFF
        if not is_signed(frame) or len(frame) < SIGNATURE_BLOCK_LEN + 12:
            if trusted:
                return Verdict.TRUSTED
            return Verdict.READ_ONLY if read_only and self.unsigned_read_only else Verdict.UNSIGNED
        link_id = frame[-SIGNATURE_BLOCK_LEN]
        stamp = _TIMESTAMP.unpack(frame[-12:-6] + b"\0\0")[0]
        if not hmac.compare_digest(frame_signature(key, frame[:-SIGNATURE_LEN]), frame[-SIGNATURE_LEN:]):
            return Verdict.BAD_SIGNATURE
        stream = (src_system, src_component, link_id)
        last = self.streams.get(stream)
        if last is not None and stamp <= last:
            return Verdict.REPLAY
        if last is None and stamp + NEW_STREAM_BEHIND_MAX < self.timestamp:
            return Verdict.STALE
        self.streams[stream] = stamp
        self.streams.move_to_end(stream)
        if len(self.streams) > STREAMS_MAX:
            self.streams.popitem(last=False)
        self.advance_clock(stamp)
        return Verdict.SIGNED


def apply_setup_signing(signing: Signing, msg: Any, sysid: int, armed: bool,
                        trusted: bool) -> tuple[bool, str]:
    """Carry out a SETUP_SIGNING message: (done, what to tell the GCS).

    Who may: a peer on a trusted link (``trusted``: the operator named the link), or, once a
    key is set, a frame signed with it (the key holder rotates or clears it). So a stranger
    cannot put a key on a keyless vehicle and lock its owner out. It must name this system
    (never broadcast), is refused while armed (a key change in flight could lock the GCS out)
    and its ``initial_timestamp`` must leave a year before the 48-bit field runs out
    (SETUP_TIMESTAMP_MAX; beyond it our frames would repeat a timestamp and be refused as
    replays). An all-zero key turns signing off.
    """
    if msg.target_system != sysid:
        return False, "SETUP_SIGNING refused: it must be addressed to this system"
    if not trusted and not (signing.active and getattr(msg, "_signed", False)):
        return False, ("SETUP_SIGNING refused: not from a trusted link "
                       "(start mavhexa with --link URL,trusted)")
    if armed:
        return False, "SETUP_SIGNING refused: armed"
    if not 0 <= msg.initial_timestamp <= SETUP_TIMESTAMP_MAX:
        return False, "SETUP_SIGNING refused: initial_timestamp beyond 48 bits, or within a year of it"
    key = bytes(msg.secret_key)
    if key == bytes(KEY_LEN):
        signing.set_key(None)
        return True, "Signing off"
    signing.set_key(key, msg.initial_timestamp)
    return True, "Signing key set"
