"""The command line as a contract: startup errors, clean shutdown, tlog, --duration."""

import signal
import socket

import pytest
from pymavlink import mavutil

from tests.integration.conftest import SPEEDUP, VehicleProcess


@pytest.mark.parametrize("args,words", [
    (["--link", "tcp:127.0.0.1:5760"], "unknown scheme"),
    (["--link", "udpout:127.0.0.1"], "port"),
    (["--speedup", "fast"], "--speedup"),
    (["--home", "95,0,0"], "--home"),
    (["--rate", "1"], "rate_hz"),
    (["--config", "/nonexistent/x.toml"], "cannot read config"),
    (["--sysid", "300"], "--sysid"),
    (["--bogus"], "unrecognized"),
])
def test_startup_errors_are_one_line_and_exit_2(args, words):
    rc, err = VehicleProcess(*args).wait(15)
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("mavhexa: error:") and words in lines[0], err


def test_port_in_use_is_a_startup_error():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        rc, err = VehicleProcess("--link", f"udpin:127.0.0.1:{s.getsockname()[1]}").wait(15)
    assert rc == 2 and "cannot open udpin:127.0.0.1" in err and len(err.strip().splitlines()) == 1


def test_bad_config_and_params_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[airframe]\nmass_kg = -1\n")
    rc, err = VehicleProcess("--config", str(bad)).wait(15)
    assert rc == 2 and "mass_kg" in err
    parm = tmp_path / "bad.parm"
    parm.write_text("SIM_MASS 1000\n")
    rc, err = VehicleProcess("--params", str(parm)).wait(15)
    assert rc == 2 and "bad.parm:1: SIM_MASS" in err


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signals_shut_down_cleanly_and_flush_the_tlog(vehicle, client, tmp_path, sig):
    gcs = client()
    log = tmp_path / "flight.tlog"
    v = vehicle("--link", gcs.url, "--speedup", str(SPEEDUP), "--log", str(log))
    gcs.heartbeat()
    gcs.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    gcs.recv("ATTITUDE", cond=lambda a: a.time_boot_ms > 3000)
    rc, err = v.stop(sig)
    assert rc == 0 and "mavhexa: stopped:" in err, err
    tlog = mavutil.mavlink_connection(str(log))
    seen, stamps = set(), []
    while (m := tlog.recv_match()) is not None:
        seen.add((m.get_srcSystem(), m.get_type()))
        stamps.append(m._timestamp)
    tlog.close()
    assert (1, "HEARTBEAT") in seen and (1, "COMMAND_ACK") in seen and (255, "COMMAND_LONG") in seen
    assert stamps == sorted(stamps)
    assert stamps[-1] - stamps[0] > 2.5  # simulation time: 3 s in a fraction of a second


def test_duration_stops_by_itself(vehicle, client):
    gcs = client()
    v = vehicle("--link", gcs.url, "--speedup", "max", "--duration", "20")
    rc, err = v.wait(30)
    assert rc == 0 and "20.0 s simulated" in err
