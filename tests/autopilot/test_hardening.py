"""What a hostile or broken peer cannot do: stop the vehicle, flood the operator with texts,
keep the GCS failsafe quiet, take the sticks or put a key on the vehicle."""

import dataclasses

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot import autopilot as autopilot_module
from mavhexa.core.autopilot import ratelimit
from mavhexa.core.autopilot.autopilot import Autopilot
from mavhexa.core.autopilot.modes import Mode
from mavhexa.core.autopilot.telemetry import RATE_MAX_HZ
from mavhexa.core.link.signing import SETUP_TIMESTAMP_MAX, timestamp_from_unix
from tests.autopilot.conftest import Gcs, tree

M = mavlink
KEY = bytes(range(1, 33))
T0 = timestamp_from_unix(1.8e9)


def signing_gcs(ap: Autopilot, key: bytes | None, sysid: int = 255, peer="gcs",
                trusted: bool = False) -> Gcs:
    """A Gcs whose frames are signed with ``key`` (None: unsigned); ``trusted``: on a trusted
    link."""
    g = Gcs(ap, peer=peer, sysid=sysid, trusted=trusted)
    if key is not None:
        g.tx.signing.secret_key, g.tx.signing.sign_outgoing = key, True
        g.tx.signing.timestamp, g.tx.signing.link_id = T0, 0
    return g


def heartbeat(g: Gcs, mav_type: int = M.MAV_TYPE_GCS) -> None:
    g.send(g.tx.heartbeat_encode(mav_type, M.MAV_AUTOPILOT_INVALID, 0, 0, 0))


def sys_status(g: Gcs):
    g.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_SYS_STATUS)
    return g.last("SYS_STATUS")


# --------------------------------------------------------------------------- one guard


def test_a_handler_that_raises_is_counted_reported_once_and_the_vehicle_flies_on(gcs, monkeypatch):
    def broken(ap, msg, peer):
        raise RuntimeError("boom")
    monkeypatch.setitem(autopilot_module._HANDLERS, "TIMESYNC", broken)
    gcs.guided_takeoff(5.0)
    for _ in range(200):
        gcs.send(gcs.tx.timesync_encode(0, 1))
    gcs.run(1.0)
    ap = gcs.ap
    assert ap.faults == {"handling TIMESYNC: RuntimeError": 200}
    texts = [t for t in gcs.texts() if t.startswith("Internal error")]
    assert texts == ["Internal error handling TIMESYNC: RuntimeError"]
    assert len(ap.fault_traces) == 1 and "boom" in ap.fault_traces[0]
    assert sys_status(gcs).errors_count4 == 200
    assert abs(-ap.position_ned_m()[2] - 5.0) < 0.2 and ap.modes.mode == Mode.GUIDED


def test_a_telemetry_encoder_that_raises_costs_only_its_own_message(gcs):
    stream = gcs.ap.telemetry.streams[M.MAVLINK_MSG_ID_VFR_HUD]

    def broken(view):
        raise OverflowError("no")
    gcs.ap.telemetry.streams[stream.msg_id] = dataclasses.replace(stream, encode=broken)
    got = gcs.run(2.0)
    names = {m.get_type() for m in got}
    assert "VFR_HUD" not in names and {"ATTITUDE", "HEARTBEAT", "SYS_STATUS"} <= names
    assert gcs.ap.faults["encoding message 74: OverflowError"] >= 8


# --------------------------------------------------------------------------- rate limits


def test_two_thousand_unsupported_requests_give_a_handful_of_warnings(gcs):
    for _ in range(2000):
        ack = gcs.command(M.MAV_CMD_REQUEST_MESSAGE, 9999)
        assert ack.result != M.MAV_RESULT_ACCEPTED  # every request is still answered
    gcs.run(1.0)
    warnings = [t for t in gcs.texts() if "9999" in t]
    assert 1 <= len(warnings) <= 1, warnings  # one cause: once per PER_CAUSE_S
    assert gcs.ap.limiter.suppressed >= 1999


