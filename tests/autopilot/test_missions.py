"""The mission protocol (upload, download, clear, errors, retries on simulation time) and AUTO,
socket-free: the Gcs helper frame by frame, and LockstepSim driven as pymavlink code would."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ground_tools.mission import fly, upload
from ground_tools.missionfile import Mission, item_int
from mavhexa.core.autopilot.autopilot import Autopilot
from mavhexa.core.autopilot.missions import ITEM_TIMEOUT_S, MAX_ITEMS, RETRIES, WP_RADIUS_M
from mavhexa.core.autopilot.modes import ModeMachine, RtlStage
from mavhexa.core.frames import geodetic_from_ned, wrap_pi
from mavhexa.testing import LockstepSim
from tests.autopilot.conftest import Gcs, tree

M = mavlink
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
NAN = math.nan


def item(ap, seq, command, params=(0, 0, 0, 0), north_east=None, alt=0.0, frame=REL, mission_type=0):
    """A MISSION_ITEM_INT to the vehicle; ``north_east`` (m from the origin) becomes lat/lon."""
    lat = lon = 0
    if north_east is not None:
        la, lo, _ = geodetic_from_ned((north_east[0], north_east[1], 0.0), ap.origin)
        lat, lon = int(round(la * 1e7)), int(round(lo * 1e7))
    return M.MAVLink_mission_item_int_message(ap.sysid, 1, seq, frame, command, 0, 1, *params, lat,
                                              lon, alt, mission_type)


def home(ap):
    return item(ap, 0, M.MAV_CMD_NAV_WAYPOINT, frame=M.MAV_FRAME_GLOBAL)


def standard_mission(ap):
    """Takeoff 10 m; waypoint (20, 0) hold 3 s (its yaw 90 is ignored, as ArduCopter does);
    waypoint (20, 15) at 12 m; loiter 4 s at (0, 15); land."""
    return [home(ap), item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=10.0),
            item(ap, 2, M.MAV_CMD_NAV_WAYPOINT, (3, 0, 0, 90), (20, 0), 10.0),
            item(ap, 3, M.MAV_CMD_NAV_WAYPOINT, (0, 1, 0, NAN), (20, 15), 12.0),
            item(ap, 4, M.MAV_CMD_NAV_LOITER_TIME, (4, 0, 0, 0), (0, 15), 12.0),
            item(ap, 5, M.MAV_CMD_NAV_LAND)]


def send_upload(gcs, items, count=None, mission_type=0):
    """Upload by the protocol, answering every request; (final MISSION_ACK, requests seen)."""
    replies = gcs.send(gcs.tx.mission_count_encode(1, 1, len(items) if count is None else count, mission_type))
    requests = []
    while True:
        msgs = [m for m in replies if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")]
        assert len(msgs) == 1, replies
        if msgs[0].get_type() == "MISSION_ACK":
            return msgs[0], requests
        requests.append((msgs[0].get_type(), msgs[0].seq))
        replies = gcs.send(items[msgs[0].seq])


def download(gcs, legacy=False, mission_type=0):
    count = types(gcs.send(gcs.tx.mission_request_list_encode(1, 1, mission_type)), "MISSION_COUNT")
    assert len(count) == 1
    out = []
    for seq in range(count[0].count):
        enc = gcs.tx.mission_request_encode if legacy else gcs.tx.mission_request_int_encode
        got = [m for m in gcs.send(enc(1, 1, seq, mission_type))
               if m.get_type() not in ("STATUSTEXT", "MISSION_CURRENT")]
        assert len(got) == 1 and got[0].get_type() == ("MISSION_ITEM" if legacy else "MISSION_ITEM_INT")
        assert got[0].mission_type == mission_type
        out.append(got[0])
    gcs.send(gcs.tx.mission_ack_encode(1, 1, M.MAV_MISSION_ACCEPTED, mission_type))
    return out


def fields(m):
    return (m.seq, m.frame, m.command, m.autocontinue, m.x, m.y, m.z,
            *("nan" if math.isnan(p) else p for p in (m.param1, m.param2, m.param3, m.param4)))


def types(msgs, kind):
    return [m for m in msgs if m.get_type() == kind]


# --------------------------------------------------------------------------- upload, download, clear


def test_upload_download_round_trip(ap, gcs):
    items = standard_mission(ap)
    items.append(item(ap, 6, M.MAV_CMD_NAV_WAYPOINT, (0, 0, 0, 45), (5, 5), ap.origin[2] + 7.5,
                      frame=M.MAV_FRAME_GLOBAL_INT))
    ack, requests = send_upload(gcs, items)
    assert ack.type == M.MAV_MISSION_ACCEPTED and ack.mission_type == 0
    assert requests == [("MISSION_REQUEST", s) for s in range(len(items))]
    assert "Mission received: 6 items" in gcs.texts()
    got = download(gcs)
    assert [fields(m) for m in got[1:]] == [fields(m) for m in items[1:]]
    h = got[0]  # item 0 is home, as ArduPilot: the vehicle's, in MAV_FRAME_GLOBAL (AMSL)
    assert (h.command, h.frame, h.x, h.y) == (M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL,
                                              round(ap.home[0] * 1e7), round(ap.home[1] * 1e7))
    assert h.z == pytest.approx(ap.home[2])
    assert not any(m.current for m in got)  # not started: no current item


def test_legacy_mission_item_is_taken_and_floats_back(ap, gcs):
    """A peer answering MISSION_REQUEST with MISSION_ITEM (degrees as floats), as DroneKit does."""
    ints = standard_mission(ap)
    legacy = [M.MAVLink_mission_item_message(1, 1, m.seq, m.frame, m.command, 0, 1, m.param1, m.param2,
                                             m.param3, m.param4, m.x * 1e-7, m.y * 1e-7, m.z)
              for m in ints]
    ack, requests = send_upload(gcs, legacy)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    assert requests == [("MISSION_REQUEST", s) for s in range(len(ints))]
    stored = download(gcs)  # as MISSION_ITEM_INT: float32 degrees, so within ~2 m
    for s, i in zip(stored[1:], ints[1:]):
        assert abs(s.x - i.x) < 200 and abs(s.y - i.y) < 200 and s.command == i.command
    back = download(gcs, legacy=True)
    assert back[2].x == pytest.approx(ints[2].x * 1e-7, abs=2e-5)
    assert back[2].param4 == 90.0 and back[0].z == pytest.approx(ap.home[2])


def test_a_mavlink1_peer_uploads_and_downloads_in_mavlink1(ap):
    """MAVLink 1 has no mission_type: its messages are the flight plan, answered in MAVLink 1."""
    from pymavlink.dialects.v10 import ardupilotmega as mavlink1

    from mavhexa.core.link.codec import PeerCodec
    codec, tx = PeerCodec(ap.sysid), mavlink1.MAVLink(None, 255, 190)
    rx = mavlink1.MAVLink(None, 255, 190)

    def send(msg):
        frames = [codec.encode(r) for m in codec.decode(bytes(msg.pack(tx))) for _, r in ap.handle(m, "v1")]
        assert all(f[0] == 0xFE for f in frames)  # MAVLink 1 frames back
        return [x for f in frames for x in rx.parse_buffer(f) or [] if x.get_type().startswith("MISSION")]
    assert [(m.get_type(), m.seq) for m in send(tx.mission_count_encode(1, 1, 2))] == [("MISSION_REQUEST", 0)]
    send(tx.mission_item_int_encode(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0))
    ack = send(tx.mission_item_int_encode(1, 1, 1, REL, 22, 0, 1, 0, 0, 0, 0, 0, 0, 10))
    assert (ack[0].get_type(), ack[0].type) == ("MISSION_ACK", M.MAV_MISSION_ACCEPTED)
    assert send(tx.mission_request_list_encode(1, 1))[0].count == 2
    back = send(tx.mission_request_encode(1, 1, 1))[0]
    assert (back.get_type(), back.command, back.z) == ("MISSION_ITEM", 22, 10.0)


def test_clear_all_and_empty_uploads_leave_only_home(ap, gcs):
    for clear in ("clear", "count 0", "home only"):
        assert send_upload(gcs, standard_mission(ap))[0].type == M.MAV_MISSION_ACCEPTED
        assert len(download(gcs)) == 6
        if clear == "clear":
            replies = gcs.send(gcs.tx.mission_clear_all_encode(1, 1, 0))
            assert [m.type for m in types(replies, "MISSION_ACK")] == [M.MAV_MISSION_ACCEPTED]
            assert types(replies, "MISSION_CURRENT")[0].mission_state == M.MISSION_STATE_NO_MISSION
        elif clear == "count 0":
            assert send_upload(gcs, [], count=0)[0].type == M.MAV_MISSION_ACCEPTED
        else:
            assert send_upload(gcs, [home(ap)])[0].type == M.MAV_MISSION_ACCEPTED
        assert len(download(gcs)) == 1
        assert ap.missions.runner.status().total == 65535  # MAVLink: no mission


def test_fence_and_rally_start_empty_and_have_their_own_lists(ap, gcs):
    for kind in (M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY):
        count = gcs.send(gcs.tx.mission_request_list_encode(1, 1, kind))
        assert [(m.get_type(), m.count, m.mission_type) for m in count] == [("MISSION_COUNT", 0, kind)]
        acks = [gcs.send(gcs.tx.mission_count_encode(1, 1, 0, kind))[0],
                gcs.send(gcs.tx.mission_clear_all_encode(1, 1, kind))[0],
                gcs.send(gcs.tx.mission_request_int_encode(1, 1, 0, kind))[0]]
        assert [(a.type, a.mission_type) for a in acks] == [
            (M.MAV_MISSION_ACCEPTED, kind), (M.MAV_MISSION_ACCEPTED, kind),
            (M.MAV_MISSION_INVALID_SEQUENCE, kind)]
    assert len(download(gcs)) == 1  # the flight plan is untouched


# --------------------------------------------------------------------------- errors


FAR = (50_000.0, 0.0)
BAD_ITEMS = {
    "unsupported command": (dict(command=M.MAV_CMD_DO_JUMP, params=(1, 2, 0, 0)), M.MAV_MISSION_UNSUPPORTED),
    "local frame": (dict(frame=M.MAV_FRAME_LOCAL_NED), M.MAV_MISSION_UNSUPPORTED_FRAME),
    "terrain frame": (dict(frame=M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT), M.MAV_MISSION_UNSUPPORTED_FRAME),
    "unknown frame, no position": (dict(command=M.MAV_CMD_CONDITION_DELAY, params=(1, 0, 0, 0), frame=99),
                                   M.MAV_MISSION_UNSUPPORTED_FRAME),
    "hold NaN": (dict(params=(NAN, 0, 0, 0)), M.MAV_MISSION_INVALID_PARAM1),
    "hold negative": (dict(params=(-1, 0, 0, 0)), M.MAV_MISSION_INVALID_PARAM1),
    "radius NaN": (dict(params=(0, NAN, 0, 0)), M.MAV_MISSION_INVALID_PARAM2),
    "yaw infinite": (dict(params=(0, 0, 0, math.inf)), M.MAV_MISSION_INVALID_PARAM4),
    "latitude 91": (dict(lat=910_000_000), M.MAV_MISSION_INVALID_PARAM5_X),
    "longitude -181": (dict(lon=-1_810_000_000), M.MAV_MISSION_INVALID_PARAM6_Y),
    "altitude NaN": (dict(alt=NAN), M.MAV_MISSION_INVALID_PARAM7),
    "loiter time NaN": (dict(command=M.MAV_CMD_NAV_LOITER_TIME, params=(NAN, 0, 0, 0)), M.MAV_MISSION_INVALID_PARAM1),
    "speed type 7": (dict(command=M.MAV_CMD_DO_CHANGE_SPEED, params=(7, 3, 0, 0)), M.MAV_MISSION_INVALID_PARAM1),
    "speed NaN": (dict(command=M.MAV_CMD_DO_CHANGE_SPEED, params=(1, NAN, 0, 0)), M.MAV_MISSION_INVALID_PARAM2),
    "yaw angle 400": (dict(command=M.MAV_CMD_CONDITION_YAW, params=(400, 0, 1, 0)), M.MAV_MISSION_INVALID_PARAM1),
    "yaw direction 2": (dict(command=M.MAV_CMD_CONDITION_YAW, params=(90, 0, 2, 0)), M.MAV_MISSION_INVALID_PARAM3),
    "yaw relative NaN": (dict(command=M.MAV_CMD_CONDITION_YAW, params=(90, 0, 1, NAN)), M.MAV_MISSION_INVALID_PARAM4),
    "delay negative": (dict(command=M.MAV_CMD_CONDITION_DELAY, params=(-2, 0, 0, 0)), M.MAV_MISSION_INVALID_PARAM1),
}


@pytest.mark.parametrize("case", list(BAD_ITEMS))
def test_a_bad_item_gets_its_error_and_the_old_mission_stays(ap, gcs, case):
    before = standard_mission(ap)
    assert send_upload(gcs, before)[0].type == M.MAV_MISSION_ACCEPTED
    change, error = BAD_ITEMS[case]
    spec = dict(command=M.MAV_CMD_NAV_WAYPOINT, params=(0, 0, 0, 0), north_east=(10.0, 0.0), alt=10.0,
                frame=REL)
    spec.update(change)
    lat, lon = spec.pop("lat", None), spec.pop("lon", None)
    bad = item(ap, 2, **spec)
    if lat is not None:
        bad.x = lat
    if lon is not None:
        bad.y = lon
    ack, requests = send_upload(gcs, [home(ap), item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=5.0), bad,
                                      item(ap, 3, M.MAV_CMD_NAV_LAND)])
    assert ack.type == error, (case, M.enums["MAV_MISSION_RESULT"][ack.type].name)
    assert requests == [("MISSION_REQUEST", 0), ("MISSION_REQUEST", 1), ("MISSION_REQUEST", 2)]
    assert any(t.startswith("Mission item 2 refused:") for t in gcs.texts()), gcs.texts()
    assert [fields(m) for m in download(gcs)[1:]] == [fields(m) for m in before[1:]]
    assert not ap.missions.uploading


def test_legacy_item_with_nan_latitude_is_refused(ap, gcs):
    gcs.send(gcs.tx.mission_count_encode(1, 1, 2, 0))
    gcs.send(gcs.tx.mission_item_encode(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0))
    ack = gcs.send(gcs.tx.mission_item_encode(1, 1, 1, REL, 16, 0, 1, 0, 0, 0, 0, NAN, 149.0, 10.0))
    assert [m.type for m in types(ack, "MISSION_ACK")] == [M.MAV_MISSION_INVALID_PARAM5_X]
    assert "Mission item 1 refused: latitude out of range" in gcs.texts()


def test_out_of_sequence_items_are_dropped_and_the_expected_one_asked_for(ap, gcs):
    items = standard_mission(ap)
    assert [m.seq for m in gcs.send(gcs.tx.mission_count_encode(1, 1, len(items), 0))] == [0]
    ahead = gcs.send(items[2])  # too early: dropped, item 0 asked for again at once
    assert [(m.get_type(), m.seq) for m in ahead] == [("MISSION_REQUEST", 0)]
    assert [m.seq for m in gcs.send(items[0])] == [1]
    assert gcs.send(items[0]) == []  # a repeat (answer to a repeated request): dropped quietly
    for seq in range(1, len(items) - 1):
        assert [m.seq for m in gcs.send(items[seq])] == [seq + 1]
    assert gcs.send(items[-1])[0].type == M.MAV_MISSION_ACCEPTED
    # the final ACK was lost and the last item comes again: it is ACKed again; others are errors
    assert gcs.send(items[-1])[0].type == M.MAV_MISSION_ACCEPTED
    assert gcs.send(items[2])[0].type == M.MAV_MISSION_ERROR
    assert len(download(gcs)) == len(items)


def test_re_requests_on_simulation_time_then_cancelled(ap, gcs):
    """A peer that stops answering: the item is asked for again RETRIES times, to the uploader
    only, then the upload is cancelled and the old mission stays."""
    old = standard_mission(ap)
    send_upload(gcs, old)
    listener = Gcs(ap, peer="listener")
    gcs.send(gcs.tx.mission_count_encode(1, 1, 4, 0))
    gcs.send(home(ap))
    got = gcs.run(3.0, others=[listener])
    assert [m.seq for m in types(got, "MISSION_REQUEST")] == [1] * RETRIES
    assert [a.type for a in types(got, "MISSION_ACK")] == [M.MAV_MISSION_OPERATION_CANCELLED]
    assert not types(listener.inbox, "MISSION_REQUEST") and not types(listener.inbox, "MISSION_ACK")
    assert any("Mission upload cancelled: no item 1" in t for t in gcs.texts())
    assert not ap.missions.uploading and len(download(gcs)) == len(old)
    assert ap.missions.counters == {"uploads": 1, "refused": 0, "cancelled": 1, "re_requests": RETRIES}


def test_retry_timing_is_simulation_time(ap, gcs):
    gcs.send(gcs.tx.mission_count_encode(1, 1, 3, 0))
    dt = 1.0 / ap.tree.config.sim.rate_hz
    stamps = []
    for _ in range(int(3.0 / dt)):
        for m in gcs.deliver(ap.tick(dt)):
            if m.get_type() in ("MISSION_REQUEST", "MISSION_ACK"):
                stamps.append((m.get_type(), round(ap.time_s, 2)))
    expect = [("MISSION_REQUEST", round(ITEM_TIMEOUT_S * k, 2)) for k in range(1, RETRIES + 1)]
    assert stamps == expect + [("MISSION_ACK", round(ITEM_TIMEOUT_S * (RETRIES + 1), 2))]


def test_an_upload_in_progress_refuses_other_peers(ap, gcs):
    other = Gcs(ap, peer="qgc", sysid=254)
    items = standard_mission(ap)
    gcs.send(gcs.tx.mission_count_encode(1, 1, len(items), 0))
    gcs.send(items[0])
    assert [(m.get_type(), m.type) for m in other.send(other.tx.mission_count_encode(1, 1, 2, 0))] == [
        ("MISSION_ACK", M.MAV_MISSION_DENIED)]
    assert other.send(item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=5.0))[0].type == M.MAV_MISSION_DENIED
    assert other.send(other.tx.mission_clear_all_encode(1, 1, 0))[0].type == M.MAV_MISSION_DENIED
    assert len(download(other)) == 1  # downloads are served from the stored mission meanwhile
    restart = gcs.send(gcs.tx.mission_count_encode(1, 1, len(items), 0))  # the uploader may restart
    assert [(m.get_type(), m.seq) for m in restart] == [("MISSION_REQUEST", 0)]
    assert send_upload(gcs, items)[0].type == M.MAV_MISSION_ACCEPTED
    assert send_upload(other, items)[0].type == M.MAV_MISSION_ACCEPTED  # free again


def test_the_uploaders_ack_cancels_and_limits(ap, gcs):
    gcs.send(gcs.tx.mission_count_encode(1, 1, 3, 0))
    assert types(gcs.send(gcs.tx.mission_ack_encode(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, 0)),
                 "MISSION_REQUEST") == []
    assert not ap.missions.uploading and any("cancelled by the sender" in t for t in gcs.texts())
    assert gcs.send(gcs.tx.mission_count_encode(1, 1, MAX_ITEMS + 1, 0))[0].type == M.MAV_MISSION_NO_SPACE
    bad = gcs.send(gcs.tx.mission_request_int_encode(1, 1, 5, 0))
    assert [(m.get_type(), m.type) for m in bad] == [("MISSION_ACK", M.MAV_MISSION_INVALID_SEQUENCE)]
    assert gcs.send(home(ap))[0].type == M.MAV_MISSION_ERROR  # no upload in progress


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(command=st.sampled_from([16, 19, 20, 21, 22, 112, 115, 178, 177, 0, 65535]),
       frame=st.sampled_from([0, 2, 3, 5, 6, 1, 10, 11, 255]),
       params=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=5, max_size=5),
       x=st.integers(-2**31, 2**31 - 1), y=st.integers(-2**31, 2**31 - 1))
def test_any_item_gets_an_answer_and_never_breaks_the_state(ap, gcs, command, frame, params, x, y):
    gcs.send(gcs.tx.mission_count_encode(1, 1, 2, 0))
    gcs.send(home(ap))
    msg = M.MAVLink_mission_item_int_message(1, 1, 1, frame, command, 0, 1, *params[:4], x, y, params[4], 0)
    ack = [m for m in gcs.send(msg) if m.get_type() != "STATUSTEXT"]
    assert ack[0].get_type() == "MISSION_ACK" and ack[0].type in M.enums["MAV_MISSION_RESULT"]
    assert [m.get_type() for m in ack[1:]] == (["MISSION_CURRENT"] if ack[0].type == 0 else [])
    assert not ap.missions.uploading


ODD = st.one_of(st.floats(-1e3, 1e3), st.sampled_from([0.0, NAN, math.inf, -math.inf, 1e30, -1e30, 1e-30]))


PLAUSIBLE = st.one_of(st.floats(0.0, 30.0), st.sampled_from([0.0, 1.0, 2.0, -1.0]), ODD)


@settings(max_examples=40, deadline=None)
@given(command=st.sampled_from([16, 19, 20, 21, 112, 115, 178]),
       params=st.lists(PLAUSIBLE, min_size=4, max_size=4),
       north_east=st.tuples(st.floats(-300, 300), st.floats(-300, 300)), alt=PLAUSIBLE,
       frame=st.sampled_from([3, 6, 3, 6, 0, 2, 5]))
def test_whatever_is_accepted_flies_without_breaking_the_state(command, params, north_east, alt, frame):
    ap = Autopilot(tree())
    gcs = Gcs(ap)
    ack, _ = send_upload(gcs, [home(ap), item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=5.0),
                               item(ap, 2, command, params, north_east, alt, frame)])
    event(f"accepted {command}" if ack.type == M.MAV_MISSION_ACCEPTED else "refused")
    if ack.type != M.MAV_MISSION_ACCEPTED:
        return
    gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 4)
    gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert gcs.command(M.MAV_CMD_MISSION_START).result == M.MAV_RESULT_ACCEPTED
    gcs.run(12.0)
    kin = ap.signals().kin
    assert all(math.isfinite(v) for v in (*kin.pos_ned_m, *kin.vel_ned_m_s, *kin.euler_rad))
    assert ap.counters["nan_setpoints"] == 0 and math.dist(kin.pos_ned_m, (0, 0, 0)) < 120.0
    sp = ap.signals().setpoint
    assert sp is None or all(math.isfinite(v) for v in (*sp.pos_ned_m, sp.yaw_rad))


# --------------------------------------------------------------------------- current item, AUTO rules


def test_mission_set_current_and_mission_current(ap, gcs):
    send_upload(gcs, standard_mission(ap))
    got = gcs.send(gcs.tx.mission_set_current_encode(1, 1, 3))
    assert [(m.get_type(), m.seq, m.total, m.mission_state) for m in got] == [
        ("MISSION_CURRENT", 3, 5, M.MISSION_STATE_NOT_STARTED)]
    assert [m.current for m in download(gcs)] == [0, 0, 0, 1, 0, 0]
    assert types(gcs.send(gcs.tx.mission_set_current_encode(1, 1, 9)), "MISSION_CURRENT") == []
    assert "Set current item: the mission has no item 9" in gcs.texts()
    assert ap.missions.runner.seq == 3
    ack = gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 2)
    gcs.run(0.01)  # a command's MISSION_CURRENT goes to every peer with the next tick
    assert ack.result == M.MAV_RESULT_ACCEPTED and gcs.last("MISSION_CURRENT").seq == 2
    assert gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 7).result == M.MAV_RESULT_DENIED
    assert gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, NAN).result == M.MAV_RESULT_DENIED
    streamed = types(gcs.run(10.0), "MISSION_CURRENT")  # 1 Hz, simulation time
    assert abs(len(streamed) - 10) <= 1 and streamed[-1].seq == 2 and streamed[-1].mission_mode == 2


def test_auto_needs_a_mission_and_a_takeoff_on_the_ground(ap, gcs):
    ack = gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 3)
    assert ack.result == M.MAV_RESULT_FAILED and "AUTO refused: no mission" in gcs.texts()
    assert gcs.command(M.MAV_CMD_MISSION_START).result == M.MAV_RESULT_FAILED  # disarmed
    send_upload(gcs, [home(ap), item(ap, 1, M.MAV_CMD_NAV_WAYPOINT, north_east=(5, 0), alt=5.0)])
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 3).result == M.MAV_RESULT_FAILED
    assert gcs.command(M.MAV_CMD_MISSION_START).result == M.MAV_RESULT_FAILED
    assert any("must start with a takeoff" in t for t in gcs.texts())
    assert ap.modes.mode != 3 and not ap.modes.flying
    # disarmed, AUTO can be selected and armed in (as ArduCopter with AUTO_OPTIONS 1)
    gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    send_upload(gcs, standard_mission(ap))
    assert gcs.command(M.MAV_CMD_DO_SET_STANDARD_MODE, 6).result == 0 and ap.modes.mode == 3
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    assert gcs.command(M.MAV_CMD_MISSION_START, 9).result == M.MAV_RESULT_DENIED
    gcs.run(2.0)
    assert not ap.modes.flying  # armed in AUTO, waiting for MISSION_START
    assert gcs.command(M.MAV_CMD_MISSION_START).result == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_MISSION_START).result == M.MAV_RESULT_ACCEPTED  # a repeat: nothing
    gcs.run(2.0)
    assert ap.modes.flying and ap.missions.runner.seq == 1


# --------------------------------------------------------------------------- flying AUTO


def reached_log(gcs, seconds, until=None):
    """Run; [(time, seq, position, yaw)] at each MISSION_ITEM_REACHED, and every message."""
    dt = 1.0 / gcs.ap.tree.config.sim.rate_hz
    log, msgs = [], []
    for _ in range(int(seconds / dt)):
        got = gcs.deliver(gcs.ap.tick(dt))
        msgs += got
        for m in types(got, "MISSION_ITEM_REACHED"):
            log.append((gcs.ap.time_s, m.seq, gcs.ap.position_ned_m(), gcs.ap.yaw_rad()))
        if until is not None and until(gcs.ap):
            break
    return log, msgs


def start_mission(gcs, items):
    assert send_upload(gcs, items)[0].type == M.MAV_MISSION_ACCEPTED
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 4).result == 0
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    assert gcs.command(M.MAV_CMD_MISSION_START).result == 0
    assert gcs.ap.modes.mode == 3  # MISSION_START switched to AUTO


def test_a_mission_flown_in_auto(ap, gcs):
    start_mission(gcs, standard_mission(ap))
    log, msgs = reached_log(gcs, 120.0, until=lambda a: not a.modes.armed)
    assert [seq for _, seq, _, _ in log] == [1, 2, 3, 4, 5]
    (t1, _, p1, _), (t2, _, p2, y2), (t3, _, p3, _), (t4, _, p4, _), (t5, _, p5, _) = log
    assert -p1[2] >= 9.5
    # waypoint 2's param4 (90) is ignored, as ArduCopter does: WP_YAW_BEHAVIOR 2 faces the
    # leg's direction, north from the takeoff
    assert math.dist(p2, (20, 0, -10)) < 0.3 and abs(wrap_pi(y2)) < math.radians(3)
    assert math.dist(p3, (20, 15, -12)) <= 1.0  # its acceptance radius, no hold
    assert math.dist(p4, (0, 15, -12)) < 0.3
    assert abs(p5[2]) < 0.1 and math.dist(p5[:2], (0, 15)) < 0.5
    assert not ap.modes.armed and "Mission complete" in gcs.texts()
    assert t5 < 60.0
    current = types(msgs, "MISSION_CURRENT")
    seqs = [m.seq for m in current]  # 0 when AUTO was entered on the ground, before the start
    assert seqs == sorted(seqs) and {1, 2, 3, 4, 5} <= set(seqs) <= {0, 1, 2, 3, 4, 5}
    assert current[-1].mission_state == M.MISSION_STATE_COMPLETE
    landed = types(msgs, "EXTENDED_SYS_STATE")
    assert M.MAV_LANDED_STATE_LANDING in {m.landed_state for m in landed}


def test_hold_times_are_kept(ap, gcs):
    """Waypoint 2 holds 3 s and the loiter 4 s from arriving (within WP_RADIUS_M) to done."""
    start_mission(gcs, standard_mission(ap))
    dt = 1.0 / ap.tree.config.sim.rate_hz
    arrived, done = {}, {}
    targets = {2: ((20, 0, -10), WP_RADIUS_M), 4: ((0, 15, -12), WP_RADIUS_M)}
    for _ in range(int(60 / dt)):
        for m in types(gcs.deliver(ap.tick(dt)), "MISSION_ITEM_REACHED"):
            done[m.seq] = ap.time_s
        seq = ap.missions.runner.seq
        if seq in targets and seq not in arrived and math.dist(ap.position_ned_m(), targets[seq][0]) <= targets[seq][1]:
            arrived[seq] = ap.time_s
        if 4 in done:
            break
    assert done[2] - arrived[2] == pytest.approx(3.0, abs=0.05)
    assert done[4] - arrived[4] == pytest.approx(4.0, abs=0.05)


def test_rtl_item_returns_lands_and_disarms(ap, gcs):
    start_mission(gcs, [home(ap), item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=8.0),
                        item(ap, 2, M.MAV_CMD_NAV_WAYPOINT, north_east=(25, -10), alt=8.0),
                        item(ap, 3, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=M.MAV_FRAME_MISSION)])
    log, msgs = reached_log(gcs, 150.0, until=lambda a: not a.modes.armed)
    assert [seq for _, seq, _, _ in log] == [1, 2, 3]
    heights = [-m.z for m in types(msgs, "LOCAL_POSITION_NED")]
    assert max(heights) == pytest.approx(15.0, abs=0.3)  # climbed to RTL_ALT first
    assert math.dist(log[-1][2][:2], (0, 0)) < 1.0 and abs(log[-1][2][2]) < 0.1
    assert not ap.modes.armed and ap.modes.mode == 3


def test_speed_yaw_and_delay_items(ap, gcs):
    start_mission(gcs, [home(ap), item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=5.0),
                        item(ap, 2, M.MAV_CMD_DO_CHANGE_SPEED, (1, 2.5, -1, 0), frame=M.MAV_FRAME_MISSION),
                        item(ap, 3, M.MAV_CMD_NAV_WAYPOINT, north_east=(30, 0), alt=5.0),
                        item(ap, 4, M.MAV_CMD_CONDITION_YAW, (120, 0, -1, 1)),
                        item(ap, 5, M.MAV_CMD_CONDITION_DELAY, (3, 0, 0, 0)),
                        item(ap, 6, M.MAV_CMD_CONDITION_YAW, (45, 0, 1, 0))])
    log, msgs = reached_log(gcs, 80.0, until=lambda a: a.missions.runner.state == M.MISSION_STATE_COMPLETE)
    assert [seq for _, seq, _, _ in log] == [1, 2, 3, 4, 5, 6]
    assert log[1][0] == log[0][0]  # DO_CHANGE_SPEED is done at once
    assert ap.tree.config.guidance.speed_xy_max_m_s == 2.5
    assert any(m.param_id == "GDN_SPD_XY" and m.param_value == 2.5 for m in types(msgs, "PARAM_VALUE"))
    speeds = sorted(math.hypot(m.vx, m.vy) for m in types(msgs, "LOCAL_POSITION_NED"))
    cruise = [v for v in speeds if v > 1.0]
    assert cruise[len(cruise) // 2] == pytest.approx(2.5, abs=0.02) and cruise[-1] < 3.0
    assert abs(wrap_pi(log[3][3] + math.radians(120))) < math.radians(2)  # 120 deg CCW from north
    assert log[4][0] - log[3][0] == pytest.approx(3.0, abs=0.02)
    assert abs(wrap_pi(log[5][3] - math.radians(45))) < math.radians(2)
    for _, _, pos, _ in log[2:]:
        assert math.dist(pos, (30, 0, -5)) < WP_RADIUS_M  # turning and waiting happen where it is


def test_mission_end_holds_in_auto_and_leaving_auto_pauses(ap, gcs):
    start_mission(gcs, [home(ap), item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=6.0),
                        item(ap, 2, M.MAV_CMD_NAV_WAYPOINT, north_east=(10, 0), alt=6.0),
                        item(ap, 3, M.MAV_CMD_NAV_WAYPOINT, north_east=(10, 10), alt=6.0)])
    gcs.run(60.0, until=lambda a: a.missions.runner.seq == 3)
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 5).result == 0  # LOITER: paused at item 3
    gcs.run(0.01)
    status = gcs.last("MISSION_CURRENT")
    assert (status.seq, status.mission_state, status.mission_mode) == (3, M.MISSION_STATE_PAUSED, 2)
    gcs.run(3.0)
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 3).result == 0  # AUTO in the air resumes item 3
    gcs.run(60.0, until=lambda a: a.missions.runner.state == M.MISSION_STATE_COMPLETE)
    assert ap.missions.runner.state == M.MISSION_STATE_COMPLETE and "Mission complete" in gcs.texts()
    gcs.run(10.0)
    assert ap.modes.armed and ap.modes.mode == 3 and math.dist(ap.position_ned_m(), (10, 10, -6)) < 0.3


def test_set_current_in_flight_jumps_and_upload_in_flight_goes_on(ap, gcs):
    far = item(ap, 3, M.MAV_CMD_NAV_WAYPOINT, (0, 0, 0, 180), (0, -20), 7.0)
    start_mission(gcs, [home(ap), item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=7.0),
                        item(ap, 2, M.MAV_CMD_NAV_WAYPOINT, (30, 0, 0, 0), (15, 0), 7.0), far])
    gcs.run(60.0, until=lambda a: a.missions.runner.seq == 2)
    gcs.run(2.0)
    gcs.send(gcs.tx.mission_set_current_encode(1, 1, 3))  # skip the rest of item 2's hold
    log, _ = reached_log(gcs, 40.0, until=lambda a: a.missions.runner.state == M.MISSION_STATE_COMPLETE)
    assert [seq for _, seq, _, _ in log] == [3] and math.dist(log[0][2], (0, -20, -7)) < WP_RADIUS_M
    # a new mission while flying: it goes on at the same item number of the new one
    gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 2, 1)
    gcs.run(1.0)
    new = [home(ap), item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=7.0),
           item(ap, 2, M.MAV_CMD_NAV_WAYPOINT, north_east=(-5, -5), alt=9.0)]
    assert send_upload(gcs, new)[0].type == M.MAV_MISSION_ACCEPTED
    log, _ = reached_log(gcs, 40.0, until=lambda a: a.missions.runner.state == M.MISSION_STATE_COMPLETE)
    assert [seq for _, seq, _, _ in log] == [2] and math.dist(log[0][2], (-5, -5, -9)) < WP_RADIUS_M


def test_zero_position_means_here_and_land_elsewhere(ap, gcs):
    start_mission(gcs, [home(ap), item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=5.0),
                        item(ap, 2, M.MAV_CMD_NAV_WAYPOINT, north_east=(8, 0), alt=0.0),  # keeps 5 m
                        item(ap, 3, M.MAV_CMD_NAV_WAYPOINT, north_east=None, alt=9.0),   # climbs here
                        item(ap, 4, M.MAV_CMD_NAV_LAND, north_east=(8, 8))])
    log, _ = reached_log(gcs, 90.0, until=lambda a: not a.modes.armed)
    assert [seq for _, seq, _, _ in log] == [1, 2, 3, 4]
    assert math.dist(log[1][2], (8, 0, -5)) < WP_RADIUS_M and math.dist(log[2][2], (8, 0, -9)) < WP_RADIUS_M
    assert math.dist(log[3][2][:2], (8, 8)) < 0.5 and abs(log[3][2][2]) < 0.1


def test_reset_keeps_the_mission(ap, gcs):
    start_mission(gcs, standard_mission(ap))
    gcs.run(10.0)
    ap.reset()
    assert ap.missions.runner.status().seq == 0 and ap.missions.runner.state == M.MISSION_STATE_NOT_STARTED
    assert len(download(gcs)) == 6 and not ap.modes.armed


def test_pymavlink_code_uploads_and_flies_in_lockstep(capsys):
    """ground_tools.mission's own functions, on LockstepSim's pymavlink-like connection."""
    sim = LockstepSim()
    o = sim.autopilot.origin

    def ll(n, e):
        lat, lon, _ = geodetic_from_ned((n, e, 0.0), o)
        return lat, lon
    mission = Mission(o, (item_int(1, REL, M.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, NAN), 0, 0, 8),
                          item_int(2, REL, M.MAV_CMD_NAV_WAYPOINT, (1, 0, 0, 270), *ll(12, -6), 8),
                          item_int(3, REL, M.MAV_CMD_NAV_LAND, (0, 0, 0, NAN), 0, 0, 0)))
    assert upload(sim, mission) == 4
    fly(sim, 4, timeout_s=600)
    out = capsys.readouterr().out
    assert "reached item 3 of 3" in out
    pos = sim.vehicle.signals().kin.pos_ned_m
    assert math.dist(pos[:2], (12, -6)) < 0.5 and abs(pos[2]) < 0.1
    assert sim.time_s < 60


# --------------------------------------------------------------------------- as ArduPilot stores and flies


FLIGHT_TIME = {
    "below the ground": (dict(alt=-5.0), "altitude below the ground"),
    "50 km away": (dict(north_east=FAR), "beyond GUID_DIST_MAX"),
    "takeoff to 0.2 m": (dict(command=M.MAV_CMD_NAV_TAKEOFF, north_east=None, alt=0.2), "takeoff altitude"),
    "takeoff to 2 km": (dict(command=M.MAV_CMD_NAV_TAKEOFF, north_east=None, alt=2000.0), "takeoff altitude"),
}


@pytest.mark.parametrize("case", list(FLIGHT_TIME))
def test_what_depends_on_home_is_stored_and_judged_when_flown(ap, gcs, case):
    change, words = FLIGHT_TIME[case]
    spec = dict(command=M.MAV_CMD_NAV_WAYPOINT, params=(0, 0, 0, 0), north_east=(10.0, 0.0), alt=10.0)
    spec.update(change)
    items = [home(ap), item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=5.0), item(ap, 2, **spec),
             item(ap, 3, M.MAV_CMD_NAV_LAND)]
    start_mission(gcs, items)  # accepted, as ArduPilot stores it
    log, _ = reached_log(gcs, 30.0, until=lambda a: a.missions.runner.state == M.MISSION_STATE_COMPLETE)
    assert [seq for _, seq, _, _ in log] == [1]
    text = next(t for t in gcs.texts() if t.startswith("Mission item 2:"))
    assert words in text and text.endswith("; holding"), text
    assert ap.modes.flying and abs(-ap.position_ned_m()[2] - 5.0) < 0.5  # held where it was


def test_a_global_frame_takeoff_at_100_m_amsl_uploads_as_in_ardupilot(ap, gcs):
    """DroneKit's mpmission.txt: NAV_TAKEOFF in MAV_FRAME_GLOBAL, 100 m (home is at 584 m AMSL)."""
    takeoff = item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=100.0, frame=M.MAV_FRAME_GLOBAL_INT)
    ack, _ = send_upload(gcs, [home(ap), takeoff])
    assert ack.type == M.MAV_MISSION_ACCEPTED and len(download(gcs)) == 2


