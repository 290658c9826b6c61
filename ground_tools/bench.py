"""Time the flight core, the batch and the vehicle process.

    python -m ground_tools.bench [--json] [--quick] [--cold] [--no-process]

Every vehicle here flies the default configuration at 400 Hz, hovering at 10 m in a light
wind with light turbulence. ``tick_us`` is one ``Vehicle.step`` (environment sample, shaping,
the controller, the mixer, the plant, all one call into :func:`mavhexa.core.flight.tick.tick`);
``tick_us_pid`` the same with ``sim.controller = "pid"``; ``tick_us_rotor_failed`` the SMC
hover after ``fail_rotors([2])``, whose mixer saturates on ``rotor_failed_saturated_fraction``
of the ticks (counted on a separate run through ``signals()``). ``plant_step_us`` is
:func:`mavhexa.core.flight.plant.step` alone on a vehicle's buffers at the hover command. Each of
these is the median over rounds of the mean wall time per call, after a warm-up.

The breakdown of a tick: ``kernel_tick_us`` (the core's own loop, ``run_ticks``: the tick with
its noise refills, no call from Python), ``env_sample_us`` (the environment sample alone, looped the same way),
``call_overhead_us`` (a compiled function that does nothing, called from Python with the
tick's arguments: four float64 buffers, a float and a bool) and ``signals_us``
(``Vehicle.signals()``, the records telemetry reads).

``batch_vehicle_steps_per_s`` maps N to vehicle-steps per second of ``Batch.step`` for N
vehicles (set point 2 m away), in parallel over ``cores``; each figure is the median of three
runs of enough ticks to last a second or more (one of 0.2 s with ``--quick``), after a warm-up.
``tick_us_plain`` and ``batch_vehicle_steps_per_s_plain`` (N = 1, 10, 100, one run each) are
the same without numba, from a child process with ``MAVHEXA_JIT=0``.

Start-up figures come from fresh Python processes (medians): ``numba_import_s`` (``import
numba``) and ``first_tick_s`` (from the first mavhexa import to the end of the first tick,
numba's cache warm); ``--cold`` adds ``first_tick_cold_s`` with an empty ``NUMBA_CACHE_DIR``
(a full compile).

The process figures run ``python -m mavhexa`` against one UDP client on loopback (a raw
socket that decodes only what it needs, so the client is not the bottleneck):
``startup_s`` (process start to the first HEARTBEAT), ``rtf_max`` (simulated seconds per wall
second at ``--speedup max``, 400 Hz, flying, default telemetry), ``jitter_p50_ms`` and
``jitter_p99_ms`` (tick-time error at speed-up 1 over 10 s of flight, 3 s with ``--quick``,
from the vehicle's own summary) and ``ack_rtt_p50_ms``/``ack_rtt_p99_ms`` (COMMAND_LONG to
COMMAND_ACK at speed-up 1, flying). A benchmark measures; it never fails on a slow machine.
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

from mavhexa.core.batch import Batch
from mavhexa.core.flight import jit, plant
from mavhexa.core.flight import layout as L
from mavhexa.core.flight.environment import ES_CURSOR, env_sample
from mavhexa.core.flight.tick import run_ticks
from mavhexa.core.model.environment import Environment
from mavhexa.core.model.rotors import hover_speed_rad_s
from mavhexa.core.params import Config, EnvironmentParams
from mavhexa.core.vehicle import Setpoint, Vehicle

ROOT = Path(__file__).resolve().parents[1]
HOVER = Setpoint((0.0, 0.0, -10.0), 0.0)
LIGHT = EnvironmentParams(wind_speed_m_s=2.0, wind_from_rad=0.5, turbulence_w20_m_s=2.0)
PLANT_ENV = (1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # wind, force, moment for the plant alone
BATCH_N = (1, 10, 100, 1000, 10000)
BATCH_N_PLAIN = (1, 10, 100)

FIRST_TICK = """if True:
    import time
    t0 = time.perf_counter()
    import numpy as np
    from mavhexa.core.model.environment import Environment
    from mavhexa.core.params import Config
    from mavhexa.core.vehicle import Setpoint, Vehicle
    cfg = Config()
    v = Vehicle(cfg, (0.0, 0.0, -10.0), 0.0, hovering=True)
    env = Environment(cfg.environment, np.random.default_rng(0))
    v.step(1.0 / cfg.sim.rate_hz, Setpoint((0.0, 0.0, -10.0)), env)
    print(time.perf_counter() - t0)
