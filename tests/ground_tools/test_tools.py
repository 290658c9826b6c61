"""Every ground tool: --help, a clear error with no vehicle, and the report against the truth."""

import math
import socket
import subprocess
import sys

import numpy as np
import pytest

from ground_tools import report
from ground_tools.common import arm_and_takeoff, goto_local
from ground_tools.paper_scenario import step_metrics
from mavhexa.testing import LockstepSim

TOOLS = ["hover", "steps", "mission", "disturb", "record", "report", "paper_scenario", "bench"]
NEEDS_VEHICLE = {"hover": [], "steps": [], "disturb": ["--wind-speed", "3"], "record": ["--out", "x.tlog"],
                 "mission": ["m.plan"]}


def run_tool(name, *args, cwd=None, timeout=60):
    return subprocess.run([sys.executable, "-m", f"ground_tools.{name}", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd)


@pytest.mark.parametrize("name", TOOLS)
def test_help(name):
    proc = run_tool(name, "--help")
    assert proc.returncode == 0 and "usage: python -m ground_tools." in proc.stdout


@pytest.mark.parametrize("name", sorted(NEEDS_VEHICLE))
def test_clear_error_when_no_vehicle_answers(name, tmp_path):
    if name == "mission":
        (tmp_path / "m.plan").write_text('{"mission": {"items": []}}')
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    url = f"udpin:127.0.0.1:{port}"
    proc = run_tool(name, *NEEDS_VEHICLE[name], "--connect", url, "--timeout", "1", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1] == f"error: no vehicle heartbeat on {url!r} within 1 s"


def test_report_of_a_missing_or_empty_log(tmp_path):
    proc = run_tool("report", str(tmp_path / "none.tlog"), "--out", str(tmp_path))
    assert proc.returncode == 2 and "none.tlog" in proc.stderr
    (tmp_path / "empty.tlog").write_bytes(b"")
    proc = run_tool("report", str(tmp_path / "empty.tlog"), "--out", str(tmp_path))
    assert proc.returncode == 2 and "no vehicle position" in proc.stderr


def test_report_agrees_with_the_in_process_truth(tmp_path):
    """Fly steps in lockstep under an oscillating vertical force and turbulence, log the
    telemetry; the report from the tlog and the same metrics from the vehicle's own every-tick
    truth agree."""
    tlog = tmp_path / "flight.tlog"
    env = {"wind_speed_m_s": 5.0, "turbulence_w20_m_s": 4.0,
           "disturbances": [{"kind": "sine", "vector_ned": [0.0, 0.0, 3.0], "freq_hz": 0.7}]}
    # on the truth, so that the telemetry is the truth the test records
    sim = LockstepSim(config={"environment": env, "sensors": {"navigation": "truth"}}, seed=3, tlog=tlog)
    arm_and_takeoff(sim, 10.0)
    sim.advance(8.0)
    truth_t, truth_alt = [], []
    for alt, yaw in ((14.0, 60.0), (12.0, 0.0)):
        goto_local(sim, 0.0, 0.0, alt, math.radians(yaw))
        t0 = sim.time_s
        while sim.time_s < t0 + 15.0:
            sim.step()
            truth_t.append(sim.time_s)
            truth_alt.append(-sim.vehicle.kin.pos_ned_m[2])
            if abs(sim.time_s - t0 - round(sim.time_s - t0)) < 1e-9:
                goto_local(sim, 0.0, 0.0, alt, math.radians(yaw))  # re-sent, as scripts do
    sim.close()
    t, alt = np.array(truth_t), np.array(truth_alt)
    starts = (t[0], t[0] + 15.0)
    m = report.metrics(report.read_tlog(tlog))
    assert len(m["steps"]) == 2
    for got, t0, (y0, y1) in zip(m["steps"], starts, ((10.0, 14.0), (14.0, 12.0))):
        want = step_metrics(t, alt, t0, t0 + 15.0, y0, y1)
        assert got["rise_s"] == pytest.approx(want["rise_s"], abs=0.15)  # telemetry at 10 Hz
        assert got["settling_s"] == pytest.approx(want["settling_s"], abs=0.35)
        assert got["overshoot_pct"] == pytest.approx(want["overshoot_pct"], abs=0.5)
    hold = np.zeros(t.shape, bool)
    for t0 in starts:
        hold |= (t > t0 + 15.0 - 5.0) & (t < t0 + 15.0 - 0.5)
    target = np.where(t < starts[1], 14.0, 12.0)
    truth_rms = float(np.sqrt(np.mean((alt - target)[hold] ** 2)))
    assert truth_rms > 0.002  # the disturbance is felt
    assert m["alt_rms_m"] == pytest.approx(truth_rms, rel=0.25)


@pytest.mark.mavhexa(speedup=10)
def test_disturb_sets_parameters_on_a_running_vehicle(mavhexa_vehicle):
    proc = run_tool("disturb", "--connect", mavhexa_vehicle.api_url, "--wind-speed", "6",
                    "--force", "1,2,3", "--set", "SIM_WIND_DIR=1000", timeout=60)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert "SIM_WIND_SPD = 6" in lines and "SIM_DIST_FE = 2" in lines
    assert "SIM_WIND_DIR = 0  (refused: kept)" in lines


@pytest.mark.mavhexa(speedup=10)
def test_record_writes_a_tlog_that_report_reads(mavhexa_vehicle, tmp_path):
    tlog = tmp_path / "rec.tlog"
    proc = run_tool("record", "--connect", mavhexa_vehicle.api_url, "--out", str(tlog),
                    "--seconds", "5", timeout=60)
    assert proc.returncode == 0, proc.stderr
    flight = report.read_tlog(tlog)
    t = np.asarray(flight.att.t)
    assert 3.0 <= t[-1] - t[0] <= 6.0  # about 5 s of vehicle time, at 10x in half a second
    assert len(flight.pos.t) > 20
