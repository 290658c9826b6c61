"""The session, sans-I/O: datagrams in, frames out, routing, drops, signing, the log hook."""

import pytest
from pymavlink.dialects.v10 import ardupilotmega as mavlink1
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.autopilot import Autopilot
from mavhexa.core.link.session import PeerSession
from mavhexa.core.link.signing import timestamp_from_unix
from tests.autopilot.conftest import tree

M = mavlink
KEY = bytes(range(1, 33))
T0 = timestamp_from_unix(1.8e9)
DT_S = 0.01  # one tick at the tests' 100 Hz


def sender(key: bytes | None = None, sysid: int = 255, v1: bool = False):
    """A pymavlink endpoint that packs our test frames (signed with ``key``; MAVLink 1)."""
    mav = (mavlink1 if v1 else mavlink).MAVLink(None, sysid, 190)
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing = key, True
        mav.signing.timestamp, mav.signing.link_id = T0, 0
    return mav


def frame(mav, msg) -> bytes:
    buf = bytes(msg.pack(mav))
    mav.seq = (mav.seq + 1) % 256
    return buf


def ping(mav) -> bytes:
    """A command the vehicle answers at once (COMMAND_ACK to the sender alone)."""
    return frame(mav, mav.command_long_encode(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                              M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))


def disarm(mav) -> bytes:
    """A command that changes the vehicle: with a key set, only signed."""
    return frame(mav, mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                              0, 0, 0, 0, 0, 0, 0))


def parse(frames: list[bytes]) -> list:
    rx = mavlink.MAVLink(None, 255, 190)
    return [m for f in frames for m in rx.parse_buffer(f) or []]


def types(frames: list[bytes]) -> list[str]:
    return [m.get_type() for m in parse(frames)]


@pytest.fixture
def ap() -> Autopilot:
    return Autopilot(tree())


@pytest.fixture
def session(ap) -> PeerSession:
    s = PeerSession(ap)
    s.connect("a")
    s.all_data_to_send()
    return s


def test_a_datagram_in_gives_the_reply_frames_out(session):
    msgs = session.receive_data("a", ping(sender()))
    assert [m.get_type() for m in msgs] == ["COMMAND_LONG"]
    got = parse(session.data_to_send("a"))
    assert {"COMMAND_ACK", "AUTOPILOT_VERSION"} <= {m.get_type() for m in got}
    assert all(m.get_srcSystem() == 1 and m.get_srcComponent() == 1 for m in got)
    assert [m.get_seq() for m in got] == list(range(len(got)))  # this peer's own sequence
    assert session.data_to_send("a") == []  # taken


def test_tick_steps_the_vehicle_and_encodes_its_telemetry(session, ap):
    for _ in range(100):
        session.tick(DT_S)
    assert ap.time_s == pytest.approx(1.0) and session.ticked_s == pytest.approx(1.0)
    assert {"HEARTBEAT", "ATTITUDE", "SYS_STATUS"} <= set(types(session.data_to_send("a")))


def test_a_message_to_none_goes_to_every_peer_and_one_to_a_peer_to_it_alone(session):
    session.connect("b")
    session.all_data_to_send()
    hb = M.MAVLink_heartbeat_message(M.MAV_TYPE_HEXAROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0, 3)
    text = M.MAVLink_statustext_message(M.MAV_SEVERITY_INFO, b"only b", 0, 0)
    session.send([(None, hb), ("b", text), ("gone", hb)])
    assert [(peer, t) for peer, f in session.all_data_to_send() for t in types([f])] == [
        ("a", "HEARTBEAT"), ("b", "HEARTBEAT"), ("b", "STATUSTEXT")]
    session.receive_data("b", ping(sender()))
    assert session.data_to_send("a") == [] and "COMMAND_ACK" in types(session.data_to_send("b"))


def test_a_disconnected_peer_gets_nothing_more(session):
    session.connect("b")
    session.tick(DT_S)
    session.disconnect("b")
    assert "b" not in session and {peer for peer, _ in session.all_data_to_send()} == {"a"}
    session.tick(DT_S)
    assert {peer for peer, _ in session.all_data_to_send()} <= {"a"}


def test_dropped_frames_are_told_to_the_autopilot_by_reason(session, ap):
    good = ping(sender())
    unknown = bytearray(frame(sender(), M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))
    unknown[7:10] = (60000).to_bytes(3, "little")  # an id this dialect does not know
    assert session.receive_data("a", good[:-3]) == []  # truncated
    assert [m.get_type() for m in session.receive_data("a", bytes(unknown) + good)] == ["COMMAND_LONG"]
    assert ap.rejects.totals["malformed"] == 1 and ap.rejects.totals["unknown"] == 1


def test_a_mavlink1_peer_is_answered_in_mavlink1(session):
    session.receive_data("a", ping(sender(v1=True)))
    frames = session.data_to_send("a")
    assert frames and all(f[0] == mavlink.PROTOCOL_MARKER_V1 for f in frames
                          if parse([f])[0].get_msgId() < 256)


def test_a_stranger_becomes_a_peer_on_a_valid_frame_answered_as_it_spoke(ap):
    session = PeerSession(ap)
    assert session.receive_stranger(b"\xfe\x00garbage") == [] and ap.rejects.totals["malformed"] >= 1
    msgs = session.receive_stranger(ping(sender(v1=True)))
    assert [m.get_type() for m in msgs] == ["COMMAND_LONG"] and "s" not in session
    session.admit("s", msgs, link_id=3)
    assert "s" in session and session.codecs["s"].link_id == 3
    replies = [f for peer, f in session.all_data_to_send() if peer == "s"]
    assert "COMMAND_ACK" in types(replies) and replies[-1][0] == mavlink.PROTOCOL_MARKER_V1


def test_with_a_key_unsigned_commands_and_unsigned_strangers_are_refused_and_counted(ap):
    ap.signing.set_key(KEY, T0)
    session = PeerSession(ap)
    session.connect("a")
    assert session.receive_data("a", disarm(sender())) == []
    assert ap.rejects.totals["unsigned"] == 1
    assert session.receive_stranger(frame(sender(), sender().heartbeat_encode(6, 8, 0, 0, 0))) == []
    assert ap.rejects.totals["stranger"] == 1  # read-only, but it may not introduce a peer
    assert len(session.receive_stranger(disarm(sender()), trusted=True)) == 1  # the operator's link
    assert [m._signed for m in session.receive_stranger(disarm(sender(KEY, sysid=254)))] == [True]
    assert len(session.receive_data("a", disarm(sender(KEY)))) == 1
    signed = session.data_to_send("a")
    assert signed and all(f[2] & M.MAVLINK_IFLAG_SIGNED for f in signed)  # our frames are signed


def test_the_log_hook_sees_each_message_once_and_never_a_key(session):
    seen = []
    session.log = lambda msg, incoming: seen.append((msg.get_type(), incoming))
    session.connect("b")
    hb = M.MAVLink_heartbeat_message(M.MAV_TYPE_HEXAROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0, 3)
    session.send([(None, hb), (None, hb)])
    assert seen == [("HEARTBEAT", False)] and len(session.all_data_to_send()) == 4  # 2 x 2 peers
    seen.clear()
    mav = sender()
    session.receive_data("a", frame(mav, mav.setup_signing_encode(1, 1, list(KEY), T0)) + ping(mav))
    assert [t for t, incoming in seen if incoming] == ["COMMAND_LONG"]  # the key is not logged
    assert seen.count(("COMMAND_ACK", False)) == 1
