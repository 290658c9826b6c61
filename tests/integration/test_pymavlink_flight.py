"""The headline: a pymavlink script flies the vehicle at speed-up, as it would fly SITL."""

import math
import time

from pymavlink import mavutil

from tests.integration.conftest import SPEEDUP

M = mavutil.mavlink


def test_guided_takeoff_altitude_and_yaw_steps_land(vehicle, client):
    gcs = client()
    v = vehicle("--link", gcs.url, "--speedup", str(SPEEDUP))
    hb = gcs.heartbeat()
    startup_s = time.monotonic() - v.started
    assert hb.type == M.MAV_TYPE_HEXAROTOR and hb.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert gcs.m.target_system == 1 and hb.get_srcComponent() == M.MAV_COMP_ID_AUTOPILOT1
    mapping = gcs.m.mode_mapping()
    assert (mapping["GUIDED"], mapping["LOITER"], mapping["RTL"], mapping["LAND"]) == (4, 5, 6, 9)

    gcs.set_mode("GUIDED")
    assert gcs.m.flightmode == "GUIDED"
    t0 = time.monotonic()
    ack = gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ack_rtt_s = time.monotonic() - t0
    assert ack.result == M.MAV_RESULT_ACCEPTED
    gcs.recv("HEARTBEAT", cond=lambda h: h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == M.MAV_RESULT_ACCEPTED
    gcs.recv("LOCAL_POSITION_NED", 20, cond=lambda p: abs(p.z + 10) < 0.2)

    mask = 0b100111111000  # position and yaw
    gcs.m.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, mask,
                                                 0, 0, -15, 0, 0, 0, 0, 0, 0, math.radians(90), 0)
    gcs.recv("LOCAL_POSITION_NED", 20, cond=lambda p: abs(p.z + 15) < 0.1)
    att = gcs.recv("ATTITUDE", 20, cond=lambda a: abs(a.yaw - math.pi / 2) < 0.02)
    assert abs(att.roll) < 0.05 and abs(att.pitch) < 0.05
    target = gcs.recv("POSITION_TARGET_LOCAL_NED")
    assert abs(target.z + 15) < 1e-3 and abs(target.yaw - math.pi / 2) < 1e-3

    assert gcs.command(M.MAV_CMD_NAV_LAND).result == M.MAV_RESULT_ACCEPTED
    gcs.recv("EXTENDED_SYS_STATE", 10, cond=lambda s: s.landed_state == M.MAV_LANDED_STATE_LANDING)
    gcs.recv("HEARTBEAT", 60, cond=lambda h: not h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    pos = gcs.recv("GLOBAL_POSITION_INT")
    assert abs(pos.relative_alt) < 100
    rc, err = v.stop()
    assert rc == 0 and "stopped:" in err
    print(f"\nstartup to first HEARTBEAT {startup_s:.2f} s, arm ACK round trip {ack_rtt_s * 1e3:.2f} ms")


def test_gps_loss_in_loiter_lands_after_a_simulated_second_at_speed_up(vehicle, client):
    """PARAM_SET SIM_GPS1_ENABLE 0 in LOITER: "EKF variance" and LAND about 1 s of simulation
    time later (ATTITUDE's boot time), whatever the speed-up."""
    gcs = client()
    vehicle("--link", gcs.url, "--speedup", str(SPEEDUP))
    gcs.heartbeat()
    gcs.set_mode("GUIDED")
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == M.MAV_RESULT_ACCEPTED
    gcs.recv("LOCAL_POSITION_NED", 20, cond=lambda p: abs(p.z + 10) < 0.3)
    gcs.set_mode("LOITER")
    gcs.m.mav.param_set_send(1, 1, b"SIM_GPS1_ENABLE", 0, M.MAV_PARAM_TYPE_INT32)
    gcs.recv("PARAM_VALUE", cond=lambda p: p.param_id == "SIM_GPS1_ENABLE" and p.param_value == 0)
    t0 = gcs.recv("ATTITUDE").time_boot_ms
    gcs.recv("STATUSTEXT", 10, cond=lambda m: m.text == "EKF variance")
    gcs.recv("STATUSTEXT", cond=lambda m: m.text == "EKF Failsafe: changed to LAND Mode")
    t1 = gcs.recv("ATTITUDE").time_boot_ms
    assert gcs.recv("HEARTBEAT").custom_mode == 9  # LAND
    assert 0.7 < (t1 - t0) / 1000.0 < 2.0  # ten checks at 10 Hz after the fix went, in simulation time
    fix = gcs.recv("GPS_RAW_INT", cond=lambda g: g.fix_type < M.GPS_FIX_TYPE_2D_FIX)
    assert fix.satellites_visible == 3
