"""Nothing lost: SIGKILL a vehicle process while it saves parameters and writes its tlog.

- :func:`param_kill`: ``python -m mavhexa --params FILE`` gets a flood of PARAM_SETs (two
  parameters set to the same counter in turn, so every complete save holds a pair (n, n) or
  (n, n-1); the rate is one the vehicle keeps up with, so no PARAM_SET is lost on the way) and
  is SIGKILLed at a random moment, often during a save (its writer thread saves the newest
  values back to back while the flood lasts). The file must then parse line by line, hold
  every parameter, and its pair must come from one complete save. The next start removes the
  temporary file a killed save may leave.
- :func:`tlog_kill`: a flying vehicle is SIGKILLed; its tlog must parse with pymavlink to the
  end, and reach to within a second (simulated) of the newest telemetry a client had received.
"""

from __future__ import annotations

import random
import socket
import tempfile
import time
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.params import ParamRegistry
from mavhexa.core.params import ConfigError
from mavhexa.shell.paramfile import TEMP_SUFFIX, load_file
from mavhexa.testing.process import VehicleProcess

m = mavlink
PAIR = ("SIM_DIST_FN", "SIM_DIST_FE")  # N, range +-1000: counter / 100 fits
SCALE = 100.0
FLOOD_PER_S = 1000.0  # PARAM_SETs per second: about what the vehicle saves, so none is lost


def _flood_param_sets(port: int, seconds: float) -> int:
    """PARAM_SET PAIR[0] = n/100, then PAIR[1] = n/100, n = 1, 2, ...; for ``seconds``."""
    mav = m.MAVLink(None, 255, 190)
    n, end = 0, time.monotonic() + seconds
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        while time.monotonic() < end:
            n += 1
            for name in PAIR:
                msg = mav.param_set_encode(1, 1, name.encode(), n / SCALE, m.MAV_PARAM_TYPE_REAL32)
                s.sendto(msg.pack(mav), ("127.0.0.1", port))
            time.sleep(2.0 / FLOOD_PER_S)
    return n


def check_param_file(path: Path, sent: int) -> list[str]:
    """What is wrong with a parameter file after a kill (empty: nothing)."""
    try:
        rows = load_file(path)
    except ConfigError as exc:
        return [f"does not parse: {exc}"]
    values = {name: value for _, name, value in rows}
    problems = []
    missing = set(ParamRegistry().index) - set(values)
    if missing:
        problems.append(f"{len(missing)} parameters missing, e.g. {sorted(missing)[0]}")
    a, b = (round(values.get(name, -1.0) * SCALE) for name in PAIR)
    if not (0 <= a <= sent and b in (a, a - 1)):
        problems.append(f"{PAIR} = ({a}, {b}) is not from one complete save")
    return problems


def param_kill(rounds: int = 3, seed: int = 0) -> dict:
    """``rounds`` kills during PARAM_SET floods; the figures."""
    rng = random.Random(seed)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(rounds):
            work = Path(tmp) / f"round{i}"
            v = VehicleProcess(work, speedup=1, params={PAIR[0]: 0.0, PAIR[1]: 0.0})
            v.start()
            path = work / "vehicle.parm"
            try:
                sent = _flood_param_sets(v.api_port, rng.uniform(0.3, 1.2))
                v.proc.kill()  # SIGKILL, mid-flood: likely mid-save
                v.proc.wait()
            finally:
                v.stop()
            stale = sorted(p.name for p in work.glob(f".vehicle.parm.*{TEMP_SUFFIX}"))
            problems = check_param_file(path, sent)
            saved = round(dict((n, val) for _, n, val in load_file(path)).get(PAIR[0], 0) * SCALE) \
                if not problems else None
            again = VehicleProcess(work, speedup=1, extra_args=("--params", str(path), "--duration", "0.2"))
            again.start()
            again.stop()
            results.append({"sent": sent, "saved": saved, "temp_left": len(stale),
                            "temp_after_restart": len(list(work.glob(f".vehicle.parm.*{TEMP_SUFFIX}"))),
                            "problems": problems})
    return {"rounds": rounds, "files_valid": sum(not r["problems"] for r in results),
            "temp_files_left_by_kill": sum(r["temp_left"] for r in results),
            "temp_files_after_restart": sum(r["temp_after_restart"] for r in results), "runs": results}


def tlog_kill(fly_s: float = 1.5, speedup: float = 10.0) -> dict:
    """SIGKILL a flying vehicle; does its tlog parse to the end and reach the last second?"""
    with tempfile.TemporaryDirectory() as tmp:
        v = VehicleProcess(tmp, speedup=speedup)
        v.start()
        try:
            conn = v.conn
            conn.mav.command_long_send(1, 1, m.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
            conn.mav.command_long_send(1, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            conn.mav.command_long_send(1, 1, m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 10)
            newest_ms, end = 0, time.monotonic() + fly_s
            while time.monotonic() < end:
                msg = conn.recv_match(type="ATTITUDE", blocking=True, timeout=0.5)
                if msg is not None:
                    newest_ms = max(newest_ms, msg.time_boot_ms)
            v.proc.kill()
            v.proc.wait()
        finally:
            v.stop()
        size = v.tlog_path.stat().st_size
        log = mavutil.mavlink_connection(str(v.tlog_path))
        count = bad = last_ms = 0
        while (msg := log.recv_match()) is not None:
            count += 1
            bad += msg.get_type() == "BAD_DATA"
            if msg.get_type() == "ATTITUDE":
                last_ms = max(last_ms, msg.time_boot_ms)
        log.close()
    return {"messages": count, "bad_records": bad, "bytes": size,
            "client_newest_s": newest_ms / 1000.0, "tlog_newest_s": last_ms / 1000.0,
            "ok": bad == 0 and count > 0 and last_ms >= newest_ms - 1000}


def campaign(full: bool = False) -> dict:
    params = param_kill(rounds=20 if full else 3)
    tlog = tlog_kill()
    return {"param_kills": params["rounds"], "param_files_valid": params["files_valid"],
            "param_temp_files_left_by_kill": params["temp_files_left_by_kill"],
            "param_temp_files_after_restart": params["temp_files_after_restart"],
            "param_runs": params["runs"], "tlog": tlog}
