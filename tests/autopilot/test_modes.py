"""STABILIZE, ACRO, ALT_HOLD, LOITER, POSHOLD (sticks), BRAKE, landing and auto-disarm."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.modes import Mode
from mavhexa.core.flight.layout import C_THRUST_MAX

MODE, ARM = mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def sticks(gcs, x=0, y=0, z=500, r=0, seconds=1.0, every=0.1):
    """Hold MANUAL_CONTROL sticks for ``seconds`` (repeated like a joystick)."""
    for _ in range(int(round(seconds / every))):
        gcs.send(gcs.tx.manual_control_encode(1, x, y, z, r, 0))
        gcs.run(every)


def test_loiter_holds_position_and_heading_in_wind(gcs):
    gcs.guided_takeoff(8.0)
    gcs.command(MODE, 1, Mode.LOITER)
    here = gcs.ap.position_ned_m()
    gcs.ap.set_param("SIM_WIND_SPD", 6.0)
    gcs.ap.set_param("SIM_WIND_DIR", 90.0)
    gcs.run(15.0)
    assert math.dist(gcs.ap.position_ned_m(), here) < 0.3
    assert abs(gcs.ap.yaw_rad()) < 0.02


def test_loiter_sticks_move_and_release_holds(gcs):
    gcs.guided_takeoff(8.0)
    gcs.command(MODE, 1, Mode.LOITER)
    sticks(gcs, x=500, seconds=3.0)        # half forward: north at half GDN_SPD_XY
    v = gcs.ap.signals().kin.vel_ned_m_s
    assert v[0] == pytest.approx(4.0, abs=0.3) and abs(v[1]) < 0.1
    gcs.run(8.0)                           # sticks time out: centred, it stops and holds
    x = gcs.ap.position_ned_m()[0]
    gcs.run(3.0)
    assert gcs.ap.position_ned_m()[0] == pytest.approx(x, abs=0.05)


def test_alt_hold_throttle_climbs_and_yaw_stick_turns(gcs):
    gcs.command(MODE, 1, Mode.ALT_HOLD)
    gcs.command(ARM, 1)
    sticks(gcs, z=1000, seconds=3.0)       # full throttle lifts off and climbs at GDN_SPD_UP
    assert -gcs.ap.position_ned_m()[2] > 5.0
    h = -gcs.ap.position_ned_m()[2]
    sticks(gcs, z=500, r=500, seconds=2.0)  # centre throttle: hold altitude; yaw right
    assert -gcs.ap.position_ned_m()[2] == pytest.approx(h, abs=1.5)
    assert gcs.ap.yaw_rad() > 0.8


@pytest.mark.parametrize("mode,returns", [(Mode.LOITER, True), (Mode.ALT_HOLD, False)])
def test_only_position_modes_return_after_a_push(gcs, mode, returns):
    gcs.guided_takeoff(8.0)
    gcs.command(MODE, 1, mode)
    z = gcs.ap.position_ned_m()[2]
    gcs.ap.set_param("SIM_DIST_FE", 20.0)  # a 20 N push east for 1 s
    sticks(gcs, seconds=1.0)
    gcs.ap.set_param("SIM_DIST_FE", 0.0)
    for _ in range(10):
        sticks(gcs, seconds=1.0)
    pos = gcs.ap.position_ned_m()
    assert abs(pos[1]) < 0.1 if returns else pos[1] > 1.0, pos
    assert pos[2] == pytest.approx(z, abs=0.3)


def test_poshold_rc_override_pitch_forward(gcs):
    gcs.guided_takeoff(8.0)
    gcs.command(MODE, 1, Mode.POSHOLD)
    for _ in range(30):
        gcs.send(gcs.tx.rc_channels_override_encode(1, 1, 1500, 1250, 1500, 1500, 0, 0, 0, 0))
        gcs.run(0.1)
    assert gcs.ap.signals().kin.vel_ned_m_s[0] == pytest.approx(4.0, abs=0.3)


def test_brake_stops_quickly(gcs):
    gcs.guided_takeoff(8.0)
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED,
                                                          0b110111111000, 100, 0, -8, 0, 0, 0, 0, 0, 0, 0, 0))
    gcs.run(6.0)
    v = gcs.ap.signals().kin.vel_ned_m_s[0]
    x = gcs.ap.position_ned_m()[0]
    assert v > 6.0
    assert gcs.command(MODE, 1, Mode.BRAKE).result == 0
    gcs.run(8.0)
    stop = gcs.ap.position_ned_m()[0]
    assert stop - x < v * v / (2 * 4.0) + 3.0   # about the stopping distance at GDN_ACC_XY
    gcs.run(3.0)
    assert gcs.ap.position_ned_m()[0] == pytest.approx(stop, abs=0.05)


def test_idle_on_the_ground_disarms_after_delay(gcs):
    gcs.ap.set_param("DISARM_DELAY", 5)
    gcs.command(MODE, 1, Mode.GUIDED)
    gcs.command(ARM, 1)
    gcs.run(4.5)
    assert gcs.ap.modes.armed
    assert gcs.ap.signals().setpoint is None  # motors idle on the ground
    gcs.run(1.0)
    assert not gcs.ap.modes.armed


def test_guided_landing_by_setpoint_then_disarm(gcs):
    gcs.ap.set_param("DISARM_DELAY", 2)
    gcs.guided_takeoff(3.0)
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED,
                                                          0b110111111000, 0, 0, 0.5, 0, 0, 0, 0, 0, 0, 0, 0))
    gcs.run(15.0)
    assert not gcs.ap.modes.armed and "Landed" in gcs.texts()


@pytest.mark.parametrize("how", ["LAND", "GUIDED climb"])
def test_a_steady_climb_or_descent_keeps_the_rotor_commands_steady(gcs, how):
    """The autopilot's carrot moves at its slow loop; the set point block goes on moving at
    every tick in between, so the shaper sees a ramp, not 100 Hz steps (which rippled the
    rotor commands by about 60 rad/s, tick to tick)."""
    gcs.guided_takeoff(10.0)
    gcs.run(3.0)
    if how == "LAND":
        gcs.command(MODE, 1, Mode.LAND)
    else:
        gcs.send(gcs.tx.set_position_target_local_ned_encode(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110111000111, 0, 0, 0, 0, 0, -1.0, 0, 0, 0, 0, 0))
    gcs.run(3.0)  # into the steady part
    steps = []
    prev = gcs.ap.signals().omega_cmd_rad_s
    for _ in range(400):
        gcs.run(1.0 / 400.0)
        now = gcs.ap.signals().omega_cmd_rad_s
        steps.append(max(abs(a - b) for a, b in zip(now, prev)))
        prev = now
    climb = gcs.ap.signals().kin.vel_ned_m_s[2]
    assert (climb > 0.3) if how == "LAND" else (climb < -0.8)
    assert max(steps) < 2.0, max(steps)


def test_a_position_with_a_velocity_moves_on_at_it_until_the_velocity_times_out(gcs):
    """ArduCopter's position-and-velocity target: the position moves on at the velocity; the
    heading likewise at its rate; after 3 s without a repeat both hold where they got to."""
    gcs.guided_takeoff(10.0)
    gcs.send(gcs.tx.set_position_target_local_ned_encode(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b010111000000, 0, 0, -10.0, 0, 0, -1.0, 0, 0, 0,
        0.0, 0.2))
    gcs.run(2.0)
    sp = gcs.ap.setpoint
    assert sp.pos_ned_m[2] == pytest.approx(-12.0, abs=0.05) and sp.vel_ff_ned_m_s[2] == -1.0
    assert sp.yaw_rad == pytest.approx(0.4, abs=0.02)
    gcs.run(3.0)
    held = gcs.ap.setpoint
    assert held.pos_ned_m[2] == pytest.approx(-13.0, abs=0.05) and held.vel_ff_ned_m_s[2] == 0.0
    assert held.yaw_rad == pytest.approx(0.6, abs=0.02) and held.yaw_rate_ff_rad_s == 0.0
    gcs.run(2.0)
    assert gcs.ap.setpoint.pos_ned_m[2] == held.pos_ned_m[2]
    assert gcs.ap.signals().kin.pos_ned_m[2] == pytest.approx(-13.0, abs=0.1)


def test_rtl_or_land_on_the_ground_disarms(gcs):
    gcs.command(MODE, 1, Mode.GUIDED)
    gcs.command(ARM, 1)
    gcs.command(MODE, 1, Mode.RTL)
    gcs.run(0.1)
    assert not gcs.ap.modes.armed


def stick_flight(gcs, mode):
    gcs.command(MODE, 1, mode)
    assert gcs.command(ARM, 1).result == 0


def test_stabilize_sticks_are_lean_angles_and_the_throttle_a_thrust(gcs):
    stick_flight(gcs, Mode.STABILIZE)
    sticks(gcs, z=800, seconds=2.0)       # 80 % throttle: above the hover thrust, it climbs
    assert gcs.ap.modes.flying and gcs.ap.signals().kin.vel_ned_m_s[2] < -1.0
    thrust = gcs.ap.signals().control.thrust_n
    expect = gcs.ap.modes.throttle_to_thrust(0.8) * gcs.ap.vehicle.c[C_THRUST_MAX]
    assert thrust == pytest.approx(expect, rel=0.01)  # level: the tilt compensation is ~1
    tilt = gcs.ap.tree.config.guidance.tilt_max_rad
    sticks(gcs, x=500, z=500, seconds=2.0)  # half forward, hover throttle: half ANGLE_MAX nose down
    assert gcs.ap.signals().kin.euler_rad[1] == pytest.approx(-tilt / 2, abs=0.02)
    sticks(gcs, x=500, y=-1000, z=500, seconds=2.0)  # and full left: both, within the tilt limit
    roll, pitch, _ = gcs.ap.signals().kin.euler_rad
    assert pitch / roll == pytest.approx(0.5, abs=0.03) and roll < 0.0
    assert math.cos(roll) * math.cos(pitch) == pytest.approx(math.cos(tilt), abs=0.01)
    sticks(gcs, z=500, r=1000, seconds=2.0)  # full right yaw: GDN_YAW_RATE
    assert gcs.ap.signals().ref.yaw_rate_rad_s == pytest.approx(
        gcs.ap.tree.config.guidance.yaw_rate_max_rad_s, rel=1e-6)
    assert gcs.ap.signals().kin.euler_rate_rad_s[2] == pytest.approx(
        gcs.ap.tree.config.guidance.yaw_rate_max_rad_s, rel=0.1)


def test_the_manual_throttle_curve_gives_the_hover_thrust_at_mid_stick(gcs):
    a = gcs.ap.tree.config.airframe
    c = gcs.ap.vehicle.c
    assert gcs.ap.modes.throttle_to_thrust(0.5) * c[C_THRUST_MAX] == pytest.approx(
        a.mass_kg * a.gravity_m_s2)
    assert gcs.ap.modes.throttle_to_thrust(0.0) == 0.0 and gcs.ap.modes.throttle_to_thrust(1.0) == 1.0


def test_acro_sticks_are_rates_and_centred_it_levels(gcs):
    stick_flight(gcs, Mode.ACRO)
    sticks(gcs, z=800, seconds=2.0)
    sticks(gcs, y=50, z=500, seconds=0.3)     # 5 % right: 18°/s of roll
    rate = gcs.ap.signals().kin.rate_frd_rad_s[0]
    assert rate == pytest.approx(math.radians(18), abs=math.radians(4))
    sticks(gcs, z=500, seconds=4.0)           # centred: back to level
    assert abs(gcs.ap.signals().kin.euler_rad[0]) < math.radians(1)


def test_alt_hold_sticks_lean_and_the_throttle_holds_altitude(gcs):
    stick_flight(gcs, Mode.ALT_HOLD)
    sticks(gcs, z=1000, seconds=3.0)
    sticks(gcs, z=500, seconds=2.0)
    h = -gcs.ap.position_ned_m()[2]
    sticks(gcs, x=-400, z=500, seconds=2.0)   # pull back: nose up 40 % of ANGLE_MAX
    pitch = gcs.ap.signals().kin.euler_rad[1]
    assert pitch == pytest.approx(0.4 * gcs.ap.tree.config.guidance.tilt_max_rad, abs=0.02)
    assert gcs.ap.signals().kin.vel_ned_m_s[0] < -1.0
    assert -gcs.ap.position_ned_m()[2] == pytest.approx(h, abs=0.5)


def test_circle_orbits_a_centre_ahead_nose_in_at_circle_rate(gcs):
    gcs.guided_takeoff(8.0)
    here, yaw0 = gcs.ap.position_ned_m(), gcs.ap.yaw_rad()
    centre = (here[0] + 10.0 * math.cos(yaw0), here[1] + 10.0 * math.sin(yaw0))
    assert gcs.command(MODE, 1, Mode.CIRCLE).result == 0
    gcs.run(20.0)
    bearings = []
    for _ in range(20):
        gcs.run(0.5)
        n, e, d = gcs.ap.position_ned_m()
        assert math.hypot(n - centre[0], e - centre[1]) == pytest.approx(10.0, abs=0.3)
        assert d == pytest.approx(here[2], abs=0.2)
        to_centre = math.atan2(centre[1] - e, centre[0] - n)
        assert abs(math.remainder(gcs.ap.yaw_rad() - to_centre, 2 * math.pi)) < math.radians(3)
        bearings.append(math.atan2(e - centre[1], n - centre[0]))
    turned = sum(math.remainder(b - a, 2 * math.pi) for a, b in zip(bearings, bearings[1:]))
    assert turned / 9.5 == pytest.approx(math.radians(20.0), rel=0.03)  # CIRCLE_RATE, clockwise


def test_circle_rate_is_held_within_the_speed_limit(gcs):
    gcs.set_params(CIRCLE_RADIUS=2000.0, CIRCLE_RATE=90.0)  # 20 m at 90°/s would be 31 m/s
    gcs.guided_takeoff(8.0)
    gcs.command(MODE, 1, Mode.CIRCLE)
    gcs.run(30.0)
    speed = math.hypot(*gcs.ap.signals().kin.vel_ned_m_s[:2])
    limit = gcs.ap.tree.config.guidance
    assert speed <= min(limit.speed_xy_max_m_s, math.sqrt(limit.accel_xy_max_m_s2 * 20.0)) * 1.05
    assert speed > 0.8 * min(limit.speed_xy_max_m_s, math.sqrt(limit.accel_xy_max_m_s2 * 20.0))
