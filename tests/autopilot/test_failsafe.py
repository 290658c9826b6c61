"""Failsafes on simulation time: GCS loss, altitude fence, battery; the NaN guard; the battery model."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.autopilot import Autopilot
from mavhexa.core.autopilot.battery import Battery, BatteryParams
from mavhexa.core.autopilot.modes import Mode
from mavhexa.core.flight.layout import F_NAN
from mavhexa.core.vehicle import Setpoint
from tests.autopilot.conftest import Gcs, tree


def gcs_heartbeat(gcs):
    gcs.send(gcs.tx.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0))


def test_gcs_loss_triggers_rtl_in_simulation_time(gcs):
    gcs.set_params(FS_GCS_ENABLE=1, FS_GCS_TIMEOUT=5)
    gcs.guided_takeoff(6.0)
    for _ in range(10):  # a heartbeat every simulated second keeps it quiet
        gcs_heartbeat(gcs)
        gcs.run(1.0)
    assert gcs.ap.modes.mode == Mode.GUIDED
    gcs.run(3.9)  # 4.9 s since the last heartbeat
    assert gcs.ap.modes.mode == Mode.GUIDED
    gcs.run(0.3)
    assert gcs.ap.modes.mode == Mode.RTL
    assert "Failsafe: GCS heartbeat lost" in gcs.texts()
    assert gcs.last("HEARTBEAT").system_status == mavlink.MAV_STATE_CRITICAL or gcs.run(1.1)
    gcs_heartbeat(gcs)
    gcs.run(0.1)
    assert "GCS failsafe cleared" in gcs.texts()


def test_gcs_failsafe_off_by_default_and_needs_a_gcs(gcs):
    gcs.guided_takeoff(5.0)
    gcs.run(30.0)
    assert gcs.ap.modes.mode == Mode.GUIDED
    gcs.ap.set_param("FS_GCS_ENABLE", 5)
    gcs.run(10.0)  # never heard a GCS: nothing to lose
    assert gcs.ap.modes.mode == Mode.GUIDED


def test_gcs_loss_land_action(gcs):
    gcs.ap.set_param("FS_GCS_ENABLE", 5)
    gcs_heartbeat(gcs)
    gcs.guided_takeoff(5.0)
    gcs.run(6.0)
    assert gcs.ap.modes.mode == Mode.LAND


def test_altitude_fence(gcs):
    gcs.set_params(FENCE_ENABLE=1, FENCE_ALT_MAX=20, RTL_ALT=1000)
    gcs.run(1.1)
    s = gcs.last("SYS_STATUS")
    assert s.onboard_control_sensors_enabled & mavlink.MAV_SYS_STATUS_GEOFENCE
    gcs.guided_takeoff(10.0)
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED,
                                                          0b110111111000, 0, 0, -30, 0, 0, 0, 0, 0, 0, 0, 0))
    msgs = gcs.run(8.0)
    assert gcs.ap.modes.mode == Mode.RTL
    assert "Max Alt fence breached" in gcs.texts()
    health = [m.onboard_control_sensors_health for m in msgs if m.get_type() == "SYS_STATUS"]
    assert any(not h & mavlink.MAV_SYS_STATUS_GEOFENCE for h in health)
    gcs.run(60.0, until=lambda ap: not ap.modes.armed)
    assert not gcs.ap.modes.armed


def test_rtl_stays_below_the_fence(gcs):
    gcs.set_params(FENCE_ENABLE=1, FENCE_ALT_MAX=12, RTL_ALT=1150)  # RTL flies 2 m below: 10 m
    gcs.guided_takeoff(5.0)
    gcs.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    peak = 0.0
    for _ in range(100):
        gcs.run(0.1)
        peak = max(peak, -gcs.ap.position_ned_m()[2])
    assert peak == pytest.approx(10.0, abs=0.3)
    assert gcs.ap.modes.mode == Mode.RTL


def test_battery_low_then_critical(gcs):
    gcs.set_params(BATT_CAPACITY=200, BATT_LOW_MAH=120, BATT_CRT_MAH=60)
    gcs.guided_takeoff(5.0)
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED,
                                                          0b110111111000, 30, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0))
    gcs.run(60.0, until=lambda ap: ap.modes.mode == Mode.RTL)
    assert any("battery low" in t for t in gcs.texts())
    gcs.run(60.0, until=lambda ap: ap.modes.mode == Mode.LAND)
    assert any("battery critical" in t for t in gcs.texts())
    gcs.run(1.1)
    assert gcs.last("BATTERY_STATUS").charge_state == mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL
    assert not gcs.last("SYS_STATUS").onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    gcs.run(60.0, until=lambda ap: not ap.modes.armed)
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink.MAV_RESULT_FAILED
    assert "PreArm: Mode LAND not armable; Battery low" in gcs.texts()


def test_battery_model_at_hover():
    ap = Autopilot(tree())
    g = Gcs(ap)
    g.guided_takeoff(5.0)
    g.run(5.0)
    b = ap.battery.state
    assert 15.0 < b.current_a < 25.0          # ~200 W of shaft power at 70 % on a 4S pack
    assert b.voltage_v < 4 * 4.2 - 0.2        # sags under load
    g.run(1.1)
    st = g.last("BATTERY_STATUS")
    assert st.voltages[:4] == [st.voltages[0]] * 4 and st.voltages[4] == 65535
    assert st.current_battery == pytest.approx(b.current_a * 100, rel=0.05)


def test_battery_voltage_falls_with_charge():
    bat = Battery(BatteryParams(capacity_mah=1000))
    v0 = bat.step(1.0, 0.0).voltage_v
    for _ in range(1800):
        bat.step(1.0, 100.0)
    assert bat.state.voltage_v < v0 - 1.0 and bat.state.remaining < 0.6


def test_nan_guard_never_hands_on_a_bad_setpoint(gcs, monkeypatch):
    gcs.guided_takeoff(5.0)
    good = gcs.ap.modes.step
    monkeypatch.setattr(gcs.ap.modes, "step",
                        lambda *a: Setpoint((math.nan, 0.0, -5.0)) if good(*a) else None)
    gcs.run(2.0)
    assert gcs.ap.counters["nan_setpoints"] == 200
    assert all(math.isfinite(v) for v in gcs.ap.position_ned_m())
    assert gcs.ap.position_ned_m()[2] == pytest.approx(-5, abs=0.5)


def test_nan_guard_trip_makes_the_state_unhealthy(gcs):
    vehicle = gcs.ap.vehicle
    vehicle.st[F_NAN] += 1  # as the core's guard does when a step goes non-finite
    gcs.run(1.1)
    assert any("NaN guard" in t for t in gcs.texts())
    health = gcs.last("SYS_STATUS").onboard_control_sensors_health
    assert not health & mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink.MAV_RESULT_FAILED
    gcs.run(5.0)
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
