"""Time the flight core and the vehicle process.

    python -m ground_tools.bench [--json] [--quick] [--cold] [--no-process]

The vehicle tick is ``Vehicle.step`` (environment sample, shaping, SMC, mixer, plant RK4)
at 400 Hz with the default configuration, hovering at 10 m in a light wind with light
turbulence, built by :func:`mavhexa.fast.make_vehicle`; the plant step is the full model's
RK4 step alone at the hover command. Each figure is the median over rounds of the mean wall
time per call, after a warm-up. Start-up figures come from fresh Python processes:
``numba_import_s`` (``import numba``) and ``first_tick_s`` (from the first mavhexa import
to the end of the first tick, numba's cache warm); ``--cold`` adds ``first_tick_cold_s``
with an empty cache (a full compile).

The process figures run ``python -m mavhexa`` against one UDP client on loopback (a raw
socket that decodes only what it needs, so the client is not the bottleneck):
``startup_s`` (process start to the first HEARTBEAT), ``rtf_max`` (simulated seconds per wall
second at ``--speedup max``, 400 Hz, flying, default telemetry), ``jitter_p50_ms`` and
``jitter_p99_ms`` (tick-time error at speed-up 1, from the vehicle's own summary) and
``ack_rtt_p50_ms``/``ack_rtt_p99_ms`` (COMMAND_LONG to COMMAND_ACK at speed-up 1). A benchmark
measures; it never fails on a slow machine.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa import fast
from mavhexa.model.environment import EnvSample, Environment
from mavhexa.model.plant import FullPlant
from mavhexa.model.rotors import hover_speed_rad_s
from mavhexa.params import Config, EnvironmentParams
from mavhexa.vehicle import Setpoint, Vehicle

ROOT = Path(__file__).resolve().parents[1]
HOVER = Setpoint((0.0, 0.0, -10.0), 0.0)
LIGHT = EnvironmentParams(wind_speed_m_s=2.0, wind_from_rad=0.5, turbulence_w20_m_s=2.0)
PLANT_ENV = EnvSample((1.0, 0.5, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # for the plant step alone

FIRST_TICK = """if True:
    import time
    t0 = time.perf_counter()
    import numpy as np
    from mavhexa.fast import make_vehicle
    from mavhexa.model.environment import Environment
    from mavhexa.params import Config
    from mavhexa.vehicle import Setpoint
    cfg = Config()
    v = make_vehicle(cfg, pos_ned_m=(0.0, 0.0, -10.0), hovering=True)
    env = Environment(cfg.environment, np.random.default_rng(0))
    v.step(1.0 / cfg.sim.rate_hz, Setpoint((0.0, 0.0, -10.0)), env)
    print(time.perf_counter() - t0)
"""
NUMBA_IMPORT = "import time; t0 = time.perf_counter(); import numba; print(time.perf_counter() - t0)"


def per_call_us(fn: Callable, args: tuple, calls: int, rounds: int, warmup: int) -> float:
    """Median over ``rounds`` of the mean wall time of ``fn(*args)`` over ``calls`` calls, us."""
    for _ in range(warmup):
        fn(*args)
    means = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn(*args)
        means.append((time.perf_counter() - t0) / calls)
    return statistics.median(means) * 1e6


def vehicle_tick_us(make: Callable[..., Vehicle], calls: int, rounds: int,
                    warmup: int) -> tuple[float, Vehicle]:
    """Mean wall time of one 400 Hz hover tick of a vehicle built by ``make``, us."""
    cfg = Config().replace(environment=LIGHT)
    vehicle = make(cfg, pos_ned_m=(0.0, 0.0, -10.0), hovering=True)
    env = Environment(cfg.environment, np.random.default_rng(1))
    args = (1.0 / cfg.sim.rate_hz, HOVER, env)
    return per_call_us(vehicle.step, args, calls, rounds, warmup), vehicle


def plant_step_reference_us(calls: int, rounds: int, warmup: int) -> float:
    """The reference FullPlant's RK4 step at the hover command in PLANT_ENV, us."""
    cfg = Config()
    plant = FullPlant(cfg.airframe, cfg.rotor)
    w = hover_speed_rad_s(cfg.airframe)
    x = plant.initial_state((0.0, 0.0, -10.0), 0.0, w)
    args = (x, [w] * 6, PLANT_ENV, 1.0 / cfg.sim.rate_hz, "rk4")
    return per_call_us(plant.step, args, calls, rounds, warmup)


