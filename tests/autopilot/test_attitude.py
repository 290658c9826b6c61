"""SET_ATTITUDE_TARGET in GUIDED and GUIDED_NOGPS, as ArduCopter's angle control flies it."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.modes import Mode
from mavhexa.core.frames import quat_from_euler

NOGPS = int(Mode.GUIDED_NOGPS)
RATES_IGNORED = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                 | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                 | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)


def attitude(gcs, roll=0.0, pitch=0.0, yaw=0.0, thrust=0.5, mask=RATES_IGNORED, rates=(0.0, 0.0, 0.0),
             q=None):
    q = quat_from_euler(roll, pitch, yaw) if q is None else q
    return gcs.send(gcs.tx.set_attitude_target_encode(0, 1, 1, mask, q, *rates, thrust))


def fly(gcs, seconds, **target):
    """Send the target at 10 Hz for ``seconds``."""
    for _ in range(int(seconds * 10)):
        attitude(gcs, **target)
        gcs.run(0.1)


def armed_in_nogps(gcs):
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, NOGPS).result == 0
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0


def test_a_thrust_above_half_climbs_from_the_ground_and_half_holds(gcs):
    """DroneKit's set_attitude_target example: thrust 0.7 is a 1.2 m/s climb (WPNAV_SPEED_UP
    3 m/s), 0.5 holds the altitude."""
    armed_in_nogps(gcs)
    fly(gcs, 4.0, thrust=0.7)
    alt = -gcs.ap.position_ned_m()[2]
    assert gcs.ap.modes.flying and 2.5 < alt < 5.0
    assert gcs.ap.signals().kin.vel_ned_m_s[2] == pytest.approx(-1.2, abs=0.1)
    fly(gcs, 3.0, thrust=0.5)
    held = -gcs.ap.position_ned_m()[2]
    assert abs(held - alt) < 1.5  # it stops within its braking distance
    fly(gcs, 2.0, thrust=0.5)
    assert -gcs.ap.position_ned_m()[2] == pytest.approx(held, abs=0.05)


def test_the_vehicle_flies_the_attitude_and_heading_it_is_given(gcs):
    armed_in_nogps(gcs)
    fly(gcs, 4.0, thrust=0.7)
    fly(gcs, 3.0, roll=math.radians(10), pitch=math.radians(-5), yaw=math.radians(30))
    roll, pitch, yaw = gcs.ap.signals().kin.euler_rad
    assert math.degrees(roll) == pytest.approx(10, abs=0.5)
    assert math.degrees(pitch) == pytest.approx(-5, abs=0.5)
    assert math.degrees(yaw) == pytest.approx(30, abs=1.0)
    vn, ve, _ = gcs.ap.signals().kin.vel_ned_m_s
    forward, right = vn * math.cos(yaw) + ve * math.sin(yaw), -vn * math.sin(yaw) + ve * math.cos(yaw)
    assert right > 1.5 * forward > 0.5  # rolled 10° right, pitched 5° nose down


def test_without_a_fresh_target_it_levels_after_3_s_and_holds_altitude(gcs):
    armed_in_nogps(gcs)
    fly(gcs, 4.0, thrust=0.7)
    fly(gcs, 1.0, roll=math.radians(10), thrust=0.6)
    gcs.run(2.5)
    assert math.degrees(gcs.ap.signals().kin.euler_rad[0]) == pytest.approx(10, abs=1.0)
    gcs.run(2.0)
    kin = gcs.ap.signals().kin
    assert abs(math.degrees(kin.euler_rad[0])) < 1.0 and abs(kin.vel_ned_m_s[2]) < 0.2
    alt = -kin.pos_ned_m[2]
    gcs.run(3.0)
    assert -gcs.ap.position_ned_m()[2] == pytest.approx(alt, abs=0.3)


def test_guid_options_bit_3_makes_the_thrust_a_thrust(gcs):
    gcs.set_params(GUID_OPTIONS=8)
    armed_in_nogps(gcs)
    fly(gcs, 2.0, thrust=0.9)  # 0.9 of the rotors' maximum: about 2 g up
    kin = gcs.ap.signals().kin
    assert kin.vel_ned_m_s[2] < -5.0
    thrust = gcs.ap.signals().control.thrust_n
    c = gcs.ap.vehicle.c
    from mavhexa.core.flight.layout import C_THRUST_MAX
    assert thrust == pytest.approx(0.9 * c[C_THRUST_MAX] / math.cos(kin.euler_rad[0])
                                   / math.cos(kin.euler_rad[1]), rel=1e-6)


def test_in_guided_an_attitude_target_takes_over_and_a_position_target_takes_back(gcs):
    gcs.guided_takeoff(8.0)
    fly(gcs, 2.0, pitch=math.radians(-8))
    assert gcs.ap.signals().kin.vel_ned_m_s[0] > 1.0
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED,
                                                         0b110111111000, 0, 0, -8, 0, 0, 0, 0, 0,
                                                         0, 0, 0))
    gcs.run(15.0)
    assert math.dist(gcs.ap.position_ned_m(), (0.0, 0.0, -8.0)) < 0.2


def test_dronekits_mask_ignoring_only_the_yaw_rate_flies_the_attitude(gcs):
    """DroneKit's set_attitude_target example sends type_mask 0b100 (ArduCopter 4.2's reading)."""
    armed_in_nogps(gcs)
    fly(gcs, 4.0, thrust=0.7, mask=mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
    assert -gcs.ap.position_ned_m()[2] > 2.5
    fly(gcs, 2.0, pitch=math.radians(-5), mask=mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
    assert math.degrees(gcs.ap.signals().kin.euler_rad[1]) == pytest.approx(-5, abs=0.5)


def test_body_rates_alone_are_flown_as_rates(gcs):
    armed_in_nogps(gcs)
    fly(gcs, 4.0, thrust=0.7)
    mask = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
    fly(gcs, 1.0, thrust=0.5, mask=mask, rates=(0.1, 0.0, 0.3), q=(1.0, 0.0, 0.0, 0.0))
    roll, _, yaw = gcs.ap.signals().kin.euler_rad
    assert math.degrees(roll) == pytest.approx(math.degrees(0.1), abs=1.5)
    assert yaw == pytest.approx(0.3, abs=0.08)


@pytest.mark.parametrize("kwargs,text", [
    ({"q": (0.9, 0.0, 0.0, 0.0)}, "not of unit length; holding"),
    ({"mask": RATES_IGNORED | mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE}, "thrust is ignored"),
    ({"mask": mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE}, "all together"),
    ({"thrust": math.nan}, "thrust is not finite"),
    ({"q": (math.nan, 0.0, 0.0, 1.0)}, "attitude is not finite"),
])
def test_a_target_it_cannot_fly_is_refused_and_said(gcs, kwargs, text):
    armed_in_nogps(gcs)
    fly(gcs, 4.0, thrust=0.7)
    alt = -gcs.ap.position_ned_m()[2]
    attitude(gcs, **kwargs)
    fly(gcs, 0.1, thrust=0.5)
    assert any(text in t for t in gcs.texts()), gcs.texts()
    gcs.run(1.0)
    assert all(math.isfinite(v) for v in gcs.ap.position_ned_m())
    assert -gcs.ap.position_ned_m()[2] == pytest.approx(alt, abs=1.5)


def test_outside_guided_an_attitude_target_is_ignored_and_said_once(gcs):
    gcs.run(0.1)
    for _ in range(20):
        attitude(gcs, roll=0.3, thrust=0.9)
    assert gcs.texts().count("Attitude target ignored: not in GUIDED or GUIDED_NOGPS") == 1
    assert gcs.ap.counters["setpoints_ignored"] == 20


def test_guided_nogps_is_announced_and_armable(gcs):
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, NOGPS).result == 0
    gcs.run(1.1)
    assert gcs.last("HEARTBEAT").custom_mode == NOGPS
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
