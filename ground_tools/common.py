"""What every ground tool shares: connecting, waiting on messages, flying basics, progress.

Built only on pymavlink, against ArduPilot conventions (ArduCopter mode numbers, GUIDED,
NAV_TAKEOFF, SET_POSITION_TARGET_LOCAL_NED), so the tools fly any such vehicle, not only
mavhexa. Time on the vehicle is read from its messages (``time_boot_ms``), so waits and
progress follow simulation time when the vehicle runs faster than real time.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable

from pymavlink import mavutil

DEFAULT_URL = "udpin:0.0.0.0:14550"


class NoVehicle(RuntimeError):
    """No vehicle answered on the connection string tried."""


def tool_parser(module: str, description: str, connection: bool = True) -> argparse.ArgumentParser:
    """An argument parser for ``python -m ground_tools.<module>``, with the connection options."""
    parser = argparse.ArgumentParser(prog=f"python -m ground_tools.{module}", description=description)
    if connection:
        add_connection_args(parser)
    return parser


def add_connection_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--connect", default=DEFAULT_URL, metavar="URL",
                        help=f"pymavlink connection string (default {DEFAULT_URL})")
    parser.add_argument("--timeout", type=float, default=10.0, metavar="S",
                        help="seconds to wait for the vehicle's heartbeat (default 10)")


def connect(url: str, timeout_s: float = 10.0, source_system: int = 255):
    """A pymavlink connection with a vehicle heartbeat seen; NoVehicle names the URL tried.

    It sends a GCS heartbeat every second while it waits, so that a vehicle listening on
    ``udpin`` (which answers whoever sends) learns where to reply.
    """
    try:
        conn = mavutil.mavlink_connection(url, source_system=source_system, autoreconnect=True)
    except Exception as exc:  # pymavlink raises bare Exceptions and OSErrors for bad URLs/ports
        raise NoVehicle(f"cannot open {url!r}: {exc}") from None
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        if url.startswith(("udpout:", "tcp:")):
            conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID,
                                    0, 0, 0)
        if conn.wait_heartbeat(timeout=min(left, 1.0)) is not None:
            return conn
    conn.close()
    raise NoVehicle(f"no vehicle heartbeat on {url!r} within {timeout_s:g} s")


def run_tool(main: Callable[[], int]) -> None:
    """Run a tool's main; a NoVehicle or KeyboardInterrupt ends it with one clear line."""
    try:
        sys.exit(main())
    except NoVehicle as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        sys.exit(130)


def wait_for(conn, msg_type: str | list[str], condition: Callable | None = None,
             timeout_s: float = 30.0):
    """The first message of ``msg_type`` meeting ``condition`` within ``timeout_s`` wall seconds."""
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        msg = conn.recv_match(type=msg_type, blocking=True, timeout=min(left, 0.5))
        if msg is not None and (condition is None or condition(msg)):
            return msg
    raise TimeoutError(f"no {msg_type} {'meeting the condition ' if condition else ''}"
                       f"within {timeout_s:g} s")


def request(conn, send: Callable[[], None], reply_type: str, match: Callable, what: str,
            timeout_s: float = 5.0, tries: int = 3):
    """Call ``send`` until a ``reply_type`` meeting ``match`` comes back (retried, as MAVSDK does)."""
    for _ in range(tries):
        send()
        try:
            return wait_for(conn, reply_type, match, timeout_s / tries)
        except TimeoutError:
            continue
    raise TimeoutError(f"no {reply_type} for {what}")


def command(conn, cmd: int, *params: float, timeout_s: float = 5.0) -> int:
    """COMMAND_LONG and its COMMAND_ACK result."""
    p = [float(v) for v in params] + [0.0] * (7 - len(params))
    ack = request(conn, lambda: conn.mav.command_long_send(conn.target_system, conn.target_component,
                                                           cmd, 0, *p),
                  "COMMAND_ACK", lambda m: m.command == cmd, f"command {cmd}", timeout_s)
    return ack.result