def plant_step_fast_us(calls: int, rounds: int, warmup: int) -> float:
    """The kernel's plant step alone (its ``finish`` call) at the hover command, us."""
    cfg = Config()
    vehicle = fast.FastVehicle(cfg, (0.0, 0.0, -10.0), 0.0, hovering=True)
    st = vehicle._st
    st[fast.S_MIX:fast.S_MIX + fast.N_ROTORS] = hover_speed_rad_s(cfg.airframe)
    env = (*PLANT_ENV.wind_ned_m_s, *PLANT_ENV.force_ned_n, *PLANT_ENV.moment_ned_nm)
    args = (st, vehicle._c, 1.0 / cfg.sim.rate_hz, True, True, *env)
    return per_call_us(fast.tick, args, calls, rounds, warmup)


def child_seconds(code: str, runs: int, **env: str) -> float:
    """Median of what ``code`` prints (seconds) over fresh interpreter runs."""
    environ = {**os.environ, **env,
               "PYTHONPATH": os.pathsep.join(filter(None, (str(ROOT), os.environ.get("PYTHONPATH"))))}
    values = []
    for _ in range(runs):
        out = subprocess.run([sys.executable, "-c", code], env=environ, cwd=ROOT, capture_output=True,
                             text=True, check=True, timeout=600)
        values.append(float(out.stdout.strip().splitlines()[-1]))
    return statistics.median(values)


class Probe:
    """A bare UDP client of a ``mavhexa`` process: sends commands, decodes only what it asks for."""

    def __init__(self, speedup: str, extra: tuple[str, ...] = ()) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.mav = mavlink.MAVLink(None, 255, 190)
        self.parser = mavlink.MAVLink(None, 255, 190)
        self.vehicle_addr: tuple[str, int] | None = None
        port = self.sock.getsockname()[1]
        self.t_start = time.monotonic()
        self.proc = subprocess.Popen([sys.executable, "-m", "mavhexa", "--link", f"udpout:127.0.0.1:{port}",
                                      "--speedup", speedup, "--no-ws", *extra], cwd=ROOT,
                                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True)

    def recv(self, msg_ids: set[int], timeout_s: float):
        """The next message with one of ``msg_ids`` (MAVLink 2 frames), or None."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                data, addr = self.sock.recvfrom(65536)
            except TimeoutError:
                continue
            self.vehicle_addr = addr
            if len(data) > 9 and data[0] == 0xFD and (data[7] | data[8] << 8 | data[9] << 16) in msg_ids:
                self.parser.buf, self.parser.buf_index = bytearray(), 0
                for m in self.parser.parse_buffer(data) or []:
                    if m.get_msgId() in msg_ids:
                        return m
        return None

    def command(self, cmd: int, *params: float, timeout_s: float = 5.0) -> float | None:
        """COMMAND_LONG; the wall seconds to its COMMAND_ACK, or None."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        t0 = time.monotonic()
        self.sock.sendto(self.mav.command_long_encode(1, 0, cmd, 0, *p).pack(self.mav), self.vehicle_addr)
        while time.monotonic() - t0 < timeout_s:
            ack = self.recv({mavlink.MAVLINK_MSG_ID_COMMAND_ACK}, timeout_s)
            if ack is not None and ack.command == cmd:
                return time.monotonic() - t0
        return None

    def take_off(self, alt_m: float = 10.0) -> None:
        self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, alt_m)

    def sim_time_s(self, window_s: float = 0.3) -> float:
        """The vehicle's clock now: the newest ATTITUDE over a short window (the socket may
        hold a backlog of older ones)."""
        newest, deadline = 0.0, time.monotonic() + window_s
        while time.monotonic() < deadline or newest == 0.0:
            msg = self.recv({mavlink.MAVLINK_MSG_ID_ATTITUDE}, 10.0)
            newest = max(newest, msg.time_boot_ms / 1000.0)
        return newest

    def stop(self) -> str:
        """SIGTERM; the vehicle's summary line."""
        self.proc.send_signal(signal.SIGTERM)
        try:
            err = self.proc.communicate(timeout=20)[1]
        except subprocess.TimeoutExpired:
            self.proc.kill()
            err = self.proc.communicate()[1]
        self.sock.close()
        return err


