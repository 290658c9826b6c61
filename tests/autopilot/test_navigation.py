"""The vehicle flying on its estimate (AHRS_EKF_TYPE 3, its default): telemetry from the
estimate and the sensors, the health a ground station and MAVSDK read, the sensor failures
and the failsafes that follow them, in simulation time."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.autopilot import Autopilot
from mavhexa.core.autopilot.ekf import CHECK_ITERATIONS, CHECK_PERIOD_S, HEALTHY_FLAGS
from mavhexa.core.autopilot.modes import Mode
from mavhexa.core.autopilot.params import Tree
from tests.autopilot.conftest import Gcs, tree

GPS = mavlink.MAV_SYS_STATUS_SENSOR_GPS
MAG = mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG


def flying(**params: float) -> Gcs:
    """A vehicle on its estimate, hovering at 10 m in LOITER, with ``params`` set."""
    gcs = Gcs(Autopilot(tree("estimate")))
    gcs.set_params(**params)
    gcs.guided_takeoff(10.0)
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, Mode.LOITER).result == 0
    gcs.run(2.0)
    return gcs


def test_the_vehicle_flies_on_its_estimate_by_default_and_reports_it():
    t = Tree()
    assert t.config.sensors.navigation == "estimate"
    gcs = flying()
    ap = gcs.ap
    assert ap.vehicle.flies_on_estimate
    msgs = gcs.run(3.0)
    last = {m.get_type(): m for m in msgs}
    ekf, truth, est = last["EKF_STATUS_REPORT"], ap.vehicle.kin, ap.vehicle.nav
    assert ekf.flags == HEALTHY_FLAGS and max(ekf.velocity_variance, ekf.pos_horiz_variance) < 0.8
    lp, sim, att = last["LOCAL_POSITION_NED"], last["SIMSTATE"], last["ATTITUDE"]
    assert math.dist((lp.x, lp.y, lp.z), est.pos_ned_m) < 0.05  # the estimate at 10 Hz
    assert (lp.x, lp.y, lp.z) != tuple(float(v) for v in truth.pos_ned_m)  # not the truth
    assert math.dist((lp.x, lp.y, lp.z), truth.pos_ned_m) < 0.3
    assert abs(sim.roll - truth.euler_rad[0]) < 1e-2 and abs(att.roll - sim.roll) < 1e-2
    gps = last["GPS_RAW_INT"]
    assert gps.fix_type == mavlink.GPS_FIX_TYPE_3D_FIX and gps.satellites_visible == 10 and gps.eph == 121
    status = last["SYS_STATUS"]
    assert status.onboard_control_sensors_health & GPS and status.onboard_control_sensors_health & MAG


def test_gps_loss_in_loiter_lands_within_two_seconds_at_any_speed_up():
    """SIM_GPS1_ENABLE 0: the next GPS sample (within 0.2 s) has no fix, so no position; ten
    bad checks at 10 Hz later: "EKF variance", LAND; the GPS bit drops, GPS_RAW_INT says NO_FIX.
    Simulation time only, so the same at any speed-up."""
    gcs = flying()
    t0 = gcs.ap.time_s
    gcs.set_params(SIM_GPS1_ENABLE=0)
    msgs = gcs.run(4.0, until=lambda ap: ap.modes.mode == Mode.LAND)
    took = gcs.ap.time_s - t0
    assert gcs.ap.modes.mode == Mode.LAND
    assert (CHECK_ITERATIONS - 1) * CHECK_PERIOD_S < took <= (CHECK_ITERATIONS + 1) * CHECK_PERIOD_S + 0.2
    texts = gcs.texts(msgs)
    assert "EKF variance" in texts and "EKF Failsafe: changed to LAND Mode" in texts
    msgs = gcs.run(1.5)
    last = {m.get_type(): m for m in msgs}
    assert last["GPS_RAW_INT"].fix_type == mavlink.GPS_FIX_TYPE_NO_FIX
    assert not last["SYS_STATUS"].onboard_control_sensors_health & GPS
    assert last["EKF_STATUS_REPORT"].flags & mavlink.EKF_CONST_POS_MODE
    assert not last["EKF_STATUS_REPORT"].flags & mavlink.EKF_POS_HORIZ_ABS
    # a mode that needs a position is refused now, as ArduCopter refuses it
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, Mode.LOITER)
    assert ack.result == mavlink.MAV_RESULT_FAILED
    assert "Mode change to LOITER failed: requires position" in gcs.texts()
    gcs.run(30.0, until=lambda ap: not ap.modes.armed)
    assert not gcs.ap.modes.armed and gcs.ap.vehicle.on_ground  # it landed on dead reckoning


def test_fs_ekf_action_2_holds_altitude_and_0_only_reports():
    for action, mode in ((2, Mode.ALT_HOLD), (0, Mode.LOITER)):
        gcs = flying(FS_EKF_ACTION=action)
        gcs.set_params(SIM_GPS1_ENABLE=0)
        msgs = gcs.run(3.0)
        assert "EKF variance" in gcs.texts(msgs) and gcs.ap.modes.mode == mode


def test_a_gps_glitch_is_refused_and_told_then_taken_after_five_seconds():
    gcs = flying()
    before = gcs.ap.vehicle.nav.pos_ned_m
    gcs.set_params(SIM_GPS1_JUMP_N=30.0)
    msgs = gcs.run(1.0)
    assert "GPS Glitch or Compass error" in gcs.texts(msgs)
    assert math.dist(gcs.ap.vehicle.nav.pos_ned_m, before) < 0.3  # the jump is not believed
    flags = [m.flags for m in msgs if m.get_type() == "EKF_STATUS_REPORT"]
    assert flags and flags[-1] & 32768  # GPS_GLITCHING
    msgs = gcs.run(6.0)
    assert "Glitch cleared" in gcs.texts(msgs)  # refused for 5 s: reset onto the GPS
    assert abs(gcs.ap.vehicle.nav.pos_ned_m[0] - gcs.ap.vehicle.kin.pos_ned_m[0] - 30.0) < 2.0


def test_compass_interference_drops_the_mag_bit_without_a_mode_change():
    gcs = flying()
    gcs.set_params(SIM_MAG1_OFS_X=300.0, SIM_MAG1_OFS_Y=300.0)
    msgs = gcs.run(3.0)
    status = [m for m in msgs if m.get_type() == "SYS_STATUS"][-1]
    ekf = [m for m in msgs if m.get_type() == "EKF_STATUS_REPORT"][-1]
    assert not status.onboard_control_sensors_health & MAG and ekf.compass_variance > 1.0
    assert gcs.ap.modes.mode == Mode.LOITER  # the compass alone is no EKF failsafe


def test_baro_drift_moves_the_true_altitude_as_the_estimate_follows_the_barometer():
    gcs = flying(SIM_BARO_DRIFT=0.2)
    gcs.run(10.0)
    truth, est = gcs.ap.vehicle.kin.pos_ned_m[2], gcs.ap.vehicle.nav.pos_ned_m[2]
    assert truth - est > 0.3      # it believes it is higher than it is
    assert truth > -10.0 + 0.3    # it has come down, the GPS's height holding it partly


def test_an_imu_bias_step_is_learnt_and_flown_through():
    gcs = flying(SIM_ACC1_BIAS_X=0.5, SIM_GYR1_BIAS_Z=0.01)
    gcs.run(20.0)
    est = gcs.ap.vehicle.estimate()
    assert math.dist(gcs.ap.vehicle.kin.pos_ned_m, (0.0, 0.0, -10.0)) < 0.8
    yaw_err = est.euler_rad[2] - gcs.ap.vehicle.kin.euler_rad[2]
    assert abs(yaw_err) < math.radians(2.5)  # the yaw bias over the heading gain, less what is learnt
    assert 0.001 < est.gyro_bias_frd_rad_s[2] < 0.01  # learnt slowly, from the compass
    assert gcs.ap.modes.mode == Mode.LOITER


def test_ahrs_ekf_type_10_flies_on_the_truth_in_flight():
    gcs = flying()
    gcs.set_params(AHRS_EKF_TYPE=10)
    msgs = gcs.run(1.0)
    lp = [m for m in msgs if m.get_type() == "LOCAL_POSITION_NED"][-1]
    ekf = [m for m in msgs if m.get_type() == "EKF_STATUS_REPORT"][-1]
    assert not gcs.ap.vehicle.flies_on_estimate and ekf.flags == 895
    assert abs(lp.z - gcs.ap.vehicle.kin.pos_ned_m[2]) < 0.1


def test_a_vehicle_started_without_gps_has_no_home_and_arms_only_where_no_position_is_needed():
    t = tree("estimate")
    t = Tree(t.config.replace(sensors=t.config.sensors.replace(gps_enable=0)), t.settings)
    gcs = Gcs(Autopilot(t))
    msgs = gcs.run(3.0)
    assert not [m for m in msgs if m.get_type() == "HOME_POSITION"]
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED).result == mavlink.MAV_RESULT_FAILED
    assert not gcs.ap.nav_health().position
