"""Real vehicles (``python -m mavhexa`` subprocesses) and real clients over 127.0.0.1.

Every wait is bounded; MAVHEXA_TIMEOUT_FACTOR scales them for slow machines. Vehicle
processes are always stopped by the fixture, whatever the test did.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from tests.timing import TIMEOUT_FACTOR

REPO = Path(__file__).resolve().parents[2]
SPEEDUP = 10


def timeout(seconds: float) -> float:
    """A wall-clock timeout scaled for slow machines."""
    return seconds * TIMEOUT_FACTOR


class VehicleProcess:
    """``python -m mavhexa ARGS``, with its stderr in a file."""

    def __init__(self, *args: str) -> None:
        self.args = args
        self._err = tempfile.TemporaryFile(mode="w+")
        env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self.started = time.monotonic()
        web = [] if "--ws" in args else ["--no-ws"]  # no dashboard unless the test wants one
        self.proc = subprocess.Popen([sys.executable, "-m", "mavhexa", *web, *args], cwd=REPO,
                                     env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=self._err)

    def stop(self, sig: int = signal.SIGTERM) -> tuple[int, str]:
        """Signal it, wait, and return (exit status, stderr)."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout(10))
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout(10))
        return self.proc.returncode, self.stderr()

    def wait(self, seconds: float = 10) -> tuple[int, str]:
        self.proc.wait(timeout(seconds))
        return self.proc.returncode, self.stderr()

    def stderr(self) -> str:
        """What it wrote to stderr so far; once it has exited, the file is closed and kept as text."""
        if self._err.closed:
            return self._text
        self._err.seek(0)
        text = self._err.read()
        if self.proc.poll() is not None:
            self._text = text
            self._err.close()
        return text


@pytest.fixture
def vehicle():
    """Start vehicles with ``vehicle(*args)``; all are stopped at the end."""
    procs: list[VehicleProcess] = []

    def start(*args: str) -> VehicleProcess:
        p = VehicleProcess(*args)
        procs.append(p)
        return p
    yield start
    for p in procs:
        p.stop(signal.SIGKILL if p.proc.poll() is None else signal.SIGTERM)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Client:
    """A pymavlink connection listening on 127.0.0.1 (the vehicle is told to send here)."""

    def __init__(self, port: int = 0) -> None:
        self.m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                            source_component=190)
        self.port = self.m.port.getsockname()[1]
        self.url = f"udpout:127.0.0.1:{self.port}"

    def close(self) -> None:
        self.m.close()

    def heartbeat(self, seconds: float = 15):
        hb = self.m.wait_heartbeat(timeout=timeout(seconds))
        assert hb is not None, "no HEARTBEAT from the vehicle"
        return hb

    def recv(self, mtype, seconds: float = 5, cond=None):
        """The next message of ``mtype`` (a name or list) satisfying ``cond``; fails on timeout."""
        end = time.monotonic() + timeout(seconds)
        while time.monotonic() < end:
            msg = self.m.recv_match(type=mtype, blocking=True, timeout=max(0.0, end - time.monotonic()))
            if msg is not None and (cond is None or cond(msg)):
                return msg
        raise AssertionError(f"no {mtype} within {seconds} s")

    def command(self, command: int, *params: float, seconds: float = 5):
        p = (list(params) + [0.0] * 7)[:7]
        self.m.mav.command_long_send(self.m.target_system, self.m.target_component, command, 0, *p)
        return self.recv("COMMAND_ACK", seconds, cond=lambda a: a.command == command)

    def set_mode(self, name: str, seconds: float = 5) -> None:
        number = self.m.mode_mapping()[name]
        ack = self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE,
                           mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number)
        assert ack.result == 0, ack
        self.recv("HEARTBEAT", seconds, cond=lambda h: h.custom_mode == number)


@pytest.fixture
def client():
    made: list[Client] = []

    def make(port: int = 0) -> Client:
        c = Client(port)
        made.append(c)
        return c
    yield make
    for c in made:
        c.close()