def process_figures(quick: bool) -> dict:
    """startup_s, rtf_max, jitter and ACK round trip of a real vehicle process."""
    out: dict = {}
    probe = Probe("max")
    if probe.recv({mavlink.MAVLINK_MSG_ID_HEARTBEAT}, 30.0) is None:
        probe.stop()
        return {"process_error": "no heartbeat within 30 s"}
    out["startup_s"] = time.monotonic() - probe.t_start
    probe.take_off()
    wall = 2.0 if quick else 10.0
    sim0, wall0 = probe.sim_time_s(), time.monotonic()
    time.sleep(wall)
    out["rtf_max"] = (probe.sim_time_s() - sim0) / (time.monotonic() - wall0)
    probe.stop()
    probe = Probe("1")
    probe.recv({mavlink.MAVLINK_MSG_ID_HEARTBEAT}, 30.0)
    probe.take_off()
    rtts = [probe.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
            for _ in range(50 if quick else 400)]
    rtts_ms = sorted(1e3 * r for r in rtts if r is not None)
    summary = probe.stop()
    out["ack_rtt_p50_ms"] = float(np.percentile(rtts_ms, 50))
    out["ack_rtt_p99_ms"] = float(np.percentile(rtts_ms, 99))
    found = re.search(r"tick error p50 ([\d.]+) ms, p99 ([\d.]+) ms", summary)
    if found:
        out["jitter_p50_ms"], out["jitter_p99_ms"] = float(found[1]), float(found[2])
    return out


def measure(quick: bool = False, cold: bool = False, process: bool = True) -> dict:
    """All figures as one JSON-able dict (see the module docstring)."""
    calls, ref_calls, rounds, warmup = (1000, 200, 3, 400) if quick else (20000, 3000, 5, 4000)
    tick_us, vehicle = vehicle_tick_us(fast.make_vehicle, calls, rounds, warmup)
    jit = isinstance(vehicle, fast.FastVehicle)
    tick_ref_us, _ = vehicle_tick_us(Vehicle, ref_calls, rounds, warmup // 10)
    plant_ref_us = plant_step_reference_us(ref_calls * 2, rounds, warmup // 10)
    runs = 1 if quick else 3
    result = {
        "tick_us": tick_us,
        "plant_step_us": plant_step_fast_us(calls, rounds, warmup) if jit else plant_ref_us,
        "tick_us_reference": tick_ref_us,
        "plant_step_us_reference": plant_ref_us,
        "realtime_factor": 1e6 / Config().sim.rate_hz / tick_us,
        "jit": jit,
        "numba_import_s": child_seconds(NUMBA_IMPORT, runs) if fast.HAVE_NUMBA else None,
        "first_tick_s": child_seconds(FIRST_TICK, runs),
        "python": sys.version.split()[0],
    }
    if cold and jit:
        with tempfile.TemporaryDirectory() as cache:
            result["first_tick_cold_s"] = child_seconds(FIRST_TICK, 1, NUMBA_CACHE_DIR=cache)
    if process:
        result.update(process_figures(quick))
    return result


def table(r: dict) -> str:
    """A short human-readable summary of :func:`measure`'s figures."""
    first = 'compiled' if r['jit'] else 'make_vehicle'
    lines = [f"{'':22}{first:>14}{'reference':>12}{'speed-up':>10}"]
    for label, key in (("vehicle tick, us", "tick_us"), ("plant RK4 step, us", "plant_step_us")):
        a, b = r[key], r[key + "_reference"]
        lines.append(f"{label:22}{a:14.2f}{b:12.2f}{b / a:9.1f}x")
    jit = 'yes' if r['jit'] else 'no'
    lines.append(f"real-time factor at 400 Hz: {r['realtime_factor']:.0f}x (jit: {jit})")
    start = [f"first tick {r['first_tick_s']:.3f} s" + (" (warm cache)" if r["jit"] else "")]
    if r["numba_import_s"] is not None:
        start.insert(0, f"numba import {r['numba_import_s']:.3f} s")
    if "first_tick_cold_s" in r:
        start.append(f"{r['first_tick_cold_s']:.2f} s (cold cache)")
    lines.append("start-up: " + ", ".join(start))
    if "rtf_max" in r:
        lines.append(f"vehicle process: first HEARTBEAT after {r['startup_s']:.2f} s, "
                     f"--speedup max {r['rtf_max']:.0f}x real time")
        lines.append(f"at 1x: tick error p99 {r.get('jitter_p99_ms', float('nan')):.2f} ms, "
                     f"COMMAND_ACK round trip p99 {r['ack_rtt_p99_ms']:.2f} ms")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ground_tools.bench",
                                     description="Time the vehicle tick and the plant step, "
                                                 "compiled (mavhexa.fast) and reference.")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="a short run (rougher figures)")
    parser.add_argument("--cold", action="store_true",
                        help="also time the first tick with an empty numba cache (compiles)")
    parser.add_argument("--no-process", action="store_true",
                        help="skip the vehicle process figures (start-up, rtf_max, jitter, ACK)")
    args = parser.parse_args(argv)
    result = measure(args.quick, args.cold, not args.no_process)
    print(json.dumps(result) if args.json else table(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
