"""The per-peer codec: round trips, hostile datagrams, MAVLink 1."""

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.link.codec import PeerCodec

GCS = mavlink.MAVLink(None, 255, 190)


def frame(msg, mav=GCS, v1=False) -> bytes:
    buf = bytes(msg.pack(mav, force_mavlink1=v1))
    mav.seq = (mav.seq + 1) % 256
    return buf


def hb():
    return mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)


def test_decode_and_encode_round_trip():
    c = PeerCodec(1)
    [m] = c.decode(frame(hb()))
    assert m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 255
    out = c.encode(mavlink.MAVLink_heartbeat_message(13, 3, 1, 4, 3, 3))
    assert out[0] == 0xFD  # MAVLink 2
    rx = mavlink.MAVLink(None, 255, 190)
    [back] = rx.parse_buffer(out)
    assert back.get_srcSystem() == 1 and back.get_srcComponent() == 1 and back.custom_mode == 4
    second = c.encode(hb())
    assert rx.parse_buffer(second)[0].get_seq() == 1


def test_two_frames_in_one_datagram():
    c = PeerCodec(1)
    assert [m.get_type() for m in c.decode(frame(hb()) + frame(hb()))] == ["HEARTBEAT"] * 2


def test_garbage_is_counted_and_does_not_poison_the_next_datagram():
    c = PeerCodec(1)
    good = frame(hb())
    assert c.decode(b"\xfd\x09\x00\x00\x07garbage-and-a-half-frame") == []
    assert c.decode(good[:-5]) == []        # a truncated frame
    assert [m.get_type() for m in c.decode(good)] == ["HEARTBEAT"]
    assert c.stats.malformed >= 2 and c.stats.datagrams == 3 and c.stats.messages == 1


def test_bad_crc_is_malformed():
    c = PeerCodec(1)
    bad = bytearray(frame(hb()))
    bad[-1] ^= 0xFF
    assert c.decode(bytes(bad)) == [] and c.stats.malformed == 1


def test_unknown_message_id_is_counted():
    c = PeerCodec(1)
    msg = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    buf = bytearray(frame(msg))
    buf[7:10] = (60001).to_bytes(3, "little")  # an id this dialect does not know
    assert c.decode(bytes(buf)) == [] and c.stats.unknown == 1


def test_mavlink1_peer_is_answered_in_mavlink1():
    c = PeerCodec(1)
    [m] = c.decode(frame(hb(), v1=True))
    assert m.get_type() == "HEARTBEAT" and c.mavlink1
    out = c.encode(mavlink.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0))
    assert out[0] == 0xFE
    big = c.encode(mavlink.MAVLink_debug_float_array_message(0, b"x", 1, [0.0] * 58))
    assert big[0] == 0xFD  # id 350 does not fit MAVLink 1
    c.decode(frame(hb()))
    assert not c.mavlink1


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=300))
def test_random_bytes_never_raise(data):
    c = PeerCodec(1)
    for m in c.decode(data):
        assert m.get_type() != "BAD_DATA"
    assert c.stats.datagrams == 1


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 60), st.integers(0, 255))
def test_mutated_frames_never_raise(pos, value):
    c = PeerCodec(1)
    good = bytearray(frame(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)))
    if pos < len(good):
        good[pos] = value
    c.decode(bytes(good))


def test_values_beyond_their_wire_types_are_sent_saturated():
    """A diverged state (vz beyond int16 cm/s, a current beyond int16 cA, a rate beyond float32)
    still reaches the GCS, clipped, instead of making the message unsendable."""
    from pymavlink.dialects.v20 import ardupilotmega as m
    codec = PeerCodec(1)
    rx = m.MAVLink(None, 255, 190)
    gpi = m.MAVLink_global_position_int_message(1, 0, 0, 0, 0, 0, 0, -47500, 0)
    status = m.MAVLink_sys_status_message(0, 0, 0, 0, 16000, 1_000_000, 50, 0, 0, 0, 0, 0, 0)
    att = m.MAVLink_attitude_message(1, 0.0, 0.0, 0.0, 2e39, -2e39, float("nan"))
    got = [rx.parse_buffer(codec.encode(msg))[0] for msg in (gpi, status, att)]
    assert got[0].vz == -32768 and got[1].current_battery == 32767
    assert got[2].rollspeed == float("inf") and got[2].pitchspeed == float("-inf")
    assert codec.stats.saturated == 3 and codec.stats.unsendable == 0
    assert gpi.vz == -47500  # the original is untouched