def guided_item(gcs, current, north_east=None, alt=0.0, frame=REL, legacy=False):
    ap = gcs.ap
    it = item(ap, 0, M.MAV_CMD_NAV_WAYPOINT, north_east=north_east, alt=alt, frame=frame)
    if legacy:  # DroneKit's simple_goto: MISSION_ITEM, float degrees, GLOBAL_RELATIVE_ALT
        it = M.MAVLink_mission_item_message(ap.sysid, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                            M.MAV_CMD_NAV_WAYPOINT, current, 0, 0, 0, 0, 0,
                                            it.x * 1e-7, it.y * 1e-7, alt)
    else:
        it.current = current
    return types(gcs.send(it), "MISSION_ACK")


def test_mission_item_current_2_is_a_guided_goto_and_3_an_altitude_change(ap, gcs):
    send_upload(gcs, standard_mission(ap))
    stored = [fields(m) for m in download(gcs)]
    gcs.guided_takeoff(5.0)
    [ack] = guided_item(gcs, 2, (15.0, -10.0), 8.0, legacy=True)
    assert ack.type == M.MAV_MISSION_ACCEPTED and ack.mission_type == 0
    gcs.run(20.0)
    assert math.dist(ap.position_ned_m(), (15.0, -10.0, -8.0)) < 0.5
    [ack] = guided_item(gcs, 3, alt=12.0)  # only the altitude
    assert ack.type == M.MAV_MISSION_ACCEPTED
    gcs.run(10.0)
    assert math.dist(ap.position_ned_m(), (15.0, -10.0, -12.0)) < 0.5
    assert [fields(m) for m in download(gcs)] == stored  # the mission is untouched
    assert not ap.missions.uploading


