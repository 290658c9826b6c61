"""COMMAND_LONG / COMMAND_INT: ACKs, arming, modes, takeoff, land, RTL, and the rest."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.autopilot import Autopilot
from mavhexa.core.autopilot.modes import Mode
from tests.autopilot.conftest import Gcs, tree

A, D, F, U = (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_FAILED,
              mavlink.MAV_RESULT_UNSUPPORTED)
ARM, MODE, TAKEOFF = (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_DO_SET_MODE,
                      mavlink.MAV_CMD_NAV_TAKEOFF)


def alt(ap):
    return -ap.position_ned_m()[2]


def test_unknown_command_is_unsupported(gcs):
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_SERVO, 1, 1500)
    assert ack.command == mavlink.MAV_CMD_DO_SET_SERVO and ack.result == U
    assert ack.target_system == 255 and ack.target_component == 190
    assert gcs.command_int(31999, 0).result == U


def test_arm_is_idempotent_and_disarm_in_air_needs_force(gcs):
    assert gcs.command(ARM, 1).result == A
    assert gcs.command(ARM, 1).result == A  # a repeat: harmless
    assert gcs.ap.modes.armed
    gcs.command(MODE, 1, Mode.GUIDED)
    gcs.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 5)
    gcs.run(4.0)
    assert alt(gcs.ap) > 2.0
    assert gcs.command(ARM, 0).result == F
    assert gcs.ap.modes.armed and any("Disarm refused" in t for t in gcs.texts())
    assert gcs.command(ARM, 0, 21196).result == A
    assert not gcs.ap.modes.armed


def test_prearm_refusal_and_force(gcs):
    gcs.command(MODE, 1, Mode.LAND)
    ack = gcs.command(ARM, 1)
    assert ack.result == F and "PreArm: Mode LAND not armable" in gcs.texts()
    gcs.command(MODE, 1, Mode.LOITER)
    gcs.ap.set_param("SIM_MASS", 60.0)  # thrust/weight below 1.2
    assert gcs.command(ARM, 1).result == F
    assert any("Thrust/weight" in t for t in gcs.texts())
    assert gcs.command(ARM, 1, 2989).result == A  # forced
    gcs.command(ARM, 0)
    gcs.ap.set_param("ARMING_CHECK", 0)
    assert gcs.command(ARM, 1).result == A


def test_modes_unknown_repeated_and_set_mode_message(gcs):
    ack = gcs.command(MODE, 1, 13)  # SPORT
    assert ack.result == D and "Mode 13 not supported" in gcs.texts()
    assert gcs.command(MODE, 1, 99).result == D
    assert gcs.command(MODE, 0, Mode.GUIDED).result == D  # base mode without CUSTOM_MODE_ENABLED
    for _ in range(3):
        assert gcs.command(MODE, 1, Mode.GUIDED).result == A
    replies = gcs.send(gcs.tx.set_mode_encode(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, Mode.POSHOLD))
    assert replies[0].get_type() == "COMMAND_ACK" and replies[0].command == MODE and replies[0].result == A
    assert gcs.ap.modes.mode == Mode.POSHOLD
    assert gcs.command(mavlink.MAV_CMD_DO_SET_STANDARD_MODE, 1).result == A  # POSITION_HOLD
    assert gcs.ap.modes.mode == Mode.LOITER


def test_mode_change_is_announced_at_once(gcs):
    gcs.run(0.5)
    gcs.command(MODE, 1, Mode.GUIDED)
    msgs = gcs.run(0.02)
    assert [m.custom_mode for m in msgs if m.get_type() == "HEARTBEAT"] == [Mode.GUIDED]


def test_takeoff_rules(gcs):
    assert gcs.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == F  # disarmed
    gcs.command(MODE, 1, Mode.GUIDED)
    gcs.command(ARM, 1)
    assert gcs.command(TAKEOFF, 0, 0, 0, 0, 0, 0, math.nan).result == D
    assert gcs.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == A
    gcs.run(1.0)
    assert gcs.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 10, confirmation=1).result == A  # retried: harmless
    gcs.run(15.0, until=lambda ap: not ap.modes.takeoff_active)
    assert abs(alt(gcs.ap) - 10) < 0.5 and "Takeoff complete" in gcs.texts()
    assert gcs.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == F  # already flying


def test_takeoff_landed_state_sequence(gcs):
    states = []
    gcs.command(MODE, 1, Mode.GUIDED)
    gcs.command(ARM, 1)
    gcs.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 3)
    for _ in range(80):
        gcs.run(0.5)
        states.append(gcs.ap.modes.landed_state())
        if len(states) == 20:
            gcs.command(mavlink.MAV_CMD_NAV_LAND)
    names = [s for i, s in enumerate(states) if i == 0 or states[i - 1] != s]
    assert names == [mavlink.MAV_LANDED_STATE_TAKEOFF, mavlink.MAV_LANDED_STATE_IN_AIR,
                     mavlink.MAV_LANDED_STATE_LANDING, mavlink.MAV_LANDED_STATE_ON_GROUND]
    assert not gcs.ap.modes.armed and "Landed" in gcs.texts()


def test_land_and_auto_disarm(gcs):
    gcs.guided_takeoff(12.0)
    assert gcs.command(mavlink.MAV_CMD_NAV_LAND).result == A
    t0 = gcs.ap.time_s
    gcs.run(60.0, until=lambda ap: not ap.modes.armed)
    dt = gcs.ap.time_s - t0
    # 2 m at the guidance's 1.5 m/s, then 10 m at LAND_SPEED 0.5 m/s, then touchdown detection
    assert 20.0 < dt < 30.0, dt
    assert alt(gcs.ap) < 0.05 and gcs.ap.modes.mode == Mode.LAND


def test_rtl_climbs_returns_lands(gcs):
    gcs.ap.set_param("RTL_ALT", 1500)
    gcs.guided_takeoff(5.0)
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0xFF8,
                                                          20, 10, -5, 0, 0, 0, 0, 0, 0, 0, 0))
    gcs.run(15.0)
    assert math.dist(gcs.ap.position_ned_m()[:2], (20, 10)) < 1.0
    assert gcs.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == A
    peak = 0.0
    for _ in range(120):
        gcs.run(0.5)
        peak = max(peak, alt(gcs.ap))
        if not gcs.ap.modes.armed:
            break
    assert 14.5 < peak < 15.6
    assert math.dist(gcs.ap.position_ned_m()[:2], (0, 0)) < 1.0
    assert not gcs.ap.modes.armed


def test_condition_yaw(gcs):
    assert gcs.command(mavlink.MAV_CMD_CONDITION_YAW, 90, 0, 1, 0).result == F  # not flying
    gcs.guided_takeoff(5.0)
    assert gcs.command(mavlink.MAV_CMD_CONDITION_YAW, 90, 30, 1, 0).result == A
    gcs.run(5.0)
    assert abs(gcs.ap.yaw_rad() - math.pi / 2) < 0.02
    assert gcs.command(mavlink.MAV_CMD_CONDITION_YAW, 45, 30, -1, 1).result == A  # 45 deg CCW
    gcs.run(5.0)
    assert abs(gcs.ap.yaw_rad() - math.pi / 4) < 0.02
    assert gcs.command(mavlink.MAV_CMD_CONDITION_YAW, 400, 0, 1, 0).result == D


def test_change_speed_sets_the_guidance_limit(gcs):
    gcs.guided_takeoff(5.0)
    assert gcs.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 2.0, -1).result == A
    values = [m for m in gcs.inbox if m.get_type() == "PARAM_VALUE" and m.param_id == "GDN_SPD_XY"]
    assert values and values[-1].param_value == 2.0
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0xFF8,
                                                          50, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0))
    speeds = []
    for _ in range(10):
        gcs.run(1.0)
        speeds.append(math.hypot(*gcs.ap.signals().kin.vel_ned_m_s[:2]))
    assert max(speeds) < 2.1 and max(speeds) > 1.9
    assert gcs.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 500.0).result == D
    assert gcs.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 7, 5.0).result == D


def test_reposition_global_int(gcs):
    ap = gcs.ap
    gcs.guided_takeoff(5.0)
    gcs.command(MODE, 1, Mode.LOITER)
    lat, lon, _ = ap.geodetic((30.0, -20.0, 0.0))
    ack = gcs.command_int(mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_FRAME_GLOBAL_INT, -1,
                          mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan,
                          round(lat * 1e7), round(lon * 1e7), ap.origin[2] + 8.0)
    assert ack.result == A and ap.modes.mode == Mode.GUIDED
    gcs.run(25.0)
    pos = ap.position_ned_m()
    assert math.dist(pos, (30.0, -20.0, -8.0)) < 0.5
    ack = gcs.command_int(mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_FRAME_LOCAL_NED, -1, 1, 0, 0, 0, 0, 5)
    assert ack.result in (D, getattr(mavlink, "MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME", D))


def test_reposition_needs_flight_or_guided(gcs):
    assert gcs.command(mavlink.MAV_CMD_DO_REPOSITION, -1, 0, 0, 0, -35.36, 149.16, 10).result == F
    gcs.guided_takeoff(5.0)
    gcs.command(MODE, 1, Mode.LOITER)
    assert gcs.command(mavlink.MAV_CMD_DO_REPOSITION, -1, 0, 0, 0, -35.36, 149.16, 10).result == F


def test_set_home_and_rtl_goes_there(gcs):
    ap = gcs.ap
    gcs.guided_takeoff(5.0)
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0xFF8,
                                                          10, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0))
    gcs.run(10.0)
    assert gcs.command(mavlink.MAV_CMD_DO_SET_HOME, 1).result == A
    home = gcs.run(0.1)
    hp = [m for m in home if m.get_type() == "HOME_POSITION"]
    assert hp and abs(hp[-1].x - 10.0) < 0.3
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0xFF8,
                                                          0, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0))
    gcs.run(10.0)
    gcs.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    gcs.run(60.0, until=lambda a: not a.modes.armed)
    assert math.dist(ap.position_ned_m()[:2], (10.0, 0.0)) < 1.0
    assert gcs.command(mavlink.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, math.nan, 0, 0).result == D


def test_mission_protocol_minimal(gcs):
    """Item 0 is home (ArduPilot): no mission counts 1; fence and rally count 0 (the full
    protocol is in test_missions.py)."""
    replies = gcs.send(gcs.tx.mission_request_list_encode(1, 1, 0))
    assert [(m.get_type(), m.count) for m in replies] == [("MISSION_COUNT", 1)]
    fence = gcs.send(gcs.tx.mission_request_list_encode(1, 1, mavlink.MAV_MISSION_TYPE_FENCE))
    assert fence[0].mission_type == mavlink.MAV_MISSION_TYPE_FENCE and fence[0].count == 0
    ack = gcs.send(gcs.tx.mission_count_encode(1, 1, 0, 0))
    assert ack[0].get_type() == "MISSION_ACK" and ack[0].type == mavlink.MAV_MISSION_ACCEPTED
    req = gcs.send(gcs.tx.mission_count_encode(1, 1, 3, 0))
    assert [(m.get_type(), m.seq) for m in req] == [("MISSION_REQUEST", 0)]


def test_timesync_and_ftp_nak(gcs):
    gcs.run(1.0)
    ts = gcs.send(gcs.tx.timesync_encode(0, 123456))
    assert ts[0].ts1 == 123456 and ts[0].tc1 == pytest.approx(1e9, rel=0.02)
    payload = [0] * 251
    payload[3] = 4  # OpenFileRO
    nak = gcs.send(gcs.tx.file_transfer_protocol_encode(0, 1, 1, payload))
    assert nak[0].get_type() == "FILE_TRANSFER_PROTOCOL" and nak[0].payload[3] == 129


def test_duplicate_command_stream_is_harmless(gcs):
    gcs.guided_takeoff(5.0)
    pos = gcs.ap.modes.target.pos_ned_m[:]
    for _ in range(5):
        assert gcs.command(MODE, 1, Mode.GUIDED, confirmation=1).result == A
        assert gcs.command(ARM, 1).result == A
    assert gcs.ap.modes.target.pos_ned_m == pos


def test_commands_never_crash_on_nan():
    ap = Autopilot(tree())
    g = Gcs(ap)
    for cmd in list(__import__("mavhexa.core.autopilot.commands", fromlist=["TABLE"]).TABLE):
        for value in (math.nan, math.inf, -1e30):
            ack = g.command(cmd, *([value] * 7))
            assert ack.command == cmd
    g.run(1.0)
    assert all(math.isfinite(v) for v in ap.position_ned_m())


def test_live_parameters_and_a_failed_motor_through_the_autopilot():
    ap = Autopilot(tree())
    g = Gcs(ap)
    g.guided_takeoff(8.0)
    g.set_params(SIM_WIND_SPD=5.0, SMC_Z_K=4.0, SIM_MASS=4.2)
    g.send(g.tx.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b100111111000,
                                                      0, 0, -12, 0, 0, 0, 0, 0, 0, math.pi / 2, 0))
    g.run(12.0)
    kin = ap.signals().kin
    assert kin.pos_ned_m[2] == pytest.approx(-12, abs=0.3) and kin.euler_rad[2] == pytest.approx(math.pi / 2, abs=0.05)
    g.set_params(SIM_ENGINE_FAIL=2)  # motor 2 stops; it still lands
    assert ap.vehicle.failed == frozenset({1})
    g.command(mavlink.MAV_CMD_NAV_LAND)
    g.run(60.0, until=lambda a: not a.modes.armed)
    assert not ap.modes.armed
    ap.reset()
    assert ap.time_s == 0.0 and ap.position_ned_m() == (0.0, 0.0, 0.0)


# --------------------------------------------------------------------------- ROI, reboot


def bearing(frm, to):
    return math.atan2(to[1] - frm[1], to[0] - frm[0])


def test_do_set_roi_points_the_nose_in_guided_until_a_yaw_command(gcs):
    ap = gcs.ap
    gcs.guided_takeoff(5.0)
    lat, lon, _ = ap.geodetic((-30.0, 30.0, 0.0))
    # DroneKit's set_roi: DO_SET_ROI with param1 0, the location in param5..7
    assert gcs.command(mavlink.MAV_CMD_DO_SET_ROI, 0, 0, 0, 0, lat, lon, 0).result == A
    gcs.run(5.0)
    assert abs(ap.yaw_rad() - bearing(ap.position_ned_m(), (-30.0, 30.0))) < math.radians(2)
    # flying elsewhere, the nose follows the ROI
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED,
                                                         0b110111111000, 10, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0))
    gcs.run(10.0)
    assert abs(ap.yaw_rad() - bearing(ap.position_ned_m(), (-30.0, 30.0))) < math.radians(2)
    assert gcs.command(mavlink.MAV_CMD_CONDITION_YAW, 90, 0, 0, 0).result == A
    gcs.run(5.0)
    assert ap.modes.roi_ned_m is None and abs(ap.yaw_rad() - math.pi / 2) < math.radians(2)


def test_roi_location_none_and_refusals(gcs):
    ap = gcs.ap
    lat, lon, _ = ap.geodetic((0.0, 50.0, 0.0))
    assert gcs.command(mavlink.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, 0, 0, lat, lon, 10).result == A
    assert ap.modes.roi_ned_m is not None and abs(ap.modes.roi_ned_m[1] - 50.0) < 2.0  # float32 degrees
    assert gcs.command(mavlink.MAV_CMD_DO_SET_ROI_NONE).result == A and ap.modes.roi_ned_m is None
    assert gcs.command(mavlink.MAV_CMD_DO_SET_ROI, 0, 0, 0, 0, lat, lon, 0).result == A
    assert gcs.command(mavlink.MAV_CMD_DO_SET_ROI, 0, 0, 0, 0, 0, 0, 0).result == A  # all zero: none
    assert ap.modes.roi_ned_m is None
    assert gcs.command(mavlink.MAV_CMD_DO_SET_ROI, 2, 0, 0, 0, lat, lon, 0).result == D  # WPINDEX
    assert gcs.command(mavlink.MAV_CMD_DO_SET_ROI, 0, 0, 0, 0, 95.0, lon, 0).result == D
    assert gcs.command(mavlink.MAV_CMD_DO_SET_ROI, 0, 0, 0, 0, math.nan, lon, 0).result == D
    assert gcs.command(MODE, 1, Mode.GUIDED).result == A
    assert gcs.command(mavlink.MAV_CMD_DO_SET_ROI, 0, 0, 0, 0, lat, lon, 0).result == A
    assert gcs.command(MODE, 1, Mode.LOITER).result == A and ap.modes.roi_ned_m is None  # a mode change ends it


def test_reboot_goes_silent_then_starts_afresh_with_the_stored_parameters(gcs):
    ap = gcs.ap
    gcs.set_params(FS_GCS_ENABLE=1)  # as a PARAM_SET would store it? no: set_params does not persist
    assert gcs.send(gcs.tx.param_set_encode(1, 1, b"RTL_ALT", 2500.0, mavlink.MAV_PARAM_TYPE_INT32))
    assert gcs.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 3.0, -1).result == A  # not stored
    gcs.guided_takeoff(3.0)
    assert gcs.command(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1).result == F  # armed
    assert any("disarm first" in t for t in gcs.texts())
    gcs.command(mavlink.MAV_CMD_NAV_LAND)
    gcs.run(30.0, until=lambda a: not a.modes.armed)
    assert gcs.command(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0).result == U
    assert gcs.command(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1).result == A
    silent = gcs.run(1.9)
    assert silent == [] and gcs.send(gcs.tx.command_long_encode(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)) == []
    after = gcs.run(1.0)
    assert any(m.get_type() == "HEARTBEAT" for m in after)
    assert gcs.texts().count("Rebooted: parameters loaded from storage") == 1
    assert ap.time_s < 1.5 and not ap.modes.armed and ap.position_ned_m()[2] == pytest.approx(0.0, abs=0.05)
    s = ap.tree.settings
    assert s.nav.rtl_alt_m == 25.0  # a PARAM_SET is stored
    assert ap.tree.config.guidance.speed_xy_max_m_s != 3.0  # DO_CHANGE_SPEED is not
    assert s.failsafe.gcs_enable == 0  # a change that was not stored is gone


def test_handlers_use_only_the_command_host():
    """Every ``ap.NAME`` the handlers read is a member of CommandHost."""
    import inspect
    import re

    from mavhexa.core.autopilot import commands

    members = set(commands.CommandHost.__annotations__) | {
        n for n, v in vars(commands.CommandHost).items() if callable(v) and not n.startswith("_")}
    used = set(re.findall(r"\bap\.([a-z_]+)", inspect.getsource(commands)))
    assert used and used <= members, used - members