"""
NUMBA_IMPORT = "import time; t0 = time.perf_counter(); import numba; print(time.perf_counter() - t0)"
PLAIN = ("import json; from ground_tools.bench import plain_figures; "
         "print(json.dumps(plain_figures({quick})))")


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


def light_config(controller: str = "smc") -> Config:
    """The default configuration in LIGHT wind, with ``controller``."""
    cfg = Config().replace(environment=LIGHT)
    return cfg.replace(sim=cfg.sim.replace(controller=controller))


def hover_vehicle(cfg: Config, failed: tuple[int, ...] = ()) -> tuple[Vehicle, Environment]:
    """A vehicle hovering at 10 m under ``cfg`` with rotors ``failed``, and its environment."""
    vehicle = Vehicle(cfg, (0.0, 0.0, -10.0), 0.0, hovering=True)
    if failed:
        vehicle.fail_rotors(list(failed))
    return vehicle, Environment(cfg.environment, np.random.default_rng(1))


def vehicle_tick_us(cfg: Config, calls: int, rounds: int, warmup: int,
                    failed: tuple[int, ...] = ()) -> float:
    """Mean wall time of one hover tick of ``Vehicle.step``, us."""
    vehicle, env = hover_vehicle(cfg, failed)
    return per_call_us(vehicle.step, (1.0 / cfg.sim.rate_hz, HOVER, env), calls, rounds, warmup)


def saturated_fraction(cfg: Config, failed: tuple[int, ...], ticks: int) -> float:
    """The fraction of ``ticks`` hover ticks whose mixer saturated (``signals().mix``)."""
    vehicle, env = hover_vehicle(cfg, failed)
    dt, hits = 1.0 / cfg.sim.rate_hz, 0
    for _ in range(ticks):
        vehicle.step(dt, HOVER, env)
        hits += vehicle.signals().mix.saturated
    return hits / ticks


def core_buffers(cfg: Config) -> tuple:
    """(st, c, es, ec, rng) of a hovering vehicle as the core takes them (lists in plain
    Python)."""
    vehicle, env = hover_vehicle(cfg)
    vehicle.step(1.0 / cfg.sim.rate_hz, HOVER, env)  # loads the set point block
    st, c = vehicle.st, vehicle.c
    if not jit.HAVE_NUMBA:
        st, c = st.tolist(), c.tolist()
    return st, c, env.es, env.ec, env.rng


def plant_step_us(calls: int, rounds: int, warmup: int) -> float:
    """:func:`mavhexa.core.flight.plant.step` alone at the hover command in PLANT_ENV, us."""
    cfg = Config()
    st, c, _, _, _ = core_buffers(cfg)
    n = len(cfg.airframe.motors)
    w = hover_speed_rad_s(cfg.airframe, n)
    for i in range(n):
        st[L.S_CMD + i] = w
    for i, v in enumerate(PLANT_ENV):
        st[L.S_ENV + i] = v
    return per_call_us(plant.step, (st, c, 1.0 / cfg.sim.rate_hz), calls, rounds, warmup)


def _uncached(fn):
    """``fn`` compiled without numba's disk cache (it would be keyed on this file alone, not on
    the core it calls), or ``fn`` itself without numba."""
    return jit.numba.njit(fn) if jit.HAVE_NUMBA else fn


@_uncached
def _env_samples(es, ec, dt, out, n):
    """n environment samples at hover inside the core, the noise block reused."""
    t = 0.0
    for _ in range(n):
        if env_sample(es, ec, t, dt, 0.0, 0.0, -10.0, 0.0, 0.0, 0.0, out, 0):
            es[ES_CURSOR] = 0.0
        t += dt
    return out[0]


@_uncached
def _nothing(st, c, es, ec, dt, armed):
    return 0


def in_core_us(fn: Callable, args: tuple, n: int, rounds: int) -> float:
    """Median over rounds of the time per iteration of ``fn(*args, n)`` (a loop in the core), us."""
    fn(*args, 10)
    means = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn(*args, n)
        means.append((time.perf_counter() - t0) / n)
    return statistics.median(means) * 1e6


def breakdown(calls: int, rounds: int) -> dict:
    """kernel_tick_us, env_sample_us, call_overhead_us (None without numba), signals_us."""
    cfg = light_config()
    dt = 1.0 / cfg.sim.rate_hz
    st, c, es, ec, rng = core_buffers(cfg)
    _, _, es2, ec2, _ = core_buffers(cfg)
    vehicle, env = hover_vehicle(cfg)
    vehicle.step(dt, HOVER, env)
    return {
        "kernel_tick_us": in_core_us(run_ticks, (st, c, es, ec, rng, dt, True), calls, rounds),
        "env_sample_us": in_core_us(_env_samples, (es2, ec2, dt, jit.floats([0.0] * 9)), calls,
                                    rounds),
        "call_overhead_us": (per_call_us(_nothing, (st, c, es, ec, dt, True), calls, rounds,
                                         calls // 10) if jit.HAVE_NUMBA else None),
        "signals_us": per_call_us(vehicle.signals, (), calls // 4, rounds, calls // 40),
    }


def batch_steps_per_s(n: int, target_s: float, rounds: int) -> float:
    """Vehicle-steps per second of ``Batch.step`` for ``n`` vehicles: the median over ``rounds``
    runs of enough ticks to last ``target_s`` or more, after a warm-up step (and the shorter
    runs that sized them)."""
    cfg = light_config()
    batch = Batch([cfg] * n, seeds=list(range(n)), pos_ned_m=[(0.0, 0.0, -10.0)] * n, hovering=True)
    batch.set_setpoints(pos_ned_m=[(2.0, 0.0, -10.0)] * n)
    batch.step(1)
    ticks, rates = 1, []
    while len(rates) < rounds:
        t0 = time.perf_counter()
        batch.step(ticks)
        elapsed = time.perf_counter() - t0
        if elapsed >= target_s:
            rates.append(n * ticks / elapsed)
        else:
            ticks = max(2 * ticks, int(1.2 * ticks * target_s / max(elapsed, 1e-6)))
    return statistics.median(rates)


def plain_figures(quick: bool) -> dict:
    """tick_us and the batch figures of this process (run with MAVHEXA_JIT=0 by measure)."""
    calls, rounds = (200, 3) if quick else (2000, 3)
    target = 0.1 if quick else 0.5
    return {"jit": jit.HAVE_NUMBA,
            "tick_us": vehicle_tick_us(light_config(), calls, rounds, calls // 10),
            "batch": {str(n): batch_steps_per_s(n, target, 1) for n in BATCH_N_PLAIN}}


def child_env(**env: str) -> dict:
    return {**os.environ, **env,
            "PYTHONPATH": os.pathsep.join(filter(None, (str(ROOT), os.environ.get("PYTHONPATH"))))}


def child_seconds(code: str, runs: int, **env: str) -> float:
    """Median of what ``code`` prints (seconds) over fresh interpreter runs."""
    values = []
    for _ in range(runs):
        out = subprocess.run([sys.executable, "-c", code], env=child_env(**env), cwd=ROOT,
                             capture_output=True, text=True, check=True, timeout=600)
        values.append(float(out.stdout.strip().splitlines()[-1]))
    return statistics.median(values)


def plain_child(quick: bool) -> dict:
    """:func:`plain_figures` from a child process with numba off."""
    out = subprocess.run([sys.executable, "-c", PLAIN.format(quick=quick)],
                         env=child_env(MAVHEXA_JIT="0"), cwd=ROOT, capture_output=True, text=True,
                         check=True, timeout=600)
    return json.loads(out.stdout.strip().splitlines()[-1])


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
    time.sleep(3.0 if quick else wall)  # flying; enough ticks that the first (slow) few are not p99
    probe.recv(set(), 0.3)  # read the telemetry backlog, so the first ACK does not wait behind it
    rtts = [probe.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
            for _ in range(50 if quick else 400)]
    rtts_ms = sorted(1e3 * r for r in rtts if r is not None)
    summary = probe.stop()
    out["ack_rtt_p50_ms"] = float(np.percentile(rtts_ms, 50))
    out["ack_rtt_p99_ms"] = float(np.percentile(rtts_ms, 99))
    found = re.search(r"tick error p50 (-?[\d.]+) ms, p99 (-?[\d.]+) ms", summary)
    if found:
        out["jitter_p50_ms"], out["jitter_p99_ms"] = float(found[1]), float(found[2])
    return out


def measure(quick: bool = False, cold: bool = False, process: bool = True) -> dict:
    """All figures as one JSON-able dict (see the module docstring)."""
    calls, rounds, warmup = (1000, 3, 400) if quick else (20000, 5, 4000)
    batch_run = (0.2, 1) if quick else (1.0, 3)  # seconds per run, runs
    smc = light_config()
    tick_us = vehicle_tick_us(smc, calls, rounds, warmup)
    plain = plain_child(quick)
    runs = 1 if quick else 3
    if jit.HAVE_NUMBA:
        child_seconds(FIRST_TICK, 1)  # the cache is warm for what follows
    result = {
        "tick_us": tick_us,
        "tick_us_pid": vehicle_tick_us(light_config("pid"), calls, rounds, warmup),
        "tick_us_rotor_failed": vehicle_tick_us(smc, calls, rounds, warmup, failed=(2,)),
        "rotor_failed_saturated_fraction": saturated_fraction(smc, (2,), 400 if quick else 4000),
        "plant_step_us": plant_step_us(calls, rounds, warmup),
        **breakdown(calls, rounds),
        "realtime_factor": 1e6 / smc.sim.rate_hz / tick_us,
        "tick_us_plain": plain["tick_us"],
        "batch_vehicle_steps_per_s": {str(n): batch_steps_per_s(n, *batch_run) for n in BATCH_N},
        "batch_vehicle_steps_per_s_plain": plain["batch"],
        "cores": os.cpu_count(),
        "jit": jit.HAVE_NUMBA,
        "python": sys.version.split()[0],
        "numba_import_s": child_seconds(NUMBA_IMPORT, runs) if jit.HAVE_NUMBA else None,
        "first_tick_s": child_seconds(FIRST_TICK, runs),
    }
    if cold and jit.HAVE_NUMBA:
        with tempfile.TemporaryDirectory() as cache:
            result["first_tick_cold_s"] = child_seconds(FIRST_TICK, 1, NUMBA_CACHE_DIR=cache)
    if process:
        result.update(process_figures(quick))
    return result


def _rate(steps_per_s: float) -> str:
    return f"{steps_per_s / 1e6:.2f}M" if steps_per_s >= 1e6 else f"{steps_per_s / 1e3:.0f}k"


def table(r: dict) -> str:
    """A short human-readable summary of :func:`measure`'s figures."""
    mode = "compiled" if r["jit"] else "plain"
    lines = [f"python {r['python']}, {r['cores']} cores, jit: {'yes' if r['jit'] else 'no'}",
             f"{'400 Hz hover tick, us':34}{mode:>10}{'plain':>10}",
             f"{'  Vehicle.step, SMC':34}{r['tick_us']:10.2f}{r['tick_us_plain']:10.1f}",
             f"{'  Vehicle.step, PID':34}{r['tick_us_pid']:10.2f}",
             (f"{'  Vehicle.step, SMC, rotor 2 failed':34}{r['tick_us_rotor_failed']:10.2f}"
              f"   (mixer saturated on {100 * r['rotor_failed_saturated_fraction']:.0f}% of ticks)"),
             f"{'  plant step alone':34}{r['plant_step_us']:10.2f}",
             f"{'  kernel tick, no call':34}{r['kernel_tick_us']:10.2f}",
             f"{'  environment sample in it':34}{r['env_sample_us']:10.2f}"]
    if r["call_overhead_us"] is not None:
        lines.append(f"{'  call with 4 buffers, empty body':34}{r['call_overhead_us']:10.2f}")
    lines.append(f"{'  signals()':34}{r['signals_us']:10.2f}")
    lines.append(f"real-time factor at 400 Hz: {r['realtime_factor']:.0f}x")
    batch = {n: _rate(v) for n, v in r["batch_vehicle_steps_per_s"].items()}
    plain = {n: _rate(v) for n, v in r["batch_vehicle_steps_per_s_plain"].items()}
    lines.append("Batch vehicle-steps/s: " + ", ".join(f"N={n} {v}" for n, v in batch.items()))
    lines.append("  plain Python:         " + ", ".join(f"N={n} {v}" for n, v in plain.items()))
    start = [f"first tick {r['first_tick_s']:.3f} s" + (" (warm cache)" if r["jit"] else "")]
    if r["numba_import_s"] is not None:
        start.insert(0, f"numba import {r['numba_import_s']:.3f} s")
    if "first_tick_cold_s" in r:
        start.append(f"{r['first_tick_cold_s']:.2f} s (cold cache)")
    lines.append("start-up: " + ", ".join(start))
    if "rtf_max" in r:
        lines.append(f"vehicle process: first HEARTBEAT after {r['startup_s']:.2f} s, "
                     f"--speedup max {r['rtf_max']:.0f}x real time")
        lines.append(f"at 1x: tick error p50/p99 {r.get('jitter_p50_ms', float('nan')):.2f}/"
                     f"{r.get('jitter_p99_ms', float('nan')):.2f} ms, COMMAND_ACK round trip "
                     f"p50/p99 {r['ack_rtt_p50_ms']:.2f}/{r['ack_rtt_p99_ms']:.2f} ms")
    elif "process_error" in r:
        lines.append(f"vehicle process: {r['process_error']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ground_tools.bench",
                                     description="Time the vehicle tick, the plant step, the batch "
                                                 "and the vehicle process, compiled and plain.")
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