def test_a_guided_item_outside_guided_or_too_far_is_an_error(ap, gcs):
    [ack] = guided_item(gcs, 2, (15.0, 0.0), 8.0)  # LOITER, on the ground
    assert ack.type == M.MAV_MISSION_ERROR and any("needs GUIDED" in t for t in gcs.texts())
    gcs.guided_takeoff(5.0)
    [ack] = guided_item(gcs, 2, FAR, 8.0)
    assert ack.type == M.MAV_MISSION_ERROR
    [ack] = guided_item(gcs, 2, (15.0, 0.0), 8.0, frame=M.MAV_FRAME_LOCAL_NED)
    assert ack.type == M.MAV_MISSION_ERROR


def test_a_guided_item_during_an_upload_leaves_the_upload_going(ap, gcs):
    gcs.guided_takeoff(5.0)
    items = standard_mission(ap)
    gcs.send(gcs.tx.mission_count_encode(1, 1, len(items), 0))
    gcs.send(items[0])
    [ack] = guided_item(gcs, 2, (3.0, 0.0), 5.0)
    assert ack.type == M.MAV_MISSION_ACCEPTED and ap.missions.uploading
    for m in items[1:]:
        got = gcs.send(m)
    assert types(got, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED


def test_roi_items_point_the_nose_for_the_rest_of_the_mission(ap, gcs):
    roi = item(ap, 2, M.MAV_CMD_DO_SET_ROI, north_east=(0.0, 40.0), alt=0.0)
    items = [home(ap), item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=8.0), roi,
             item(ap, 3, M.MAV_CMD_NAV_WAYPOINT, (2, 0, 0, 0), (20.0, 0.0), 8.0),
             item(ap, 4, M.MAV_CMD_DO_SET_ROI_NONE),
             item(ap, 5, M.MAV_CMD_CONDITION_YAW, (180, 0, 0, 0))]
    start_mission(gcs, items)
    log, _ = reached_log(gcs, 60.0, until=lambda a: a.missions.runner.state == M.MISSION_STATE_COMPLETE)
    at_wp = next(p for _, s, p, y in log if s == 3)
    yaw_wp = next(y for _, s, p, y in log if s == 3)
    bearing = math.atan2(40.0 - at_wp[1], 0.0 - at_wp[0])  # from (20, 0) to (0, 40)
    assert abs(wrap_pi(yaw_wp - bearing)) < math.radians(3)
    assert ap.modes.roi_ned_m is None and abs(wrap_pi(ap.yaw_rad() - math.pi)) < math.radians(3)


