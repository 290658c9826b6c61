"""A fuzz corpus: valid frames of every message the dialect knows, and their mutations.

:func:`sample_messages` gives a valid, harmless instance of each message in the autopilot's
handler table (hand-made where the content matters, built from the field types otherwise, so
a new handler is covered at once), with targets set to the vehicle. :func:`corpus` packs them
as MAVLink 2 and (ids < 256) MAVLink 1 frames.

:func:`random_frame` builds a frame of *any* message of pymavlink's ardupilotmega dialect
(``mavlink_map``, a few hundred ids) straight from its wire layout, each field drawn over its
type: integers over their full range (and their limits), floats including NaN, infinities,
huge and denormal values and random bit patterns, char arrays of random bytes; targets the
vehicle, broadcast (0) or another system. :func:`sweep` is one such frame per id, per target
and per protocol version (MAVLink 1 where the id fits); :func:`setup_signing_specials` is
SETUP_SIGNING with hostile fields (timestamps 0, 2**48-1, 2**48, 2**64-2, 2**64-1; target 0,
ours, others; an all-zero or random key), unsigned and as a signed key rotation.

The mutators take a frame and a ``random.Random`` and return a datagram; those that change a
field *patch the payload* and recompute the CRC (with the message's CRC_EXTRA), so the frame
passes framing and reaches the handlers: NaN and infinities in float fields, extreme values in
enum fields, short payloads, unknown ids. :func:`datagrams` mixes it all.
"""

from __future__ import annotations

import math
import random
import re
import struct
from collections.abc import Callable, Iterator
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.autopilot import HANDLED_MESSAGES

m = mavlink
SYSID, COMPID = 255, m.MAV_COMP_ID_MISSIONPLANNER
TARGET = 1  # the vehicle's system id
NOT_FINITE = (math.nan, math.inf, -math.inf)
V1_MAX_ID = 255
_FORMAT_ITEM = re.compile(r"(\d*)([a-zA-Z?])")
_INT_LIMITS = {"b": (-128, 127), "B": (0, 255), "h": (-32768, 32767), "H": (0, 65535),
               "i": (-2**31, 2**31 - 1), "I": (0, 2**32 - 1), "q": (-2**63, 2**63 - 1),
               "Q": (0, 2**64 - 1)}


def message_class(name: str) -> type:
    return m.mavlink_map[getattr(m, f"MAVLINK_MSG_ID_{name}")]


def _generic(name: str) -> Any:
    """An instance of message ``name`` from its field types: targets ours, the rest zero."""
    cls = message_class(name)
    values = []
    for field, ftype, n in zip(cls.fieldnames, cls.fieldtypes, _lengths(cls)):
        if field in ("target_system", "target"):
            values.append(TARGET)
        elif field == "target_component":
            values.append(1)
        elif ftype == "char":
            values.append(b"")
        elif n:
            values.append([0] * n)
        else:
            values.append(0.0 if ftype in ("float", "double") else 0)
    return cls(*values)


def _lengths(cls: type) -> list[int]:
    """Array lengths in ``fieldnames`` order (0 for scalars)."""
    by_name = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    return [by_name[f] for f in cls.fieldnames]


