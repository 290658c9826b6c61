"""Identity, default streams, per-peer rates, REQUEST_MESSAGE, SYS_STATUS bits."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from pymavlink.dialects.v20 import development

from mavhexa.core.autopilot.autopilot import Autopilot
from mavhexa.core.autopilot.modes import SUPPORTED, Mode
from mavhexa.core.autopilot.telemetry import CAPABILITIES, STREAMS
from tests.autopilot.conftest import Gcs, tree


def count(msgs, mtype):
    return sum(1 for m in msgs if m.get_type() == mtype)


def test_heartbeat_identity_and_mode_mapping(gcs):
    msgs = gcs.run(1.0)
    hb = [m for m in msgs if m.get_type() == "HEARTBEAT"][0]
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1
    assert hb.type == mavlink.MAV_TYPE_HEXAROTOR and hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == Mode.STABILIZE  # as ArduCopter starts
    assert hb.system_status == mavlink.MAV_STATE_STANDBY


def test_default_rates_in_simulation_time(gcs):
    msgs = gcs.run(10.0)
    assert 10 <= count(msgs, "HEARTBEAT") <= 11
    assert 145 <= count(msgs, "ATTITUDE") <= 151
    assert 95 <= count(msgs, "LOCAL_POSITION_NED") <= 101
    for mtype in ("SYS_STATUS", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "EXTENDED_SYS_STATE",
                  "HOME_POSITION", "BATTERY_STATUS", "VFR_HUD", "ATTITUDE_QUATERNION",
                  "SERVO_OUTPUT_RAW", "CURRENT_MODE"):
        assert count(msgs, mtype) > 0, mtype


def test_sys_status_health_bits_say_ready(gcs):
    gcs.run(1.0)
    s = gcs.last("SYS_STATUS")
    need = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_GPS
            | mavlink.MAV_SYS_STATUS_PREARM_CHECK)
    for field in ("present", "enabled", "health"):
        assert getattr(s, "onboard_control_sensors_" + field) & need == need, field
    assert s.onboard_control_sensors_present & mavlink.MAV_SYS_STATUS_GEOFENCE
    assert s.voltage_battery > 16000 and s.battery_remaining == 100


def test_prearm_bit_clears_when_not_armable(gcs):
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, Mode.LAND)
    gcs.run(1.1)
    assert not gcs.last("SYS_STATUS").onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK


def test_set_message_interval_changes_one_peer_only(ap):
    a, b = Gcs(ap, "a"), Gcs(ap, "b")
    ack = a.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 20000)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    a.inbox.clear(), b.inbox.clear()
    a.run(2.0, others=[b])
    assert 99 <= count(a.inbox, "LOCAL_POSITION_NED") <= 101  # 50 Hz
    assert 19 <= count(b.inbox, "LOCAL_POSITION_NED") <= 21   # still the default 10 Hz
    a.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, -1)
    a.inbox.clear()
    a.run(1.0)
    assert count(a.inbox, "LOCAL_POSITION_NED") == 0
    interval = a.send(a.tx.command_long_encode(1, 1, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                                               mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 0, 0, 0, 0, 0, 0))
    assert [m.interval_us for m in interval if m.get_type() == "MESSAGE_INTERVAL"] == [-1]


def test_set_message_interval_refuses_unknown_message(gcs):
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000).result == mavlink.MAV_RESULT_DENIED


def test_request_data_stream_keeps_explicit_intervals(gcs):
    gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE, 10000)
    gcs.send(gcs.tx.request_data_stream_encode(1, 1, mavlink.MAV_DATA_STREAM_ALL, 4, 1))
    gcs.inbox.clear()
    gcs.run(2.0)
    assert 199 <= count(gcs.inbox, "ATTITUDE") <= 201          # explicit 100 Hz stays
    assert 7 <= count(gcs.inbox, "GLOBAL_POSITION_INT") <= 9   # the group follows 4 Hz
    assert 1 <= count(gcs.inbox, "HEARTBEAT") <= 3             # not a data stream
    gcs.send(gcs.tx.request_data_stream_encode(1, 1, mavlink.MAV_DATA_STREAM_POSITION, 0, 0))
    gcs.inbox.clear()
    gcs.run(1.0)
    assert count(gcs.inbox, "GLOBAL_POSITION_INT") == 0


def test_request_message_autopilot_version_capabilities(gcs):
    replies = gcs.send(gcs.tx.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                  mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))
    assert [m.get_type() for m in replies][:2] == ["COMMAND_ACK", "AUTOPILOT_VERSION"]
    v = replies[1]
    assert v.capabilities == CAPABILITIES
    assert v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    assert v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT  # legacy MISSION_ITEM too
    assert v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE  # QGC plans a fence only then
    assert v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    assert not v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_FTP


def test_request_message_home_and_streamed(gcs):
    for msg_id in (mavlink.MAVLINK_MSG_ID_HOME_POSITION, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
                   mavlink.MAVLINK_MSG_ID_ATTITUDE):
        replies = gcs.send(gcs.tx.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                      msg_id, 0, 0, 0, 0, 0, 0))
        assert replies[0].result == mavlink.MAV_RESULT_ACCEPTED
        assert replies[1].get_msgId() == msg_id
    home = gcs.send(gcs.tx.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                               mavlink.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0))[1]
    assert home.latitude == round(-35.363261e7) and home.altitude == 584000
    assert gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 60000).result == mavlink.MAV_RESULT_DENIED


def test_available_and_current_modes(gcs):
    replies = gcs.send(gcs.tx.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                  development.MAVLINK_MSG_ID_AVAILABLE_MODES, 0, 0, 0, 0, 0, 0))
    assert replies[0].result == mavlink.MAV_RESULT_ACCEPTED
    modes = replies[1:]
    assert [m.custom_mode for m in modes] == [int(m) for m in SUPPORTED]
    assert {m.number_modes for m in modes} == {len(SUPPORTED)}
    assert [m.mode_index for m in modes] == list(range(1, len(SUPPORTED) + 1))
    assert modes[0].mode_name == "STABILIZE"
    one = gcs.send(gcs.tx.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                              development.MAVLINK_MSG_ID_AVAILABLE_MODES, 3, 0, 0, 0, 0, 0))
    assert [m.mode_index for m in one[1:]] == [3]
    cur = gcs.send(gcs.tx.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                              development.MAVLINK_MSG_ID_CURRENT_MODE, 0, 0, 0, 0, 0, 0))[1]
    assert cur.custom_mode == Mode.STABILIZE and cur.standard_mode == 0  # no standard mode


def test_every_stream_encodes_in_flight():
    ap = Autopilot(tree())
    g = Gcs(ap)
    g.set_params(FENCE_ENABLE=1)  # FENCE_STATUS streams only while a fence is enabled
    for s in STREAMS:
        if s.rate_hz > 0:
            g.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, s.msg_id, 50000)
    g.guided_takeoff(5.0)
    g.inbox.clear()
    g.run(1.0)
    got = {m.get_msgId() for m in g.inbox}
    assert {s.msg_id for s in STREAMS if s.rate_hz > 0} <= got
    named = {m.name for m in g.inbox if m.get_type() == "NAMED_VALUE_FLOAT"}
    assert {"S_z", "U_z", "dhat_az", "d_az"} <= named
    dbg = g.last("DEBUG_FLOAT_ARRAY")
    assert dbg.name == "mavhexa" and all(math.isfinite(x) for x in dbg.data)
    gpi = g.last("GLOBAL_POSITION_INT")
    assert abs(gpi.relative_alt - 5000) < 300
    assert g.last("EXTENDED_SYS_STATE").landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    servo = g.last("SERVO_OUTPUT_RAW")
    assert 1300 < servo.servo1_raw < 1900 and servo.servo7_raw == 0


def test_wrong_target_system_is_ignored(gcs):
    replies = gcs.send(gcs.tx.command_long_encode(42, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    assert replies == [] and not gcs.ap.modes.armed
    assert gcs.ap.counters["wrong_target"] == 1
    replies = gcs.send(gcs.tx.command_long_encode(1, 77, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    assert replies == []
    # broadcast (0) is for us
    assert gcs.command_int(mavlink.MAV_CMD_REQUEST_MESSAGE, 0, mavlink.MAVLINK_MSG_ID_HOME_POSITION).result == 0


def test_dronekit_streams_ekf_rc_imu_and_baro(gcs):
    """What DroneKit reads: EKF_STATUS_REPORT (is_armable), RC_CHANNELS, RAW_IMU, SCALED_PRESSURE."""
    msgs = gcs.run(2.0)
    ekf = [m for m in msgs if m.get_type() == "EKF_STATUS_REPORT"]
    assert ekf and ekf[-1].flags & mavlink.EKF_PRED_POS_HORIZ_ABS and ekf[-1].flags & mavlink.EKF_POS_HORIZ_ABS
    assert not ekf[-1].flags & mavlink.EKF_CONST_POS_MODE and ekf[-1].pos_horiz_variance < 0.5
    rc = [m for m in msgs if m.get_type() == "RC_CHANNELS"][-1]
    assert (rc.chancount, rc.chan1_raw, rc.chan3_raw, rc.chan18_raw) == (18, 1500, 1000, 1500)
    imu = [m for m in msgs if m.get_type() == "RAW_IMU"][-1]
    assert abs(imu.zacc + 1000) <= 2 and abs(imu.xacc) <= 2 and abs(imu.xgyro) <= 1  # at rest: -1 g
    assert math.isclose(math.sqrt(imu.xmag ** 2 + imu.ymag ** 2 + imu.zmag ** 2), 578, abs_tol=3)
    baro = [m for m in msgs if m.get_type() == "SCALED_PRESSURE"][-1]
    assert abs(baro.press_abs - 944.5) < 1.0 and abs(baro.temperature - 1120) < 10  # ISA at 584 m
    gcs.guided_takeoff(10.0)
    baro = [m for m in gcs.run(1.0) if m.get_type() == "SCALED_PRESSURE"][-1]
    assert abs(baro.press_abs - 943.4) < 1.0  # about 0.11 hPa per metre


def test_rc_channels_show_overrides_until_they_lapse(gcs):
    gcs.send(gcs.tx.rc_channels_override_encode(1, 1, 1600, 1400, 1500, 65535, 1900, 0, 0, 0,
                                                1234, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    rc = [m for m in gcs.run(0.3) if m.get_type() == "RC_CHANNELS"][-1]
    assert (rc.chan1_raw, rc.chan2_raw, rc.chan3_raw, rc.chan4_raw, rc.chan5_raw, rc.chan9_raw) == \
        (1600, 1400, 1500, 1500, 1900, 1234)
    gcs.send(gcs.tx.rc_channels_override_encode(1, 1, 0, 65535, 65535, 65535, 65535, 65535, 65535,
                                                65535, 65534, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    rc = [m for m in gcs.run(0.3) if m.get_type() == "RC_CHANNELS"][-1]
    assert (rc.chan1_raw, rc.chan2_raw, rc.chan9_raw) == (1500, 1400, 1500)  # released, kept, released
    rc = [m for m in gcs.run(3.0) if m.get_type() == "RC_CHANNELS"][-1]
    assert rc.chan2_raw == 1500 and rc.chan5_raw == 1500  # RC_OVERRIDE_TIME (3 s) passed
    gcs.send(gcs.tx.manual_control_encode(1, 1000, -500, 1000, 250, 0))  # as ArduPilot maps it
    rc = [m for m in gcs.run(0.5) if m.get_type() == "RC_CHANNELS"][-1]
    assert (rc.chan1_raw, rc.chan2_raw, rc.chan3_raw, rc.chan4_raw) == (1250, 1000, 2000, 1625)


def test_arducopter_version_and_banner(gcs):
    """AUTOPILOT_VERSION claims the ArduCopter release the vehicle follows; the banner goes to
    each new peer, on DO_SEND_BANNER and after a reboot, as ArduPilot sends it."""
    from mavhexa import __version__
    assert gcs.run(0.1) and gcs.texts()[:2] == [f"ArduCopter V4.6.0 (mavhexa {__version__})", "Frame: HEXA/PLUS"]
    replies = gcs.send(gcs.tx.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                  mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))
    v = replies[1]
    assert v.flight_sw_version == (4 << 24) | (6 << 16) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL
    assert bytes(v.flight_custom_version).rstrip(b"\0").decode() == __version__
    banner = gcs.send(gcs.tx.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SEND_BANNER, 0, 0, 0, 0, 0, 0, 0, 0))
    assert [m.get_type() for m in banner] == ["COMMAND_ACK", "STATUSTEXT", "STATUSTEXT"]
    other = Gcs(gcs.ap, peer="second")
    assert other.run(0.1) and other.texts()[:2] == gcs.texts()[:2]
    assert gcs.texts().count("Frame: HEXA/PLUS") == 2  # at connect and on request; not for the second peer


def test_the_log_list_is_empty_and_answered_as_ardupilot_does(gcs):
    [entry] = gcs.send(gcs.tx.log_request_list_encode(1, 1, 0, 0xFFFF))
    assert entry.get_type() == "LOG_ENTRY" and (entry.num_logs, entry.last_log_num) == (0, 0)
    [data] = gcs.send(gcs.tx.log_request_data_encode(1, 1, 1, 0, 90))
    assert data.get_type() == "LOG_DATA" and data.count == 0
    assert gcs.send(gcs.tx.log_erase_encode(1, 1)) == [] and gcs.send(gcs.tx.log_request_end_encode(1, 1)) == []


def test_request_message_gets_the_attitude_of_now(gcs):
    """Between two streamed ATTITUDEs a REQUEST_MESSAGE is answered with the attitude as it is
    at that tick, not the last one streamed."""
    gcs.guided_takeoff(5.0)
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b100111111000,
                                                          0, 0, -5, 0, 0, 0, 0, 0, 0, 3.0, 0))
    gcs.run(0.5)
    gcs.inbox.clear()
    gcs.run(0.2, until=lambda ap: gcs.last("ATTITUDE") is not None)
    streamed = gcs.last("ATTITUDE")
    gcs.run(0.03)  # less than the 15 Hz period: no new ATTITUDE
    assert gcs.last("ATTITUDE") is streamed
    gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_ATTITUDE)
    now = gcs.last("ATTITUDE")
    assert now.time_boot_ms == int(gcs.ap.time_s * 1000)
    assert now.yaw == pytest.approx(gcs.ap.yaw_rad(), abs=1e-6) and now.yaw != streamed.yaw
