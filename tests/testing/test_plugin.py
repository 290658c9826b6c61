"""The pytest plugin's fixtures, used exactly as a user would use them."""

import math

import pytest
from pymavlink import mavutil

from ground_tools.common import arm_and_takeoff, goto_local, land_and_disarm
from mavhexa.testing import altitude_within, assert_holds, wait_message

M = mavutil.mavlink


def fly_to_10m_and_step(conn):
    """A user's mission script: take off to 10 m, step to 14 m and 90 deg, hold."""
    arm_and_takeoff(conn, 10.0)
    goto_local(conn, 0.0, 0.0, 14.0, math.radians(90))
    altitude_within(conn, 14.0, 0.1, duration_s=5.0, timeout_s=30.0)
    assert_holds(conn, "ATTITUDE", lambda m: abs(m.yaw - math.pi / 2) < math.radians(2), 3.0,
                 what="yaw 90 deg")


@pytest.mark.mavhexa(speedup=20, params={"SIM_WIND_SPD": 3.0})
def test_vehicle_process_fixture_flies_a_pymavlink_script(mavhexa_vehicle):
    conn = mavhexa_vehicle.conn
    fly_to_10m_and_step(conn)
    land_and_disarm(conn)
    assert mavhexa_vehicle.proc.poll() is None


def test_lockstep_fixture_flies_the_same_script_deterministically(mavhexa_sim):
    sim = mavhexa_sim
    fly_to_10m_and_step(sim)
    # the truth is right there, in-process
    truth = sim.vehicle.signals().kin
    assert truth.pos_ned_m[2] == pytest.approx(-14.0, abs=0.1)
    assert sim.time_s < 60.0


@pytest.mark.mavhexa(params={"SIM_DIST_FE": 6.0}, seed=2)
def test_lockstep_marker_sets_parameters(mavhexa_sim):
    sim = mavhexa_sim
    sim.mav.param_request_read_send(1, 0, b"SIM_DIST_FE", -1)
    value = wait_message(sim, "PARAM_VALUE", lambda m: m.param_id == "SIM_DIST_FE", timeout_s=2.0)
    assert value.param_value == 6.0


def test_lockstep_is_deterministic():
    from mavhexa.testing import LockstepSim

    def run():
        sim = LockstepSim(config={"environment": {"turbulence_w20_m_s": 4.0, "wind_speed_m_s": 5.0}}, seed=9)
        arm_and_takeoff(sim, 5.0)
        sim.advance(3.0)
        return sim.vehicle.signals().kin

    assert run() == run()


def test_wait_timeout_is_in_vehicle_time(mavhexa_sim):
    with pytest.raises(TimeoutError, match="3 s of vehicle time"):
        wait_message(mavhexa_sim, "COMMAND_ACK", timeout_s=3.0)
    assert mavhexa_sim.time_s == pytest.approx(3.0, abs=0.1)


@pytest.mark.mavhexa(trusted=True)
def test_a_trusted_lockstep_link_may_set_up_signing(mavhexa_sim):
    mavhexa_sim.mav.setup_signing_send(1, 1, list(range(1, 33)), 1000)
    text = mavhexa_sim.recv_match(type="STATUSTEXT", blocking=True, timeout=1.0)
    assert text.text == "Signing key set" and mavhexa_sim.autopilot.signing.active
