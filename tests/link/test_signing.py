"""MAVLink 2 signing, pure: verdicts, stream timestamps, keys, outgoing signatures, logs."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.link import signing
from mavhexa.core.link.codec import PeerCodec
from mavhexa.core.link.signing import (
    NEW_STREAM_BEHIND_MAX,
    STREAMS_MAX,
    Signing,
    SigningKeyError,
    Verdict,
    apply_setup_signing,
    parse_key,
    read_only,
    timestamp_from_unix,
    unsigned_frame,
)
from mavhexa.shell.cli import load_signing_key

KEY = bytes(range(1, 33))
OTHER = bytes(range(101, 133))
T0 = timestamp_from_unix(1.8e9)  # 2027


def gcs(key: bytes | None = KEY, timestamp: int = T0, sysid: int = 255, link_id: int = 0):
    """A pymavlink sender, signing with ``key`` (None: unsigned)."""
    mav = mavlink.MAVLink(None, sysid, 190)
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing = key, True
        mav.signing.timestamp, mav.signing.link_id = timestamp, link_id
    return mav


def arm(mav) -> bytes:
    return bytes(mav.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                         1, 0, 0, 0, 0, 0, 0).pack(mav))


def check(s: Signing, frame: bytes, is_read_only: bool = False) -> Verdict:
    return s.check(frame, frame[5] if frame[0] == 0xFD else frame[3],
                   frame[6] if frame[0] == 0xFD else frame[4], is_read_only)


def test_a_good_signature_passes_and_moves_the_local_clock():
    s = Signing(KEY, timestamp=T0 - 10)
    assert check(s, arm(gcs())) is Verdict.SIGNED
    assert s.timestamp == T0
    assert s.stats.counts["signed"] == 1 and s.stats.refused == 0


def test_off_accepts_everything():
    s = Signing()
    assert not s.active
    assert check(s, arm(gcs(None))) is Verdict.OFF
    assert check(s, arm(gcs(OTHER))) is Verdict.OFF


@pytest.mark.parametrize("strict", [False, True])
def test_unsigned_frames_pass_only_when_read_only_and_allowed(strict):
    s = Signing(KEY, unsigned_read_only=not strict)
    frame = arm(gcs(None))
    assert check(s, frame) is Verdict.UNSIGNED
    assert check(s, frame, is_read_only=True) is (Verdict.UNSIGNED if strict else Verdict.READ_ONLY)
    v1 = bytes(gcs(None).heartbeat_encode(6, 8, 0, 0, 0).pack(gcs(None), force_mavlink1=True))
    assert check(s, v1) is Verdict.UNSIGNED  # MAVLink 1 cannot be signed


def test_wrong_key_and_tampered_frames_are_bad_signatures():
    s = Signing(KEY)
    assert check(s, arm(gcs(OTHER))) is Verdict.BAD_SIGNATURE
    frame = bytearray(arm(gcs()))
    frame[-1] ^= 1
    assert check(s, bytes(frame)) is Verdict.BAD_SIGNATURE
    assert s.timestamp == 0 and not s.streams  # a bad frame never moves the clock or a stream


def test_replay_and_old_timestamps_on_a_stream_are_refused():
    s = Signing(KEY)
    mav = gcs()
    first, second = arm(mav), arm(mav)
    assert check(s, second) is Verdict.SIGNED
    assert check(s, second) is Verdict.REPLAY  # the same frame again
    assert check(s, first) is Verdict.REPLAY   # an older one
    assert check(s, arm(mav)) is Verdict.SIGNED


def test_streams_are_per_system_component_and_link():
    s = Signing(KEY)
    assert check(s, arm(gcs(timestamp=T0 + 100))) is Verdict.SIGNED
    # another link of the same GCS, and another GCS: their own streams, a little behind is fine
    assert check(s, arm(gcs(timestamp=T0, link_id=1))) is Verdict.SIGNED
    assert check(s, arm(gcs(timestamp=T0, sysid=200))) is Verdict.SIGNED
    assert set(s.streams) == {(255, 190, 0), (255, 190, 1), (200, 190, 0)}


def test_a_new_stream_more_than_a_minute_behind_is_stale():
    s = Signing(KEY, timestamp=T0)
    assert check(s, arm(gcs(timestamp=T0 - NEW_STREAM_BEHIND_MAX - 2))) is Verdict.STALE
    assert check(s, arm(gcs(timestamp=T0 - NEW_STREAM_BEHIND_MAX + 10))) is Verdict.SIGNED


def test_a_forged_future_timestamp_cannot_poison_a_stream():
    """pymavlink records a stream's timestamp before it checks the signature; we do not."""
    s = Signing(KEY)
    forged = bytearray(arm(gcs(timestamp=T0 + 10**9)))
    forged[-1] ^= 0xFF
    assert check(s, bytes(forged)) is Verdict.BAD_SIGNATURE
    assert check(s, arm(gcs(timestamp=T0))) is Verdict.SIGNED