def _commands(mav) -> list[Any]:
    """COMMAND_LONG / COMMAND_INT the vehicle supports, with arguments that keep a GUIDED hover."""
    nan = math.nan

    def long(cmd, *p):
        p = (list(p) + [0.0] * 7)[:7]
        return mav.command_long_encode(TARGET, 1, cmd, 0, *p)
    return [
        long(m.MAV_CMD_DO_SET_MODE, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4),
        long(m.MAV_CMD_COMPONENT_ARM_DISARM, 1),
        long(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10),
        long(m.MAV_CMD_CONDITION_YAW, 90, 0, 1, 0),
        long(m.MAV_CMD_DO_CHANGE_SPEED, 1, 5),
        long(m.MAV_CMD_DO_REPOSITION, -1, 1, 0, nan, nan, nan, 10),
        long(m.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, -35.363261, 149.165230, 584.0),  # home stays
        long(m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_ATTITUDE, 100000),
        long(m.MAV_CMD_GET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_ATTITUDE),
        long(m.MAV_CMD_REQUEST_MESSAGE, m.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
        long(m.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1),
        long(31000),  # not supported: UNSUPPORTED
        mav.command_int_encode(TARGET, 1, m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, m.MAV_CMD_DO_REPOSITION,
                               0, 0, -1, 1, 0, 0, 2**31 - 1, 2**31 - 1, 10.0),
        mav.command_int_encode(TARGET, 1, m.MAV_FRAME_GLOBAL, m.MAV_CMD_CONDITION_YAW, 0, 0,
                               180, 0, 1, 0, 0, 0, 0.0),
    ]


def sample_messages() -> list[Any]:
    """Valid instances of every handled message (several for the commands)."""
    mav = m.MAVLink(None, SYSID, COMPID)
    made = {
        "HEARTBEAT": [mav.heartbeat_encode(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)],
        "COMMAND_LONG": [c for c in _commands(mav) if c.get_type() == "COMMAND_LONG"],
        "COMMAND_INT": [c for c in _commands(mav) if c.get_type() == "COMMAND_INT"],
        "SET_MODE": [mav.set_mode_encode(TARGET, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)],
        "SET_POSITION_TARGET_LOCAL_NED": [mav.set_position_target_local_ned_encode(
            0, TARGET, 1, m.MAV_FRAME_LOCAL_NED, 0b100111111000, 0, 0, -10, 0, 0, 0, 0, 0, 0, 0, 0)],
        "SET_POSITION_TARGET_GLOBAL_INT": [mav.set_position_target_global_int_encode(
            0, TARGET, 1, m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0b100111111000,
            -353632610, 1491652300, 10, 0, 0, 0, 0, 0, 0, 0, 0)],
        "PARAM_REQUEST_READ": [mav.param_request_read_encode(TARGET, 1, b"SIM_MASS", -1),
                               mav.param_request_read_encode(TARGET, 1, b"", 3)],
        "PARAM_SET": [mav.param_set_encode(TARGET, 1, b"SIM_WIND_SPD", 0.5, m.MAV_PARAM_TYPE_REAL32)],
        "MISSION_COUNT": [mav.mission_count_encode(TARGET, 1, 0, 0)],
        "MANUAL_CONTROL": [mav.manual_control_encode(TARGET, 0, 0, 500, 0, 0)],
        "RC_CHANNELS_OVERRIDE": [mav.rc_channels_override_encode(TARGET, 1, *[1500] * 8)],
        "REQUEST_DATA_STREAM": [mav.request_data_stream_encode(TARGET, 1, m.MAV_DATA_STREAM_ALL, 4, 1)],
        "FILE_TRANSFER_PROTOCOL": [mav.file_transfer_protocol_encode(
            0, TARGET, 1, [1, 0, 0, 4, 8, 0] + [0] * 6 + list(b"@PARAM/p") + [0] * 231)],
        "SETUP_SIGNING": [mav.setup_signing_encode(TARGET, 1, [0] * 32, 0)],  # off: harmless
    }
    return [msg for name in HANDLED_MESSAGES for msg in made.get(name) or [_generic(name)]]


def pack(msg: Any, mavlink1: bool = False, seq: int = 0) -> bytes:
    """One frame of ``msg`` from the test GCS."""
    mav = m.MAVLink(None, SYSID, COMPID)
    mav.seq = seq
    return bytes(msg.pack(mav, force_mavlink1=mavlink1))


def corpus() -> list[bytes]:
    """Every sample as a MAVLink 2 frame, and as MAVLink 1 where the id fits."""
    out = []
    for i, msg in enumerate(sample_messages()):
        out.append(pack(msg, seq=i % 256))
        if msg.get_msgId() <= V1_MAX_ID:
            out.append(pack(msg, mavlink1=True, seq=i % 256))
    return out


# --------------------------------------------------------------------------- every message of the dialect

#: every message id pymavlink's ardupilotmega dialect knows
DIALECT_IDS: tuple[int, ...] = tuple(sorted(m.mavlink_map))
V1_IDS: tuple[int, ...] = tuple(i for i in DIALECT_IDS if i <= V1_MAX_ID)
OTHER_SYSTEMS = (2, 254, 255)  # not the vehicle (255 is also our own GCS id)
BROADCAST = 0
TARGET_FIELDS = ("target_system", "target")
_FLOAT_SPECIAL = {
    "f": (math.nan, math.inf, -math.inf, -0.0, 3.4028234663852886e38, -3.4028234663852886e38,
          1.401298464324817e-45, 1.1754942106924411e-38, 1e30, -1e30, 2.0**24 + 1),
    "d": (math.nan, math.inf, -math.inf, -0.0, 1.7976931348623157e308, -1.7976931348623157e308,
          5e-324, 2.2250738585072014e-308, 1e300, 2.0**53 + 1),
}
_PRINTABLE = bytes(range(0x20, 0x7F))


def message_name(msg_id: int) -> str:
    cls = m.mavlink_map.get(msg_id)
    return cls.msgname if cls is not None else f"UNKNOWN_{msg_id}"


class _Layout:
    """A message's wire layout, for building payloads fast: (field, struct code, count) in
    wire order, and where its targets are."""

    __slots__ = ("cls", "items", "unpacker", "target", "component", "has_target", "flat")

    def __init__(self, cls: type) -> None:
        self.cls, self.unpacker = cls, cls.unpacker
        slots = field_slots(cls)
        self.items = [(name, code, n) for name, (_, code, n) in slots.items()]
        names = [name for name, _, _ in self.items]
        self.target = next((names.index(f) for f in TARGET_FIELDS if f in names), None)
        self.component = names.index("target_component") if "target_component" in names else None
        self.has_target = self.target is not None
        self.flat, i = [], 0  # each wire item's first index among the packed values
        for _name, code, n in self.items:
            self.flat.append(i)
            i += 1 if code == "s" else n


_LAYOUTS: dict[int, _Layout] = {}


def _layout_of(msg_id: int) -> _Layout:
    lay = _LAYOUTS.get(msg_id)
    if lay is None:
        lay = _LAYOUTS[msg_id] = _Layout(m.mavlink_map[msg_id])
    return lay


def random_int(code: str, rng: random.Random) -> int:
    """An integer of struct type ``code``: a limit, 0, ±1 or anything in range."""
    lo, hi = _INT_LIMITS[code]
    r = rng.random()
    if r < 0.3:
        return rng.choice((lo, hi, 0, 1, hi - 1, lo + 1 if lo else 2, -1 if lo else hi))
    if r < 0.5:
        return rng.randint(max(lo, -300), min(hi, 300))  # small: enum values, indices, counts
    return rng.randint(lo, hi)


def random_float(code: str, rng: random.Random) -> float:
    """A float of struct type ``code`` ('f' or 'd'): NaN, ±inf, ±huge, denormal, -0, a random
    bit pattern, or an ordinary value."""
    r = rng.random()
    if r < 0.35:
        return rng.choice(_FLOAT_SPECIAL[code])
    if r < 0.6:
        size = 4 if code == "f" else 8
        return struct.unpack(f"<{code}", rng.randbytes(size))[0]
    return rng.uniform(-1e4, 1e4) if r < 0.9 else rng.uniform(-1.0, 1.0)


def random_chars(n: int, rng: random.Random) -> bytes:
    """``n`` bytes for a char array: random bytes, printable text, or shorter (NUL-padded)."""
    r = rng.random()
    if r < 0.4:
        return rng.randbytes(n)
    if r < 0.7:
        return bytes(rng.choice(_PRINTABLE) for _ in range(rng.randrange(n + 1)))
    return rng.randbytes(rng.randrange(n + 1))


def random_payload(msg_id: int, rng: random.Random, target: int = TARGET) -> bytes:
    """A whole payload of message ``msg_id``, every field random over its type, the target
    system ``target`` (and the target component 1 or 0, broadcast)."""
    lay = _layout_of(msg_id)
    values: list[Any] = []
    for _name, code, n in lay.items:
        if code == "s":
            values.append(random_chars(n, rng))
        elif code in ("f", "d"):
            values.extend(random_float(code, rng) for _ in range(n))
        else:
            values.extend(random_int(code, rng) for _ in range(n))
    if lay.target is not None or lay.component is not None:
        flat = lay.flat
        if lay.target is not None:
            values[flat[lay.target]] = target
        if lay.component is not None:
            values[flat[lay.component]] = 0 if target == BROADCAST else rng.choice((1, 1, 1, 0))
    return lay.unpacker.pack(*values)


def frame(msg_id: int, payload: bytes, mavlink1: bool = False, seq: int = 0, sysid: int = SYSID,
          compid: int = COMPID) -> bytes:
    """An unsigned frame of ``payload`` as message ``msg_id``, from us, with a valid CRC (the
    dialect's CRC_EXTRA; 0 for an unknown id). MAVLink 2 trims trailing zeros, as pymavlink does."""
    if mavlink1:
        head = bytes((m.PROTOCOL_MARKER_V1, len(payload), seq, sysid, compid, msg_id & 0xFF))
    else:
        plen = len(payload)
        while plen > 1 and payload[plen - 1] == 0:
            plen -= 1
        payload = payload[:plen]
        head = bytes((m.PROTOCOL_MARKER_V2, plen, 0, 0, seq, sysid, compid)) + msg_id.to_bytes(3, "little")
    cls = m.mavlink_map.get(msg_id)
    crc = m.x25crc(head[1:] + payload)
    crc.accumulate(bytes((cls.crc_extra if cls else 0,)))
    return head + payload + struct.pack("<H", crc.crc)


def random_frame(msg_id: int, rng: random.Random, target: int = TARGET, mavlink1: bool = False,
                 seq: int | None = None) -> bytes:
    """A frame of message ``msg_id`` (any id of the dialect) with random field values that
    passes framing: it reaches the vehicle's handlers (or its "not handled" path)."""
    seq = rng.randrange(256) if seq is None else seq
    return frame(msg_id, random_payload(msg_id, rng, target), mavlink1 and msg_id <= V1_MAX_ID, seq)


def has_target(msg_id: int) -> bool:
    return _layout_of(msg_id).has_target


def sweep(seed: int = 0) -> list[bytes]:
    """One random-valued frame of every message of the dialect, addressed to the vehicle and
    (messages with a target) broadcast, as MAVLink 2 and, where the id fits, MAVLink 1."""
    rng = random.Random(seed)
    out = []
    for msg_id in DIALECT_IDS:
        targets = (TARGET, BROADCAST) if has_target(msg_id) else (TARGET,)
        for v1 in (False, True) if msg_id <= V1_MAX_ID else (False,):
            out.extend(random_frame(msg_id, rng, t, v1) for t in targets)
    return out


# SETUP_SIGNING with hostile fields. initial_timestamp is a uint64: 2**48 and beyond cannot be
# sent in a 48-bit signature timestamp; 2**64-1 (and -2) leave no room for the "+1 per frame"
# of the next outgoing signed frames.
SIGNING_TIMESTAMPS = (0, 2**48 - 1, 2**48, 2**64 - 2, 2**64 - 1)
SIGNING_TARGETS = (BROADCAST, TARGET, 2, 255)


def signing_keys(rng: random.Random) -> dict[str, bytes]:
    return {"zero": bytes(32), "random": rng.randbytes(32)}


def setup_signing(key: bytes, initial_timestamp: int, target: int = TARGET,
                  signed_with: bytes | None = None, gcs_timestamp: int = 1000, seq: int = 0) -> bytes:
    """One SETUP_SIGNING frame from us; ``signed_with``: signed with that key (link 0) at
    ``gcs_timestamp``, as the key owner rotating the key would send it."""
    mav = m.MAVLink(None, SYSID, COMPID)
    mav.seq = seq
    if signed_with is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing = signed_with, True
        mav.signing.link_id, mav.signing.timestamp = 0, gcs_timestamp
    msg = mav.setup_signing_encode(target, 1, list(key), initial_timestamp)
    return bytes(msg.pack(mav))


def setup_signing_specials(seed: int = 0) -> list[tuple[dict, list[bytes]]]:
    """SETUP_SIGNING with hostile fields, each ``(what, frames)`` to send in order to a fresh
    vehicle on the ground (disarmed: armed, SETUP_SIGNING is refused anyway):

    - unsigned: every SIGNING_TIMESTAMPS x SIGNING_TARGETS x (all-zero key, random key);
    - a rotation: a random key set with timestamp 1, then SETUP_SIGNING signed with it
      carrying each SIGNING_TIMESTAMPS and an all-zero or another random key.
    """
    rng = random.Random(seed)
    out: list[tuple[dict, list[bytes]]] = []
    for stamp in SIGNING_TIMESTAMPS:
        for target in SIGNING_TARGETS:
            for kind, key in signing_keys(rng).items():
                out.append(({"initial_timestamp": stamp, "target_system": target, "key": kind,
                             "signed": False}, [setup_signing(key, stamp, target)]))
    for stamp in SIGNING_TIMESTAMPS:
        for kind, key in signing_keys(rng).items():
            first = rng.randbytes(32)
            out.append(({"initial_timestamp": stamp, "target_system": TARGET, "key": kind,
                         "signed": True, "first_key": first.hex()},
                        [setup_signing(first, 1), setup_signing(key, stamp, signed_with=first, seq=1)]))
    return out


# --------------------------------------------------------------------------- frame surgery


def layout(frame: bytes) -> tuple[int, int, int]:
    """(header length, payload length, message id) of a MAVLink 1 or 2 frame."""
    if frame[0] == m.PROTOCOL_MARKER_V1:
        return m.HEADER_LEN_V1, frame[1], frame[5]
    return m.HEADER_LEN_V2, frame[1], frame[7] | frame[8] << 8 | frame[9] << 16


def with_payload(frame_: bytes, payload: bytes, msg_id: int | None = None) -> bytes:
    """``frame_`` with another payload (and id), its length and CRC recomputed; unsigned."""
    head_len, _, old_id = layout(frame_)
    msg_id = old_id if msg_id is None else msg_id
    head = bytearray(frame_[:head_len])
    head[1] = len(payload)
    if head_len == m.HEADER_LEN_V1:
        head[5] = msg_id & 0xFF
    else:
        head[2] &= ~m.MAVLINK_IFLAG_SIGNED
        head[7:10] = msg_id.to_bytes(3, "little")
    cls = m.mavlink_map.get(msg_id)
    crc = m.x25crc(bytes(head[1:]) + payload)
    crc.accumulate(bytes((cls.crc_extra if cls else 0,)))
    return bytes(head) + payload + struct.pack("<H", crc.crc)


def field_slots(cls: type) -> dict[str, tuple[int, str, int]]:
    """Field name -> (byte offset in the payload, struct code, count) from the wire layout."""
    slots, offset = {}, 0
    items = _FORMAT_ITEM.findall(cls.unpacker.format.lstrip("<"))
    for name, (count, code) in zip(cls.ordered_fieldnames, items):
        n = int(count or 1)
        slots[name] = (offset, code, n)
        offset += struct.calcsize(f"<{n}{code}")
    return slots


def patched(frame: bytes, field: str, value: float) -> bytes:
    """``frame`` with one scalar field (or the first element of an array) set to ``value``."""
    head_len, length, msg_id = layout(frame)
    cls = m.mavlink_map[msg_id]
    payload = bytearray(frame[head_len:head_len + length])
    payload.extend(bytes(cls.unpacker.size - len(payload)))  # MAVLink 2 trims trailing zeros
    offset, code, _ = field_slots(cls)[field]
    struct.pack_into(f"<{'B' if code == 's' else code}", payload, offset, value)
    return with_payload(frame, bytes(payload))


def float_fields(cls: type) -> list[str]:
    return [f for f, t in zip(cls.fieldnames, cls.fieldtypes) if t in ("float", "double")]


def not_finite_variants(frames: list[bytes] | None = None) -> Iterator[bytes]:
    """Every frame with NaN, +inf and -inf in each of its float fields, one at a time."""
    for frame in frames if frames is not None else corpus():
        cls = m.mavlink_map[layout(frame)[2]]
        for field in float_fields(cls):
            for value in NOT_FINITE:
                yield patched(frame, field, value)


# --------------------------------------------------------------------------- mutators


def truncate(frame: bytes, rng: random.Random) -> bytes:
    return frame[:rng.randrange(1, len(frame))]


def flip_bits(frame: bytes, rng: random.Random) -> bytes:
    data = bytearray(frame)
    for _ in range(rng.randint(1, 8)):
        data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
    return bytes(data)


def bad_crc(frame: bytes, rng: random.Random) -> bytes:
    return frame[:-2] + bytes(b ^ rng.randint(1, 255) for b in frame[-2:])


def bad_length(frame: bytes, rng: random.Random) -> bytes:
    return frame[:1] + bytes(((frame[1] + rng.randint(1, 255)) % 256,)) + frame[2:]


_UNKNOWN_V1 = tuple(i for i in range(1, 256) if i not in m.mavlink_map)
_UNKNOWN_V2 = tuple(i for i in range(1, 65536) if i not in m.mavlink_map)


def unknown_id(frame: bytes, rng: random.Random) -> bytes:
    """A valid-looking frame with a message id this dialect does not know."""
    ids = _UNKNOWN_V1 if frame[0] == m.PROTOCOL_MARKER_V1 else _UNKNOWN_V2
    head_len, length, _ = layout(frame)
    return with_payload(frame, frame[head_len:head_len + length], rng.choice(ids))


def enum_extreme(frame: bytes, rng: random.Random) -> bytes:
    """An enum field (or, lacking one, any integer field) at a limit of its type; valid CRC."""
    cls = m.mavlink_map[layout(frame)[2]]
    slots = field_slots(cls)
    fields = [f for f in cls.fieldenums_by_name if f in slots] or \
             [f for f, (_, code, n) in slots.items() if code in _INT_LIMITS and n == 1] or \
             [f for f, (_, code, n) in slots.items() if code in _INT_LIMITS]  # an array's first
    if not fields:
        return not_finite(frame, rng) if float_fields(cls) else short_payload(frame, rng)
    field = rng.choice(fields)
    lo, hi = _INT_LIMITS[slots[field][1]]
    return patched(frame, field, rng.choice((lo, hi, hi - 1, lo + 1 if lo else 1)))


def not_finite(frame: bytes, rng: random.Random) -> bytes:
    """A float field NaN or infinite; valid CRC (an enum extreme if there is no float)."""
    fields = float_fields(m.mavlink_map[layout(frame)[2]])
    if not fields:
        return enum_extreme(frame, rng)
    return patched(frame, rng.choice(fields), rng.choice(NOT_FINITE))


def short_payload(frame: bytes, rng: random.Random) -> bytes:
    """Fewer payload bytes than the message has, valid CRC (MAVLink 2 zero-fills them)."""
    head_len, length, _ = layout(frame)
    return with_payload(frame, frame[head_len:head_len + rng.randrange(0, max(length, 1))])


def junk_signature(frame: bytes, rng: random.Random) -> bytes:
    """The signed flag with 13 random bytes of 'signature' (MAVLink 2 only)."""
    if frame[0] != m.PROTOCOL_MARKER_V2:
        return bad_crc(frame, rng)
    head = bytearray(with_payload(frame, frame[10:10 + frame[1]]))
    head[2] |= m.MAVLINK_IFLAG_SIGNED
    crc = m.x25crc(bytes(head[1:-2]))
    crc.accumulate(bytes((m.mavlink_map[layout(frame)[2]].crc_extra,)))
    return bytes(head[:-2]) + struct.pack("<H", crc.crc) + rng.randbytes(13)


def random_bytes(frame: bytes, rng: random.Random) -> bytes:
    """Random bytes, sometimes behind a MAVLink start byte."""
    data = rng.randbytes(rng.randrange(0, 300))
    return rng.choice((b"", b"\xfd", b"\xfe")) + data


def stacked(frame: bytes, rng: random.Random) -> bytes:
    """The frame, then a mutated copy and more garbage, in one datagram."""
    return frame + rng.choice(MUTATORS[:-1])(frame, rng) + rng.randbytes(rng.randrange(0, 20))


MUTATORS: tuple[Callable[[bytes, random.Random], bytes], ...] = (
    truncate, flip_bits, bad_crc, bad_length, unknown_id, enum_extreme, not_finite, short_payload,
    junk_signature, random_bytes, stacked)


def random_datagram(rng: random.Random, frames: list[bytes]) -> bytes:
    """One hostile datagram: a random-valued frame of any dialect message (to us, broadcast or
    another system; either version) or one of ``frames``; as it is or mutated."""
    if rng.random() < 0.25:
        base = rng.choice(frames)
    else:
        r = rng.random()
        target = TARGET if r < 0.6 else BROADCAST if r < 0.9 else rng.choice(OTHER_SYSTEMS)
        base = random_frame(rng.choice(DIALECT_IDS), rng, target, rng.random() < 0.3)
    return base if rng.random() < 0.4 else rng.choice(MUTATORS)(base, rng)


def datagrams(count: int, seed: int = 0) -> Iterator[bytes]:
    """``count`` datagrams: random-valued frames of every dialect message and the handled
    samples (:func:`corpus`), 40% as they are (they pass framing), the rest mutated."""
    rng = random.Random(seed)
    frames = corpus()
    for _ in range(count):
        yield random_datagram(rng, frames)
