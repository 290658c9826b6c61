"""SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT: frames, type_mask, refusals."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.modes import Mode
from mavhexa.core.autopilot.setpoints import (
    MaskUnsupported,
    SetpointRefused,
    check_distance,
    global_request,
    local_request,
)

POS = 0b110111111000          # position only (ArduPilot's documented mask)
VEL = 0b110111000111          # velocity only
POS_YAW = 0b100111111000      # position and yaw
YAW_RATE = 0b010111111111     # yaw rate only
ACC = 0b110000111111          # acceleration only
NAN = math.nan


def local(frame, mask, x=0.0, y=0.0, z=0.0, vx=0.0, vy=0.0, vz=0.0, yaw=0.0, yaw_rate=0.0):
    return mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, x, y, z, vx, vy, vz, 0, 0, 0, yaw, yaw_rate)


HERE, YAW90, HOME = (10.0, 5.0, -20.0), math.pi / 2, (0.0, 0.0, 0.0)


def test_local_ned_is_absolute():
    r = local_request(local(mavlink.MAV_FRAME_LOCAL_NED, POS, 1, 2, -3), HERE, YAW90, HOME)
    assert r.pos_ned_m == (1, 2, -3) and r.vel_ned_m_s == (None, None, None) and r.yaw_rad is None


def test_local_ned_z_is_from_home_altitude():
    r = local_request(local(mavlink.MAV_FRAME_LOCAL_NED, POS, 1, 2, -3), HERE, 0.0, (0.0, 0.0, -2.0))
    assert r.pos_ned_m == (1, 2, -5)


def test_local_offset_ned_adds_to_the_position():
    r = local_request(local(mavlink.MAV_FRAME_LOCAL_OFFSET_NED, POS, 1, 2, -3), HERE, YAW90, HOME)
    assert r.pos_ned_m == (11, 7, -23)


@pytest.mark.parametrize("frame", [mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED])
def test_body_frames_rotate_by_heading(frame):
    r = local_request(local(frame, POS, 2, 0, -1), HERE, YAW90, HOME)  # 2 m forward = east
    assert r.pos_ned_m == pytest.approx((10, 7, -21))
    v = local_request(local(frame, VEL, vx=1.0), HERE, YAW90, HOME)
    assert v.vel_ned_m_s[0] == pytest.approx(0, abs=1e-12) and v.vel_ned_m_s[1] == pytest.approx(1)


def test_body_frames_make_yaw_relative_as_arducopter():
    a = local_request(local(mavlink.MAV_FRAME_BODY_OFFSET_NED, POS_YAW, yaw=0.5), HERE, YAW90, HOME)
    b = local_request(local(mavlink.MAV_FRAME_BODY_NED, POS_YAW, yaw=0.5), HERE, YAW90, HOME)
    c = local_request(local(mavlink.MAV_FRAME_LOCAL_OFFSET_NED, POS_YAW, yaw=0.5), HERE, YAW90, HOME)
    assert a.yaw_rad == pytest.approx(YAW90 + 0.5) and b.yaw_rad == pytest.approx(YAW90 + 0.5)
    assert c.yaw_rad == 0.5


def test_per_axis_masks():
    z_only = 0b110111111011
    r = local_request(local(mavlink.MAV_FRAME_LOCAL_NED, z_only, NAN, NAN, -15), HERE, 0.0, HOME)
    assert r.pos_ned_m == (None, None, -15)
    r = local_request(local(mavlink.MAV_FRAME_LOCAL_NED, YAW_RATE, yaw_rate=0.3), HERE, 0.0, HOME)
    assert r.yaw_rate_rad_s == 0.3 and r.pos_ned_m == (None, None, None)
    both = POS & ~mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE & ~mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE \
        & ~mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    r = local_request(local(mavlink.MAV_FRAME_LOCAL_NED, both, 1, 2, 3, 0.5, 0.5, 0), HERE, 0.0, HOME)
    assert r.pos_ned_m == (1, 2, 3) and r.vel_ned_m_s == (0.5, 0.5, 0)


@pytest.mark.parametrize("mask", [ACC, 0xFFF, POS | 0b111 | 0b110000000000])
def test_masks_we_cannot_follow(mask):
    with pytest.raises(MaskUnsupported):
        local_request(local(mavlink.MAV_FRAME_LOCAL_NED, mask), HERE, 0.0, HOME)


def test_half_a_body_pair_is_refused():
    x_only = 0b110111111110
    with pytest.raises(MaskUnsupported):
        local_request(local(mavlink.MAV_FRAME_BODY_NED, x_only, 1), HERE, 0.0, HOME)


@pytest.mark.parametrize("field", ["x", "z", "yaw"])
def test_nan_in_a_used_field_is_refused(field):
    kw = {field: NAN}
    with pytest.raises(SetpointRefused) as e:
        local_request(local(mavlink.MAV_FRAME_LOCAL_NED, POS_YAW, **kw), HERE, 0.0, HOME)
    assert not isinstance(e.value, MaskUnsupported)


def test_nan_in_an_ignored_field_is_fine():
    r = local_request(local(mavlink.MAV_FRAME_LOCAL_NED, POS, 1, 2, 3, NAN, NAN, NAN, NAN, NAN), HERE, 0.0, HOME)
    assert r.pos_ned_m == (1, 2, 3)


def test_absurd_values_are_refused():
    with pytest.raises(SetpointRefused):
        local_request(local(mavlink.MAV_FRAME_LOCAL_NED, VEL, vx=500.0), HERE, 0.0, HOME)
    with pytest.raises(SetpointRefused):
        local_request(local(mavlink.MAV_FRAME_LOCAL_NED, YAW_RATE, yaw_rate=1e6), HERE, 0.0, HOME)
    r = local_request(local(mavlink.MAV_FRAME_LOCAL_NED, POS, 1e6, 0, -10), HERE, 0.0, HOME)
    with pytest.raises(SetpointRefused):
        check_distance(r, HOME, 10000.0)
    with pytest.raises(SetpointRefused):
        local_request(local(mavlink.MAV_FRAME_GLOBAL_INT, POS), HERE, 0.0, HOME)


ORIGIN = (-35.0, 149.0, 600.0)


def glob(frame, lat, lon, alt, mask=POS):
    return mavlink.MAVLink_set_position_target_global_int_message(
        0, 1, 1, frame, mask, round(lat * 1e7), round(lon * 1e7), alt, 0, 0, 0, 0, 0, 0, 0, 0)


@pytest.mark.parametrize("frame,alt,down", [
    (mavlink.MAV_FRAME_GLOBAL_INT, 610.0, -10.0),
    (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 10.0, -12.0),   # home is 2 m above the origin
    (mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, 10.0, -10.0),
])
def test_global_frames(frame, alt, down):
    home = (ORIGIN[0], ORIGIN[1], ORIGIN[2] + 2.0)
    r = global_request(glob(frame, -35.0001, 149.0002, alt), 0.0, ORIGIN, home, HERE)
    n, e, d = r.pos_ned_m
    assert n == pytest.approx(-11.13, abs=0.05) and e == pytest.approx(18.24, abs=0.05)
    assert d == pytest.approx(down, abs=1e-6)


def test_global_refuses_bad_latitude_and_half_positions():
    with pytest.raises(SetpointRefused):
        global_request(glob(mavlink.MAV_FRAME_GLOBAL_INT, 95.0, 0.0, 0.0), 0.0, ORIGIN, ORIGIN, HERE)
    lat_only = 0b110111111110
    with pytest.raises(MaskUnsupported):
        global_request(glob(mavlink.MAV_FRAME_GLOBAL_INT, -35, 149, 0, lat_only), 0.0, ORIGIN, ORIGIN, HERE)


@settings(max_examples=300, deadline=None)
@given(frame=st.integers(0, 30), mask=st.integers(0, 0xFFFF),
       values=st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32),
                                 st.just(0.0)), min_size=8, max_size=8))
def test_any_local_message_is_decoded_or_refused(frame, mask, values):
    msg = local(frame, mask, *values)
    try:
        r = local_request(msg, HERE, 0.3, HOME)
    except SetpointRefused:
        return
    for v in (*r.pos_ned_m, *r.vel_ned_m_s, r.yaw_rad, r.yaw_rate_rad_s):
        assert v is None or math.isfinite(v)


# ------------------------------------------------------------------ through the autopilot


def target(gcs, frame, mask, *values):
    vals = (list(values) + [0.0] * 11)[:11]
    return gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, frame, mask, *vals))


def test_headline_altitude_and_yaw_steps(gcs):
    gcs.guided_takeoff(10.0)
    target(gcs, mavlink.MAV_FRAME_LOCAL_NED, POS_YAW, 0, 0, -15, 0, 0, 0, 0, 0, 0, math.pi / 2)
    gcs.run(12.0)
    kin = gcs.ap.signals().kin
    assert kin.pos_ned_m[2] == pytest.approx(-15, abs=0.1)
    assert kin.euler_rad[2] == pytest.approx(math.pi / 2, abs=0.02)
    pt = gcs.last("POSITION_TARGET_LOCAL_NED")
    assert pt.z == pytest.approx(-15) and pt.yaw == pytest.approx(math.pi / 2)


def test_outside_guided_setpoints_are_ignored(gcs):
    gcs.guided_takeoff(5.0)
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, Mode.LOITER)
    target(gcs, mavlink.MAV_FRAME_LOCAL_NED, POS, 10, 0, -5)
    gcs.run(3.0)
    assert abs(gcs.ap.position_ned_m()[0]) < 0.1
    assert gcs.ap.counters["setpoints_ignored"] == 1
    assert any("not in GUIDED" in t for t in gcs.texts())


def test_nan_setpoint_keeps_the_previous_target(gcs):
    gcs.guided_takeoff(5.0)
    target(gcs, mavlink.MAV_FRAME_LOCAL_NED, POS, 10, 0, -5)
    gcs.run(1.0)
    for _ in range(20):  # a stream of bad set points warns once
        target(gcs, mavlink.MAV_FRAME_LOCAL_NED, POS, NAN, 0, -5)
    gcs.run(10.0)
    assert gcs.ap.position_ned_m()[0] == pytest.approx(10, abs=0.1)
    assert gcs.ap.counters["setpoints_refused"] == 20
    assert sum("not finite" in t for t in gcs.texts()) == 1


def test_unfollowable_mask_holds(gcs):
    gcs.guided_takeoff(5.0)
    target(gcs, mavlink.MAV_FRAME_LOCAL_NED, POS, 30, 0, -5)
    gcs.run(3.0)
    moving = gcs.ap.position_ned_m()[0]
    target(gcs, mavlink.MAV_FRAME_LOCAL_NED, ACC)
    assert any("holding" in t for t in gcs.texts())
    gcs.run(8.0)
    x = gcs.ap.position_ned_m()[0]
    assert moving < x < 30.0 - 5.0  # stopped near where it was, not at the old target
    gcs.run(3.0)
    assert gcs.ap.position_ned_m()[0] == pytest.approx(x, abs=0.05)


def test_velocity_setpoint_and_timeout(gcs):
    gcs.guided_takeoff(5.0)
    target(gcs, mavlink.MAV_FRAME_LOCAL_NED, VEL, 0, 0, 0, 2.0, 0, 0)
    gcs.run(2.5)
    assert gcs.ap.signals().kin.vel_ned_m_s[0] == pytest.approx(2.0, abs=0.1)
    gcs.run(6.0)  # no repeat for 3 s: it stops
    assert abs(gcs.ap.signals().kin.vel_ned_m_s[0]) < 0.05


def test_body_offset_step(gcs):
    gcs.guided_takeoff(5.0)
    target(gcs, mavlink.MAV_FRAME_LOCAL_NED, POS_YAW, 0, 0, -5, 0, 0, 0, 0, 0, 0, math.pi / 2)
    gcs.run(6.0)
    target(gcs, mavlink.MAV_FRAME_BODY_OFFSET_NED, POS, 4, 0, 0)
    gcs.run(8.0)
    assert gcs.ap.position_ned_m() == pytest.approx((0, 4, -5), abs=0.1)


def test_global_int_through_the_autopilot(gcs):
    ap = gcs.ap
    gcs.guided_takeoff(5.0)
    lat, lon, _ = ap.geodetic((-8.0, 6.0, 0.0))
    gcs.send(gcs.tx.set_position_target_global_int_encode(
        0, 1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POS, round(lat * 1e7), round(lon * 1e7),
        7.0, 0, 0, 0, 0, 0, 0, 0, 0))
    gcs.run(12.0)
    assert ap.position_ned_m() == pytest.approx((-8, 6, -7), abs=0.1)


def test_takeoff_by_setpoint_in_guided(gcs):
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED)
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    target(gcs, mavlink.MAV_FRAME_LOCAL_NED, POS, 0, 0, -4)
    gcs.run(8.0)
    assert gcs.ap.position_ned_m()[2] == pytest.approx(-4, abs=0.1)


def test_a_climb_velocity_lifts_off_as_a_position_in_the_air_does(gcs):
    """One rule for every GUIDED target from the ground: in the air, or climbing, it flies."""
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4).result == 0
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    vel_only = 0b110111000111  # velocities given, position, accelerations, yaw ignored
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, vel_only,
                                                         0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0))
    gcs.run(1.0)
    assert not gcs.ap.modes.flying  # a horizontal velocity on the ground: it stays
    for _ in range(4):  # as MAVSDK's offboard_velocity_ned repeats its target
        gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED,
                                                             vel_only, 0, 0, 0, 0, 0, -1.0, 0, 0, 0, 0, 0))
        gcs.run(1.0)
    assert gcs.ap.modes.flying and -gcs.ap.position_ned_m()[2] > 2.0