def test_the_stream_table_is_bounded():
    s = Signing(KEY)
    for sysid in range(1, 256):
        for link in range(2):
            check(s, arm(gcs(timestamp=T0, sysid=sysid, link_id=link)))
    assert len(s.streams) == STREAMS_MAX


def test_a_new_key_starts_the_streams_afresh():
    s = Signing(KEY)
    check(s, arm(gcs()))
    s.set_key(OTHER, timestamp=T0 + 50)
    assert not s.streams and s.timestamp == T0 + 50
    assert check(s, arm(gcs())) is Verdict.BAD_SIGNATURE
    assert check(s, arm(gcs(OTHER, timestamp=T0 + 60))) is Verdict.SIGNED
    with pytest.raises(SigningKeyError):
        s.set_key(b"short")


def test_outgoing_frames_are_signed_and_verify_in_pymavlink():
    s = Signing(KEY, timestamp=T0)
    codec = PeerCodec(1, signing=s, link_id=3)
    msg = mavlink.MAVLink_heartbeat_message(13, 3, 0, 5, 3, 3)
    frames = [codec.encode(msg) for _ in range(3)]
    rx = mavlink.MAVLink(None, 255, 190)
    rx.signing.secret_key = KEY
    rx.signing.timestamp = T0
    got = [rx.decode(bytearray(f)) for f in frames]
    assert all(m.get_signed() and m.get_link_id() == 3 for m in got)
    assert s.timestamp == T0 + 3  # one step per frame sent
    codec.mavlink1 = True
    assert not signing.is_signed(codec.encode(msg))


def test_codec_counts_refusals_by_reason_and_marks_signed_messages():
    s = Signing(KEY)
    codec = PeerCodec(1, signing=s)
    mav = gcs()
    good = arm(mav)
    assert [m.get_signed() for m in codec.decode(good)] == [True]
    assert codec.decode(good) == [] and codec.dropped == {"replay": 1}
    assert codec.decode(arm(gcs(None))) == [] and codec.dropped == {"unsigned": 1}
    assert codec.decode(arm(gcs(OTHER)) + arm(gcs(OTHER))) == []
    assert codec.dropped == {"bad_signature": 2}
    hb = bytes(gcs(None).heartbeat_encode(6, 8, 0, 0, 0).pack(gcs(None)))
    assert len(codec.decode(hb)) == 1  # read-only: passes unsigned
    st = codec.stats
    assert (st.replay, st.unsigned, st.bad_signature, st.rejected) == (1, 1, 2, 4)


def test_read_only_policy():
    mav = gcs(None)
    assert read_only(mav.heartbeat_encode(6, 8, 0, 0, 0))
    assert read_only(mav.param_request_read_encode(1, 1, b"SIM_MASS", -1))
    assert read_only(mav.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0))
    for msg in (mav.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0),
                mav.param_set_encode(1, 1, b"SIM_MASS", 4.0, 9),
                mav.set_mode_encode(1, 1, 4), mav.manual_control_encode(1, 0, 0, 500, 0, 0),
                mav.mission_count_encode(1, 1, 3, 0), mav.setup_signing_encode(1, 1, list(KEY), 0),
                mav.request_data_stream_encode(1, 1, 0, 50, 1)):
        assert not read_only(msg), msg.get_type()


def test_key_files_raw_or_hex(tmp_path):
    raw, hexa, bad, zero = (tmp_path / n for n in ("raw", "hex", "bad", "zero"))
    raw.write_bytes(KEY)
    hexa.write_text(KEY.hex().upper() + "\n")
    bad.write_text("not a key\n")
    zero.write_bytes(bytes(32))
    assert load_signing_key(raw) == KEY and load_signing_key(hexa) == KEY
    for path, words in ((bad, "64 hex digits"), (zero, "all-zero"), (tmp_path / "missing", "No such file")):
        with pytest.raises(SigningKeyError, match=words) as err:
            load_signing_key(path)
        assert str(path) in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(SigningKeyError):
        parse_key(KEY.hex()[:-2].encode())


