"""Frames built from a real vehicle's Signals: shapes, units, nulls, encoding (no sockets)."""

import json
import math

import pytest

from mavhexa.core.dashboard import messages
from mavhexa.core.dashboard.simulator import STATUS_KEYS, Simulator
from tests.web.fakesim import YAW_STEP_RAD, FakeSim


@pytest.fixture(scope="module")
def flown():
    """A fake simulator 12 s into its hover (past the yaw step at 10 s), with a gust on."""
    sim = FakeSim()
    for _ in range(int(11.0 * sim.rate_hz)):
        sim.tick()
    sim.command("gust", vector_ned_n=(0.0, 10.0, 0.0), duration_s=2.0)
    for _ in range(int(1.0 * sim.rate_hz)):
        sim.tick()
    return sim


def test_the_fake_is_a_sim_control():
    assert isinstance(FakeSim(), Simulator)


def test_frame_carries_the_flight_in_si_units(flown):
    f = messages.build_frame(flown.signals(), flown.status(), 7, 50.0)
    assert f["type"] == "frame" and f["seq"] == 7 and f["frame_rate_hz"] == 50.0
    assert f["time_s"] == pytest.approx(12.0)
    assert f["pos_ned_m"][2] == pytest.approx(-10.0, abs=0.5)
    assert f["pos_sp_ned_m"] == [0.0, 0.0, -10.0]
    assert f["yaw_sp_rad"] == pytest.approx(YAW_STEP_RAD)
    assert f["att_rad"][2] == pytest.approx(YAW_STEP_RAD, abs=0.05)
    assert f["u_thrust_ned_m_s2"][2] == pytest.approx(-9.8, abs=1.0)  # hover: thrust holds g
    assert len(f["omega_rad_s"]) == len(f["omega_cmd_rad_s"]) == 6
    assert all(400.0 < w < 600.0 for w in f["omega_rad_s"])
    assert f["dist_force_ned_n"][1] > 5.0  # the gust, half-way through its 1 - cos pulse
    assert f["dist_acc_ned_m_s2"][1] == pytest.approx(f["dist_force_ned_n"][1] / 4.0, rel=0.05)
    assert f["dist_acc_est_ned_m_s2"][1] > 0.5 * f["dist_acc_ned_m_s2"][1]
    assert [f[k] for k in STATUS_KEYS] == [flown.status()[k] for k in STATUS_KEYS]
    for key in ("pos_ned_m", "vel_ned_m_s", "att_rad", "u_ang_rad_s2", "surface_pos_m_s",
                "surface_att_rad_s", "wind_ned_m_s", "dist_ang_est_rad_s2"):
        assert len(f[key]) == 3, key


def test_frame_of_a_disarmed_vehicle_has_nulls_not_missing_keys(flown):
    sim = FakeSim()
    sim.vehicle.step(1.0 / sim.rate_hz, None, sim.env)  # setpoint None: disarmed
    f = messages.build_frame(sim.signals(), sim.status(), 1, 50.0)
    armed = messages.build_frame(flown.signals(), flown.status(), 1, 50.0)
    assert f.keys() == armed.keys()
    for key in ("pos_sp_ned_m", "att_sp_rad", "yaw_sp_rad", "u_thrust_ned_m_s2", "u_ang_rad_s2",
                "surface_pos_m_s", "surface_att_rad_s", "dist_acc_est_ned_m_s2", "thrust_n"):
        assert f[key] is None, key
    assert f["mixer_saturated"] is False and f["failed_rotors"] == []


def test_failed_rotor_shows_in_the_frame():
    sim = FakeSim()
    sim.command("fail_rotor", index=3)
    sim.tick()
    f = messages.build_frame(sim.signals(), sim.status(), 1, 50.0)
    assert f["failed_rotors"] == [3] and f["omega_cmd_rad_s"][3] == 0.0


def test_encode_is_compact_json_and_turns_non_finite_into_null(flown):
    text = messages.encode(messages.build_frame(flown.signals(), flown.status(), 1, 50.0))
    assert " " not in text.replace("GUIDED", "") and json.loads(text)["type"] == "frame"
    assert len(text) < 2000
    bad = {"type": "frame", "a": math.nan, "b": [1.0, math.inf], "c": {"d": -math.inf}, "e": "x"}
    assert json.loads(messages.encode(bad)) == {"type": "frame", "a": None, "b": [1.0, None],
                                              "c": {"d": None}, "e": "x"}


def test_status_hello_and_param_messages():
    sim = FakeSim()
    s = messages.status_message(sim.status())
    assert s["type"] == "status" and list(s)[1:] == list(STATUS_KEYS)
    assert messages.status_fields({"mode": "LAND"})["armed"] is None
    assert messages.hello_message(50.0, 2048, 6) == {
        "type": "hello", "protocol": messages.PROTOCOL_VERSION, "frame_rate_hz": 50.0,
        "max_message_bytes": 2048, "rotor_count": 6}
    assert messages.param_message("SIM_WIND_SPD", 3.0) == {"type": "param", "name": "SIM_WIND_SPD",
                                                         "value": 3.0}


def test_fleet_message_is_bounded_for_250_vehicles():
    positions = [(-1234.567891, 987.654321 + i, -100.5 - i / 3) for i in range(250)]
    m = messages.fleet_message(12.3456789, range(1, 251), positions)
    assert m["sysids"] == list(range(1, 251)) and m["time_s"] == 12.345679
    assert m["pos_ned_m"][0] == [-1234.57, 987.65, -100.5]
    assert len(messages.encode(m)) < 10_000


def test_the_status_and_the_frame_name_the_vehicle():
    sim = FakeSim(count=2)
    sim.tick()
    assert messages.status_message(sim.fleet[1].status())["sysid"] == 2
    assert messages.build_frame(sim.signals(), sim.status(), 1, 50.0)["sysid"] == 1
    assert sim.vehicles() == [1, 2] and sim.view(2) is sim.fleet[1] and sim.view(1) is sim
    with pytest.raises(KeyError):
        sim.view(3)