def test_varying_the_cause_does_not_beat_the_overall_limit(gcs):
    for i in range(500):  # 500 distinct parameter names: 500 causes
        gcs.send(gcs.tx.param_set_encode(1, 1, f"NOPE_{chr(65 + i % 26)}{chr(65 + i // 26)}".encode(),
                                         1.0, M.MAV_PARAM_TYPE_REAL32))
    gcs.run(5.0)
    for i in range(100):
        gcs.send(gcs.tx.param_set_encode(1, 1, f"LATE_{chr(65 + i % 26)}{chr(65 + i // 26)}".encode(),
                                         1.0, M.MAV_PARAM_TYPE_REAL32))
    texts = [t for t in gcs.texts() if "unknown parameter" in t]
    # a burst, then what 5 s of refill allow
    assert len(texts) <= ratelimit.BURST + 5 * ratelimit.RATE_HZ + 1, len(texts)
    assert len(texts) >= ratelimit.BURST


def test_the_limiter_forgets_time_after_a_reset():
    lim = ratelimit.TextLimiter()
    assert lim.allow("a", 100.0) and not lim.allow("a", 101.0)
    assert lim.allow("a", 0.5)  # time went back to 0: not silenced for 100 s


def test_the_vehicles_own_events_are_never_limited(gcs):
    for _ in range(30):
        gcs.ap.notify(M.MAV_SEVERITY_INFO, "Same event")
    gcs.run(0.1)
    assert gcs.texts().count("Same event") == 30


# --------------------------------------------------------------------------- the GCS failsafe


@pytest.fixture
def fs_gcs():
    ap = Autopilot(tree())
    g = Gcs(ap)
    g.set_params(FS_GCS_ENABLE=1, FS_GCS_TIMEOUT=3)
    heartbeat(g)
    g.guided_takeoff(5.0)
    return ap, g


def test_a_scripts_heartbeat_does_not_keep_a_dead_gcs_alive(fs_gcs):
    ap, qgc = fs_gcs
    script = Gcs(ap, peer="mavsdk", sysid=245)  # MAVSDK's default system id
    for _ in range(6):
        heartbeat(script)
        qgc.run(1.0)
    assert ap.modes.mode == Mode.RTL and "Failsafe: GCS heartbeat lost" in qgc.texts()


def test_sysid_mygcs_picks_whose_heartbeat_counts_whatever_its_type():
    ap = Autopilot(tree())
    script = Gcs(ap, peer="mavsdk", sysid=245)
    script.set_params(FS_GCS_ENABLE=1, FS_GCS_TIMEOUT=3, SYSID_MYGCS=245)
    heartbeat(script, M.MAV_TYPE_ONBOARD_CONTROLLER)
    script.guided_takeoff(5.0)
    for _ in range(6):
        heartbeat(script, M.MAV_TYPE_ONBOARD_CONTROLLER)
        script.run(1.0)
    assert ap.modes.mode == Mode.GUIDED


def test_with_a_key_only_signed_heartbeats_count():
    ap = Autopilot(tree())
    ap.signing.set_key(KEY, T0)
    g = signing_gcs(ap, KEY)
    g.set_params(FS_GCS_ENABLE=1, FS_GCS_TIMEOUT=3)
    heartbeat(g)
    g.guided_takeoff(5.0)
    spoofer = signing_gcs(ap, None, peer="spoofer")  # unsigned, with the GCS's system id
    for _ in range(6):
        heartbeat(spoofer)  # passes as read-only, but does not count
        g.run(1.0)
    assert ap.modes.mode == Mode.RTL


def test_sticks_only_from_sysid_mygcs(gcs):
    gcs.set_params(SYSID_MYGCS=200)
    before = gcs.ap.modes._sticks
    gcs.send(gcs.tx.manual_control_encode(1, 1000, 0, 500, 0, 0))
    assert any("MANUAL_CONTROL ignored: system 255 is not SYSID_MYGCS" in t for t in gcs.texts())
    assert gcs.ap.gcs_last_s is None and gcs.ap.modes._sticks == before
    gcs.set_params(SYSID_MYGCS=255)
    gcs.send(gcs.tx.manual_control_encode(1, 1000, 0, 500, 0, 0))
    assert gcs.ap.gcs_last_s is not None and gcs.ap.modes._sticks != before  # counts as contact