def set_mode(conn, name: str) -> None:
    mapping = conn.mode_mapping() or {}
    if name not in mapping:
        raise ValueError(f"the vehicle has no mode {name!r}; it has {', '.join(sorted(mapping))}")
    result = command(conn, mavutil.mavlink.MAV_CMD_DO_SET_MODE,
                     mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mapping[name])
    if result != mavutil.mavlink.MAV_RESULT_ACCEPTED:
        raise RuntimeError(f"mode {name} refused (result {result})")


def arm_and_takeoff(conn, alt_m: float, timeout_s: float = 60.0) -> None:
    """GUIDED, arm, NAV_TAKEOFF to ``alt_m`` above home, and wait until there (within 5 %)."""
    set_mode(conn, "GUIDED")
    if command(conn, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) != 0:
        raise RuntimeError("arming refused")
    if command(conn, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, alt_m) != 0:
        raise RuntimeError("take-off refused")
    wait_for(conn, "LOCAL_POSITION_NED", lambda m: -m.z > 0.95 * alt_m, timeout_s)


def goto_local(conn, north_m: float, east_m: float, alt_m: float, yaw_rad: float) -> None:
    """SET_POSITION_TARGET_LOCAL_NED: position and yaw, velocity/acceleration ignored."""
    m = mavutil.mavlink
    mask = (m.POSITION_TARGET_TYPEMASK_VX_IGNORE | m.POSITION_TARGET_TYPEMASK_VY_IGNORE
            | m.POSITION_TARGET_TYPEMASK_VZ_IGNORE | m.POSITION_TARGET_TYPEMASK_AX_IGNORE
            | m.POSITION_TARGET_TYPEMASK_AY_IGNORE | m.POSITION_TARGET_TYPEMASK_AZ_IGNORE
            | m.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
    conn.mav.set_position_target_local_ned_send(0, conn.target_system, conn.target_component,
                                                m.MAV_FRAME_LOCAL_NED, mask, north_m, east_m,
                                                -alt_m, 0, 0, 0, 0, 0, 0, yaw_rad, 0)


def land_and_disarm(conn, timeout_s: float = 120.0) -> None:
    set_mode(conn, "LAND")
    wait_for(conn, "HEARTBEAT", lambda m: m.get_srcSystem() == conn.target_system and not (
        m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED), timeout_s)


class Progress:
    """A one-line progress bar on stderr: simulated time, target and real-time factor."""

    def __init__(self, total_s: float, label: str = "", stream=sys.stderr) -> None:
        self.total, self.label, self.stream = total_s, label, stream
        self.wall0 = time.monotonic()
        self.sim0: float | None = None
        self.enabled = stream.isatty()

    def update(self, sim_s: float) -> None:
        if self.sim0 is None:
            self.sim0 = sim_s
        done = min(max((sim_s - self.sim0) / self.total, 0.0), 1.0) if self.total > 0 else 1.0
        wall = time.monotonic() - self.wall0
        rtf = (sim_s - self.sim0) / wall if wall > 0 else 0.0
        if self.enabled:
            bar = "#" * int(done * 30)
            self.stream.write(f"\r{self.label} [{bar:<30}] {sim_s - self.sim0:7.1f}/{self.total:.0f} s"
                              f"  x{rtf:5.1f} real time")
            self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")


def fly_schedule(conn, schedule, duration_s: float, label: str = "flying",
                 resend_s: float = 0.25) -> list:
    """Fly a set-point schedule in GUIDED by vehicle time; returns the LOCAL_POSITION_NED seen.

    ``schedule``: rows (t_s, north_m, east_m, alt_m, yaw_deg), each in force from t_s (vehicle
    seconds since the schedule started). The active set point is re-sent every ``resend_s``.
    """
    progress = Progress(duration_s, label)
    seen, t0, last_sent, row = [], None, -math.inf, None
    try:
        while True:
            msg = wait_for(conn, "LOCAL_POSITION_NED", timeout_s=10.0)
            now = msg.time_boot_ms / 1000.0
            t0 = now if t0 is None else t0
            t = now - t0
            if t > duration_s:
                return seen
            seen.append(msg)
            active = [r for r in schedule if r[0] <= t][-1]
            if active is not row or now - last_sent >= resend_s:
                row, last_sent = active, now
                goto_local(conn, active[1], active[2], active[3], math.radians(active[4]))
            progress.update(now)
    finally:
        progress.close()
