"""Failsafes and faults in simulation time, end to end (lockstep, and one process at speed-up
50). What tests/autopilot/test_failsafe.py already checks (when GCS loss, fence and battery
trigger) is not repeated: these follow each scenario to its end."""

from __future__ import annotations

import pytest

from ground_tools.robustness import failsafes as fs
from mavhexa.testing import LockstepSim


@pytest.mark.parametrize("enable", [1, 5, 0], ids=["RTL", "LAND", "none"])
def test_gcs_loss_action_runs_to_the_end(enable):
    r = fs.gcs_loss(enable)
    assert r["ok"], r
    if enable:
        assert r["landed_disarmed"] and r["landing_error_m"] < 1.5
    else:
        assert r["mode"] == "GUIDED" and r["action_after_s"] is None


def test_gcs_loss_at_speedup_50_in_a_process(tmp_path):
    r = fs.gcs_loss_process(speedup=50.0, workdir=str(tmp_path))
    assert r["ok"] and r["mode"] == "RTL", r
    # simulated seconds; the vehicle's clock comes from ATTITUDE (15 Hz) and 1 ms of wall
    # latency is 0.05 s here, hence the margin
    assert r["timeout_s"] - 0.5 <= r["action_after_s"] <= r["timeout_s"] + 2.0, r


@pytest.mark.parametrize("index", range(6), ids=lambda i: f"motor{i + 1}")
def test_one_rotor_failed_in_flight_holds_the_hover_and_lands(index):
    r = fs.rotor_failure(index)
    assert r["ok"], r
    assert r["touchdown_m_s"] < 2.0 and r["final_tilt_deg"] < 5.0


@pytest.mark.parametrize("pair", fs.OPPOSITE_PAIRS, ids=lambda p: f"motors{p[0] + 1}+{p[1] + 1}")
def test_two_opposite_rotors_failed_a_controlled_descent(pair):
    r = fs.two_rotors(pair)
    assert r["outcome"] == "controlled descent and landing", r
    assert r["drift_m"] < 1.0 and r["control_lost_s"] is None


def test_two_adjacent_rotors_failed_it_falls_and_the_crash_check_disarms():
    r = fs.two_rotors(fs.ADJACENT_PAIR)
    assert r["ok"] and r["control_lost_s"] is not None and r["crash_s"] is not None, r


def test_a_gust_beyond_the_design_bound_is_reported_and_recovered_from():
    r = fs.gust((400.0, 0.0, 0.0), 1.0)
    assert r["ok"] and r["max_dev_m"] > 50.0, r
    assert r["told_gcs_s"] < 2.0  # the GCS hears it cannot hold within 2 s of the gust
    assert r["recovered_after_s"] is not None and r["regained_s"] is not None


@pytest.mark.parametrize("kind", ["fast_land", "free_fall"])
def test_ground_contact_at_speed_ends_landed_and_disarmed(kind):
    r = fs.ground_contact(kind)
    assert r["ok"] and r["finite"] and r["touchdown_m_s"] > 5.0 and r["crash_detected"], r


def test_a_busy_flight_in_turbulence_never_reports_lost_control():
    """The control checks must not cry wolf: take off, fly 120 m out and up, yaw, come back
    by RTL and land, in 8 m/s of wind with turbulence."""
    sim = LockstepSim(params={"SIM_WIND_SPD": 8.0, "SIM_WIND_TURB": 3.0}, seed=2)
    mav = sim.mav
    mav.command_long_send(1, 1, 176, 0, 1, 4, 0, 0, 0, 0, 0)
    mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    mav.command_long_send(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, 10)
    f = fs.fly(sim, 10.0)
    mav.set_position_target_local_ned_send(0, 1, 1, 1, 0b100111111000, 100, 60, -30, 0, 0, 0, 0, 0, 0, 2.0, 0)
    fs.fly(sim, 30.0, flight=f)
    mav.command_long_send(1, 1, 20, 0, 0, 0, 0, 0, 0, 0, 0)
    fs.fly(sim, 120.0, until=fs.disarmed, flight=f)
    assert fs.disarmed(sim) and f.finite and f.max_dist_m((0.0, 0.0, 0.0)) > 100.0
    assert not [t for _, t in f.texts if t.startswith(("Control", "Crash"))], f.texts