@pytest.mark.parametrize("behavior,expect", [(0, 0.0), (1, "leg"), (2, "leg"), (3, "leg")])
def test_wp_yaw_behavior_turns_the_nose_along_the_legs(ap, gcs, behavior, expect):
    gcs.set_params(WP_YAW_BEHAVIOR=behavior)
    items = [home(ap), item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=8.0),
             item(ap, 2, M.MAV_CMD_NAV_WAYPOINT, (1, 0, 0, 0), (0.0, 25.0), 8.0),   # east
             item(ap, 3, M.MAV_CMD_NAV_WAYPOINT, (1, 0, 0, 0), (-25.0, 25.0), 8.0)]  # then south
    start_mission(gcs, items)
    log, _ = reached_log(gcs, 60.0, until=lambda a: a.missions.runner.state == M.MISSION_STATE_COMPLETE)
    yaws = {seq: y for _, seq, _, y in log}
    if expect == "leg":
        assert abs(wrap_pi(yaws[2] - math.pi / 2)) < math.radians(3)
        assert abs(wrap_pi(yaws[3] - math.pi)) < math.radians(3)
    else:
        assert abs(wrap_pi(yaws[2])) < math.radians(1) and abs(wrap_pi(yaws[3])) < math.radians(1)


def test_a_guided_goto_faces_its_target_and_rtl_keeps_the_heading(ap, gcs):
    gcs.guided_takeoff(5.0)
    [ack] = guided_item(gcs, 2, (0.0, -30.0), 5.0)  # west, as DroneKit's simple_goto
    assert ack.type == M.MAV_MISSION_ACCEPTED
    gcs.run(15.0)
    assert abs(wrap_pi(ap.yaw_rad() + math.pi / 2)) < math.radians(3)
    assert gcs.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == 0
    gcs.run(15.0, until=lambda a: a.modes.rtl_stage == RtlStage.LAND)
    assert abs(wrap_pi(ap.yaw_rad() + math.pi / 2)) < math.radians(3)  # 2: not in RTL