def test_setup_signing_sets_clears_and_refuses():
    s = Signing()
    mav = gcs(None)
    msg = mav.setup_signing_encode(1, 1, list(KEY), T0)
    assert apply_setup_signing(s, msg, 1, armed=True, trusted=True) == (False, "SETUP_SIGNING refused: armed")
    assert apply_setup_signing(s, mav.setup_signing_encode(0, 0, list(KEY), T0), 1, False, True)[0] is False
    assert apply_setup_signing(s, msg, 1, armed=False, trusted=True) == (True, "Signing key set")
    assert s.key == KEY and s.timestamp == T0
    off = mav.setup_signing_encode(1, 1, [0] * 32, 0)
    assert apply_setup_signing(s, off, 1, False, trusted=True) == (True, "Signing off")
    assert not s.active


def test_a_keyless_vehicle_takes_a_key_only_from_a_trusted_link():
    s = Signing()
    msg = gcs(None).setup_signing_encode(1, 1, list(KEY), T0)
    done, text = apply_setup_signing(s, msg, 1, armed=False, trusted=False)
    assert not done and "trusted link" in text and "--link URL,trusted" in text and not s.active


def test_the_key_holder_may_rotate_or_clear_the_key_from_any_link():
    s = Signing(KEY, timestamp=T0)
    codec = PeerCodec(1, signing=s)
    [rotate] = codec.decode(bytes(gcs().setup_signing_encode(1, 1, list(OTHER), T0).pack(gcs())))
    assert rotate.get_signed() and apply_setup_signing(s, rotate, 1, False, trusted=False)[0]
    assert s.key == OTHER
    unsigned = gcs(None).setup_signing_encode(1, 1, [0] * 32, 0)  # a stranger's, unsigned
    assert not apply_setup_signing(s, unsigned, 1, False, trusted=False)[0] and s.key == OTHER


@pytest.mark.parametrize("stamp", [signing.SETUP_TIMESTAMP_MAX + 1, 2**48 - 1, 2**48, 2**64 - 1])
def test_a_timestamp_beyond_48_bits_is_refused_and_ours_saturates(stamp):
    s = Signing()
    msg = gcs(None).setup_signing_encode(1, 1, list(KEY), stamp)
    assert apply_setup_signing(s, msg, 1, False, trusted=True) == (
        False, "SETUP_SIGNING refused: initial_timestamp beyond 48 bits, or within a year of it")
    if stamp > signing.TIMESTAMP_MAX:
        with pytest.raises(SigningKeyError):
            s.set_key(KEY, stamp)
    s.set_key(KEY, signing.TIMESTAMP_MAX - 1)  # the shell's clock could get there: sending never fails
    codec = PeerCodec(1, signing=s)
    msg = mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 0, 3)
    frames = [codec.encode(msg) for _ in range(3)]
    assert all(signing.is_signed(f) for f in frames) and s.timestamp == signing.TIMESTAMP_MAX


def test_a_trusted_codec_passes_unsigned_frames_and_still_checks_signed_ones():
    s = Signing(KEY, timestamp=T0)
    codec = PeerCodec(1, signing=s, trusted=True)
    assert len(codec.decode(arm(gcs(None)))) == 1 and s.stats.counts["trusted"] == 1
    assert codec.decode(arm(gcs(OTHER))) == [] and codec.stats.bad_signature == 1


def test_a_message_that_cannot_be_packed_is_not_sent_and_reported():
    faults = []
    codec = PeerCodec(1, on_fault=lambda where, exc: faults.append((where, type(exc).__name__)))
    bad = mavlink.MAVLink_heartbeat_message(2, 3, "x", 0, 0, 3)  # a value no saturation fixes
    assert codec.encode(bad) is None and codec.stats.unsendable == 1
    assert faults == [("sending HEARTBEAT", "error")]
    assert codec.encode(mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 0, 3)) is not None


def test_signatures_are_stripped_for_logs():
    frame = arm(gcs())
    msg = mavlink.MAVLink(None, 1, 1).decode(bytearray(frame))
    plain = unsigned_frame(msg)
    assert not signing.is_signed(plain) and len(plain) == len(frame) - signing.SIGNATURE_BLOCK_LEN
    again = mavlink.MAVLink(None, 1, 1).decode(bytearray(plain))  # a valid frame: CRC recomputed
    assert again.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and not again.get_signed()
    assert unsigned_frame(again) == plain