# --------------------------------------------------------------------------- signing set-up


def setup_signing(g: Gcs, key: bytes, stamp: int = T0) -> None:
    g.send(g.tx.setup_signing_encode(1, 1, list(key), stamp))


def test_a_stranger_cannot_put_a_key_on_a_keyless_vehicle(gcs):
    setup_signing(gcs, KEY)
    assert not gcs.ap.signing.active
    assert any("not from a trusted link" in t for t in gcs.texts())
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 4).result == M.MAV_RESULT_ACCEPTED  # still obeyed


def test_the_operator_sets_a_key_over_the_trusted_link_and_can_always_recover():
    ap = Autopilot(tree())
    owner = signing_gcs(ap, None, peer="usb", trusted=True)
    setup_signing(owner, KEY)
    assert ap.signing.key == KEY
    # unsigned, on the trusted link: still obeyed, and may clear the key
    assert owner.command(M.MAV_CMD_DO_SET_MODE, 1, 4).result == M.MAV_RESULT_ACCEPTED
    setup_signing(owner, bytes(32), 0)
    assert not ap.signing.active


def test_a_timestamp_beyond_48_bits_is_refused_and_sending_goes_on():
    ap = Autopilot(tree())
    owner = signing_gcs(ap, None, peer="usb", trusted=True)
    setup_signing(owner, KEY, 2**64 - 1)
    assert not ap.signing.active and any("beyond 48 bits" in t for t in owner.texts())
    setup_signing(owner, KEY, 2**48 - 1)  # no room left: our frames would repeat it
    assert not ap.signing.active
    setup_signing(owner, KEY, SETUP_TIMESTAMP_MAX)  # the largest allowed: a year of room
    assert ap.signing.active
    got = owner.run(1.0)
    assert any(m.get_type() == "HEARTBEAT" for m in got) and not ap.faults


# --------------------------------------------------------------------------- telemetry, files


def test_a_peer_cannot_ask_for_more_than_the_rate_cap(gcs):
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 1).result == 0
    gcs.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE)
    assert gcs.last("MESSAGE_INTERVAL").interval_us == round(1e6 / RATE_MAX_HZ)
    n = sum(m.get_type() == "ATTITUDE" for m in gcs.run(2.0))
    assert n <= 2 * RATE_MAX_HZ + 1
    gcs.send(gcs.tx.request_data_stream_encode(1, 1, M.MAV_DATA_STREAM_ALL, 65535, 1))
    n = sum(m.get_type() == "GLOBAL_POSITION_INT" for m in gcs.run(1.0))
    assert n <= RATE_MAX_HZ + 1


def test_a_file_that_cannot_be_written_blocks_arming_until_it_can(gcs):
    ap = gcs.ap
    ap.storage_fault("log", "log /x.tlog: No space left on device")
    ap.storage_fault("log", "log /x.tlog: No space left on device")  # told once
    assert "Log not writable" in ap.prearm()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result != M.MAV_RESULT_ACCEPTED
    gcs.run(0.1)
    assert gcs.texts().count("Log write failed: log /x.tlog: No space left on device") == 1
    ap.storage_fault("log", None)
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    gcs.run(0.1)
    assert "Log written again" in gcs.texts()


def test_an_unhandled_message_is_named_once_never_silence(gcs):
    for _ in range(5):
        gcs.send(gcs.tx.landing_target_encode(0, 0, 0, 0.1, 0.1, 5.0, 0.1, 0.1))
        gcs.send(gcs.tx.system_time_encode(0, 0))  # asks for nothing: no text
    gcs.run(0.1)
    assert gcs.texts().count("LANDING_TARGET is not supported by this vehicle") == 1
    assert not any("SYSTEM_TIME" in t for t in gcs.texts())


def test_an_unknown_mission_type_says_why(gcs):
    [ack] = [m for m in gcs.send(gcs.tx.mission_count_encode(1, 1, 3, 7))
             if m.get_type() == "MISSION_ACK"]
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_UNSUPPORTED, 7)
    assert "Mission type 7 is not supported" in gcs.texts()