def test_condition_change_alt_and_a_relative_yaw_of_3_as_in_dronekits_mpmission(ap, gcs):
    items = [home(ap), item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=6.0),
             item(ap, 2, M.MAV_CMD_CONDITION_CHANGE_ALT, (2, 0, 0, 0), None, 14.0),
             item(ap, 3, M.MAV_CMD_CONDITION_YAW, (90, 0, 1, 3))]  # param4 3: relative, as ArduPilot reads it
    start_mission(gcs, items)
    log, _ = reached_log(gcs, 40.0, until=lambda a: a.missions.runner.state == M.MISSION_STATE_COMPLETE)
    assert [seq for _, seq, _, _ in log] == [1, 2, 3]
    assert abs(-ap.position_ned_m()[2] - 14.0) < 0.6 and abs(wrap_pi(ap.yaw_rad() - math.pi / 2)) < math.radians(3)


# --------------------------------------------------------------------------- the narrow host


class NarrowHost:
    """Only what :class:`~mavhexa.core.autopilot.missions.MissionHost` lists: the mission protocol
    needs no more of the vehicle."""

    def __init__(self) -> None:
        from mavhexa.core.autopilot.geofence import Geofence
        from mavhexa.core.autopilot.params import AutopilotSettings, Tree

        self.time_s, self.home_ned_m = 0.0, (0.0, 0.0, 0.0)
        self.origin = self.home = (-35.0, 149.0, 500.0)
        self.settings = AutopilotSettings()
        self.modes = ModeMachine(self.settings.nav, Tree().config, self.home_ned_m, 0.0, self.notify)
        self.geofence = Geofence(self.settings.failsafe)
        self.texts: list[str] = []

    def guided(self, req):
        return M.MAV_RESULT_FAILED, "needs GUIDED"

    def run_command(self, cmd):
        raise AssertionError("no command in this test")

    def notify(self, severity, text):
        self.texts.append(text)


