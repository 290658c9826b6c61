"""A real ``mavhexa`` process on free loopback ports, for tests of code that talks UDP.

The test side listens first (``udpin`` on an ephemeral port that the kernel picks), then the
vehicle starts with ``--link udpout:`` to it, so there is no race for the port. A second
link, ``udpin`` on a free port, is for the code under test (``api_url``).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from pymavlink import mavutil


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class VehicleProcess:
    """``python -m mavhexa`` as a subprocess, with a pymavlink connection to it.

    ``speedup``: times real time (or "max"); ``params``: MAVLink parameter values, written to
    a ``--params`` file; ``config``: a TOML file; ``seed``: the environment's seed; ``workdir``:
    where the parameter file, the tlog and the vehicle's stderr go; ``count``: a swarm of that
    many vehicles (``--count``, system ids 1..count) on the same two links, started once every
    one of them has sent its heartbeat.
    """

    def __init__(self, workdir: str | os.PathLike, speedup: float | str = 10, seed: int = 0,
                 params: dict[str, float] | None = None, config: str | os.PathLike | None = None,
                 extra_args: tuple[str, ...] = (), count: int = 1) -> None:
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.speedup, self.seed, self.params, self.config = speedup, seed, params or {}, config
        self.extra_args = extra_args
        self.count = count
        self.proc: subprocess.Popen | None = None
        self.conn: Any = None
        self.log_path = self.workdir / "vehicle.stderr"
        self.tlog_path = self.workdir / "vehicle.tlog"
        self.api_port = free_udp_port()

    @property
    def api_url(self) -> str:
        """The pymavlink connection string for the code under test (it sends first)."""
        return f"udpout:127.0.0.1:{self.api_port}"

    @property
    def mavsdk_url(self) -> str:
        """The same endpoint as a MAVSDK connection URL."""
        return f"udpout://127.0.0.1:{self.api_port}"

    def start(self, heartbeat_timeout_s: float = 20.0) -> VehicleProcess:
        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
        gcs_port = self.conn.port.getsockname()[1]
        args = [sys.executable, "-m", "mavhexa", "--link", f"udpout:127.0.0.1:{gcs_port}",
                "--link", f"udpin:127.0.0.1:{self.api_port}", "--speedup", str(self.speedup),
                "--seed", str(self.seed), "--no-ws", "--log", str(self.tlog_path), *self.extra_args]
        if self.params:  # one file per vehicle of a swarm, the same values
            text = "".join(f"{k} {v!r}\n" for k, v in self.params.items())
            name = "vehicle-{sysid}.parm" if self.count > 1 else "vehicle.parm"
            for sysid in range(1, self.count + 1):
                (self.workdir / name.replace("{sysid}", str(sysid))).write_text(text)
            args += ["--params", str(self.workdir / name)]
        if self.config:
            args += ["--config", str(self.config)]
        if self.count > 1:
            args += ["--count", str(self.count)]
        self._stderr = open(self.log_path, "wb")
        self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=self._stderr,
                                     stderr=subprocess.STDOUT)
        heard: set[int] = set()
        deadline = time.monotonic() + heartbeat_timeout_s
        while len(heard) < self.count and time.monotonic() < deadline:
            hb = self.conn.recv_match(type="HEARTBEAT", blocking=True,
                                      timeout=max(0.0, deadline - time.monotonic()))
            if hb is not None:
                heard.add(hb.get_srcSystem())
        if len(heard) < self.count:
            self.stop()
            raise RuntimeError(f"{self.count - len(heard)} of {self.count} vehicles sent no "
                               f"heartbeat within {heartbeat_timeout_s:g} s; their output: "
                               f"{self.log_path.read_text(errors='replace')[-2000:]}")
        self.conn.target_system = min(heard)
        return self

    def stop(self, timeout_s: float = 10.0) -> int | None:
        """SIGTERM (a clean shutdown that flushes the tlog), then SIGKILL if it hangs."""
        code = None
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                code = self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                code = self.proc.wait()
        elif self.proc is not None:
            code = self.proc.returncode
        if self.conn is not None:
            self.conn.close()
            self.conn = None
        if getattr(self, "_stderr", None):
            self._stderr.close()
        return code

    def __enter__(self) -> VehicleProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