def test_missions_need_only_the_narrow_host():
    from mavhexa.core.autopilot.missions import MissionHost, Missions

    host = NarrowHost()
    assert all(hasattr(host, name) for name in MissionHost.__annotations__) and hasattr(host, "settings")
    missions = Missions(host)  # type: ignore[arg-type]
    tx, rx = M.MAVLink(None, 255, 190), M.MAVLink(None, 255, 190)

    def send(msg):
        [parsed] = rx.parse_buffer(msg.pack(tx))
        return [m for _, m in missions.handle(parsed, "gcs")]

    ap_like = type("Origin", (), {"origin": host.origin, "sysid": 1})()
    fence = [item(ap_like, 0, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, (50, 0, 0, 0), (0.0, 0.0),
                  frame=M.MAV_FRAME_GLOBAL_INT, mission_type=M.MAV_MISSION_TYPE_FENCE)]
    [request] = send(tx.mission_count_encode(1, 1, 1, M.MAV_MISSION_TYPE_FENCE))
    assert request.get_type() == "MISSION_REQUEST" and request.seq == 0
    [ack] = send(fence[0])
    assert ack.type == M.MAV_MISSION_ACCEPTED and host.geofence.zones[0].radius_m == 50.0
    [count] = send(tx.mission_request_list_encode(1, 1, 0))
    assert count.count == 1  # home alone
    assert host.texts == ["Fence received: 1 items"]
