"""Hostile peers: one scenario per finding of the hostile review, each measured on a vehicle.

Every scenario runs against a real ``python -m mavhexa`` process on 127.0.0.1 with free ports
(the GCS-failsafe one, pure logic, in lockstep), is bounded in time and stops by itself. Its
entry has the figures and ``ok``, which depends on *behaviour* only (what was refused, what
was answered, what the files hold); timings are figures, never checks.

====================  =============================================================
scenario              finding (now fixed) and what must hold
====================  =============================================================
setup_signing_48bit   SETUP_SIGNING with initial_timestamp 2**64-1 killed a keyless
                      vehicle; now refused (untrusted: "not from a trusted link";
                      trusted link: "beyond 48 bits") and the vehicle goes on
setup_signing_lockout a stranger's unsigned SETUP_SIGNING locked the owner out; now
                      refused, and the owner sets and clears a key over a trusted link
write_failures        a full disk (--log, --params) or a removed --params folder
                      crashed it; now it flies on, says so, refuses to arm, recovers
peer_table            junk from 17 source ports pushed the GCS off a udpin link; now
                      only valid frames make peers and a live peer is never evicted
gcs_failsafe_sysid    any GCS-typed heartbeat kept FS_GCS quiet; now only SYSID_MYGCS
statustext_flood      2000 unsupported requests sent 2000 warnings to every peer; now
                      rate-limited per cause and overall, every request still answered
param_save_load       parameter saves blocked the loop (7.1 % late ticks at 440/s);
                      now saved off the loop, coalesced
param_file_roundtrip  a saved file could refuse to load (%.9g); every parameter at both
                      limits survives a restart
dashboard             a 400-digit integer raised OverflowError; 1100 idle TCP
                      connections used up 1024 descriptors
====================  =============================================================

``python -m ground_tools.robustness.hostile --param-flood PORT --rate R --seconds S`` is the
second process of ``param_save_load``: it sends PARAM_SETs of one parameter (1001, 1002, ...)
and prints "sent newest".
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import json
import math
import os
import resource
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import traceback
from collections import Counter
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ground_tools.robustness.load import SUMMARY
from mavhexa.core.autopilot import ratelimit
from mavhexa.core.autopilot.params import ParamRegistry, Tree
from mavhexa.core.link.signing import KEY_LEN, frame_signature, timestamp_from_unix
from mavhexa.shell.paramfile import load_file
from mavhexa.shell.udp import PEERS_MAX
from mavhexa.testing.process import free_udp_port

m = mavlink
OPERATOR_KEY = bytes(range(1, 33))
STRANGER_KEY = bytes(range(150, 182))
ZERO_KEY = bytes(KEY_LEN)
START_S = 20.0          # a vehicle must send its first HEARTBEAT within this (wall)
ANSWER_S = 3.0          # a request must be answered within this (wall)
STATUSTEXT_LEN = 50
FORCE_ARM = 21196       # COMPONENT_ARM_DISARM param2: skip the pre-arm checks
GUIDED, LOITER = 4, 5  # ArduCopter mode numbers
REGISTRY = ParamRegistry()


# --------------------------------------------------------------------------- the client side


class _Out:
    """pymavlink's ``file``: every frame it packs is one datagram to the peer's destination."""

    def __init__(self, peer: Peer) -> None:
        self.peer = peer

    def write(self, buf: bytes) -> None:
        self.peer.send_raw(bytes(buf))


class Peer:
    """A MAVLink endpoint on a plain UDP socket: ``mav`` sends (``mav.heartbeat_send(...)``),
    everything received is recorded: counts by type, the last message of each type, every
    STATUSTEXT (chunks joined), and a numbered log to wait on.

    ``dest_port``: the vehicle's udpin port; None for a udpout link, where the destination is
    learnt from the vehicle's first datagram.
    """

    LOG_MAX = 200_000

    def __init__(self, name: str, sysid: int = 255, compid: int = 190,
                 dest_port: int | None = None) -> None:
        self.name = name
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.dest = None if dest_port is None else ("127.0.0.1", dest_port)
        self.mav = mavlink.MAVLink(_Out(self), sysid, compid)
        self.parser = mavlink.MAVLink(None, 255, 0)
        self.parser.robust_parsing = True
        self.counts: Counter[str] = Counter()
        self.last: dict[str, Any] = {}
        self.last_frame: dict[str, bytes] = {}
        self.texts: list[tuple[float, str]] = []
        self.log: list[Any] = []
        self.datagrams = 0
        self.send_errors = 0
        self._chunks: dict[int, list[str]] = {}

    def send_raw(self, data: bytes) -> None:
        if self.dest is None:
            raise RuntimeError(f"{self.name}: no destination yet (the vehicle has not spoken)")
        try:
            self.sock.sendto(data, self.dest)
        except OSError:
            self.send_errors += 1

    def read_ready(self) -> None:
        """Everything queued on the socket, now."""
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # an ICMP error of an earlier send: nothing more to read now
                return
            if self.dest is None:
                self.dest = addr
            self.datagrams += 1
            self.parser.buf, self.parser.buf_index = bytearray(), 0
            for msg in self.parser.parse_buffer(data) or []:
                self._record(msg, data)

    def _record(self, msg: Any, frame: bytes) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.counts[kind] += 1
            return
        self.counts[kind] += 1
        self.last[kind] = msg
        self.last_frame[kind] = frame
        if kind == "STATUSTEXT":
            text = self._join(msg)
            if text is not None:
                self.texts.append((time.monotonic(), text))
        if kind not in ("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "SERVO_OUTPUT_RAW",
                        "DEBUG_FLOAT_ARRAY", "NAMED_VALUE_FLOAT") and len(self.log) < self.LOG_MAX:
            self.log.append(msg)

    def _join(self, msg: Any) -> str | None:
        """A whole text: a STATUSTEXT, or the last chunk of a long one (id != 0)."""
        text = msg.text if isinstance(msg.text, str) else msg.text.decode("ascii", "replace")
        if not getattr(msg, "id", 0):
            return text
        parts = self._chunks.setdefault(msg.id, [])
        parts.append(text)
        if len(text) < STATUSTEXT_LEN:
            return "".join(self._chunks.pop(msg.id))
        return None

    def mark(self) -> tuple[int, int]:
        """Where the log and the texts are now (for :meth:`find` and :meth:`said`)."""
        return len(self.log), len(self.texts)

    def find(self, kind: str, cond: Callable[[Any], bool] = lambda _m: True,
             since: tuple[int, int] = (0, 0)) -> Any:
        return next((x for x in self.log[since[0]:] if x.get_type() == kind and cond(x)), None)

    def said(self, words: str, since: tuple[int, int] = (0, 0)) -> str | None:
        return next((t for _, t in self.texts[since[1]:] if words in t), None)

    def said_at(self, words: str, since: tuple[int, int] = (0, 0)) -> float | None:
        """When (monotonic wall time) the first text containing ``words`` came."""
        return next((when for when, t in self.texts[since[1]:] if words in t), None)

    def texts_since(self, since: tuple[int, int]) -> list[str]:
        return [t for _, t in self.texts[since[1]:]]

    def command(self, cmd: int, *params: float, target: int = 1) -> None:
        p = ([float(v) for v in params] + [0.0] * 7)[:7]
        self.mav.command_long_send(target, 1, cmd, 0, *p)

    def close(self) -> None:
        self.sock.close()


def pump(peers: Iterable[Peer], seconds: float, until: Callable[[], bool] | None = None) -> bool:
    """Receive on every peer for up to ``seconds`` (wall); True as soon as ``until()`` holds."""
    peers = list(peers)
    by_fd = {p.sock.fileno(): p for p in peers}
    end = time.monotonic() + seconds
    while True:
        if until is not None and until():
            return True
        left = end - time.monotonic()
        if left <= 0:
            return until is not None and until()
        ready, _, _ = select.select(list(by_fd), [], [], min(left, 0.05))
        for fd in ready:
            by_fd[fd].read_ready()


def ack_of(peer: Peer, peers: Iterable[Peer], cmd: int, since: tuple[int, int],
           seconds: float = ANSWER_S) -> Any:
    """The COMMAND_ACK for ``cmd`` that ``peer`` got after ``since`` (None: none in time)."""
    pump(peers, seconds, lambda: peer.find("COMMAND_ACK", lambda a: a.command == cmd, since) is not None)
    return peer.find("COMMAND_ACK", lambda a: a.command == cmd, since)


def do(peer: Peer, peers: Iterable[Peer], cmd: int, *params: float, seconds: float = ANSWER_S) -> int | None:
    """Send a COMMAND_LONG from ``peer``; its result (None: not answered)."""
    since = peer.mark()
    peer.command(cmd, *params)
    ack = ack_of(peer, peers, cmd, since, seconds)
    return None if ack is None else ack.result


def wait_text(peer: Peer, peers: Iterable[Peer], words: str, since: tuple[int, int],
              seconds: float = ANSWER_S) -> str | None:
    pump(peers, seconds, lambda: peer.said(words, since) is not None)
    return peer.said(words, since)


def signed_with(frame: bytes, key: bytes) -> bool:
    """Whether a MAVLink 2 frame carries a good signature for ``key``."""
    return (len(frame) > 25 and frame[0] == m.PROTOCOL_MARKER_V2 and bool(frame[2] & 1)
            and frame_signature(key, frame[:-6]) == frame[-6:])


def sign(mav: Any, key: bytes | None) -> None:
    """Make a pymavlink sender sign with ``key`` (None: unsigned), from the wall clock on."""
    mav.signing.secret_key, mav.signing.sign_outgoing = key, key is not None
    mav.signing.timestamp, mav.signing.link_id = timestamp_from_unix(time.time()), 0


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# --------------------------------------------------------------------------- the vehicle side


class Vehicle:
    """``python -m mavhexa`` with exactly ``links`` (connection strings), output to a file.

    ``fd_limit``: the child's RLIMIT_NOFILE soft limit (the common default 1024, whatever this
    process has raised its own to).
    """

    def __init__(self, workdir: str | os.PathLike, links: list[str], *, speedup: float | str = 1,
                 extra: tuple[str, ...] = (), fd_limit: int | None = None, ws: bool = False) -> None:
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.out_path = self.workdir / f"vehicle-{free_udp_port()}.out"
        args = [sys.executable, "-m", "mavhexa", *(a for url in links for a in ("--link", url)),
                "--speedup", str(speedup), *(() if ws else ("--no-ws",)), *extra]
        self.args = args
        preexec = None
        if fd_limit is not None:
            def preexec() -> None:
                hard = resource.getrlimit(resource.RLIMIT_NOFILE)[1]
                resource.setrlimit(resource.RLIMIT_NOFILE, (fd_limit, hard))
        self._out = open(self.out_path, "wb")  # noqa: SIM115 - closed by stop()
        self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=self._out,
                                     stderr=subprocess.STDOUT, preexec_fn=preexec)
        self.code: int | None = None

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    @property
    def output(self) -> str:
        try:
            return self.out_path.read_text(errors="replace")
        except OSError:
            return ""

    def fds(self) -> int | None:
        """Descriptors the process holds now (Linux, same user)."""
        try:
            return len(os.listdir(f"/proc/{self.proc.pid}/fd"))
        except OSError:
            return None

    def stop(self, timeout_s: float = 15.0) -> int | None:
        """SIGTERM (a clean stop: the tlog and the parameters are flushed), SIGKILL if it hangs;
        the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.code = self.proc.returncode
        if not self._out.closed:
            self._out.close()
        return self.code

    def summary(self) -> dict:
        """Ticks, late ticks and datagrams from the stop summary ("N ticks, M late, ...")."""
        found = SUMMARY.search(self.output)
        if not found:
            return {}
        ticks, late, slips, datagrams = (int(found[i]) for i in (1, 2, 3, 4))
        return {"ticks": ticks, "late_ticks": late, "slips": slips, "datagrams": datagrams,
                "late_fraction": round(late / ticks, 5) if ticks else None}

    def tracebacks(self) -> int:
        return self.output.count("Traceback")

    def cpu_s(self) -> float | None:
        """CPU seconds (user + system) the process has used so far (Linux)."""
        try:
            fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, ValueError, IndexError):
            return None


def started(vehicle: Vehicle, peer: Peer, peers: Iterable[Peer] | None = None) -> None:
    """Wait for the vehicle's first HEARTBEAT at ``peer`` (a udpout link); RuntimeError if none."""
    if not pump(peers or [peer], START_S, lambda: peer.counts["HEARTBEAT"] > 0 or not vehicle.alive):
        raise RuntimeError(f"no heartbeat within {START_S:g} s: {vehicle.output[-1500:]}")
    if not vehicle.alive:
        raise RuntimeError(f"the vehicle exited ({vehicle.proc.returncode}): {vehicle.output[-1500:]}")


def sys_status(peer: Peer, peers: Iterable[Peer]) -> Any:
    """A fresh SYS_STATUS (asked for with REQUEST_MESSAGE, read-only: never refused)."""
    since = peer.mark()
    peer.command(m.MAV_CMD_REQUEST_MESSAGE, m.MAVLINK_MSG_ID_SYS_STATUS)
    pump(peers, ANSWER_S, lambda: peer.find("SYS_STATUS", since=since) is not None)
    return peer.find("SYS_STATUS", since=since)


def errors_of(status: Any) -> dict | None:
    if status is None:
        return None
    return {"errors_comm": status.errors_comm, "errors_count1": status.errors_count1,
            "errors_count2": status.errors_count2, "errors_count3": status.errors_count3,
            "errors_count4": status.errors_count4}


def _entry(name: str, finding: str, problems: list[str], **figures: Any) -> dict:
    return {"scenario": name, "finding": finding, "ok": not problems, "problems": problems, **figures}


def _r(v: float | None, digits: int = 2) -> float | None:
    return None if v is None else round(float(v), digits)


# --------------------------------------------------------------------------- 1, 2, 6: one bench


class Bench:
    """One keyless vehicle at real time with three links: the operator's GCS (``gcs``, udpout,
    system 255), a stranger's port (``stranger``, udpin, system 250) and the operator's own
    trusted link (``usb``, ``udpin:...,trusted``, system 255, component 191)."""

    def __init__(self, workdir: str | os.PathLike) -> None:
        self.gcs = Peer("gcs", 255)
        api, usb = free_udp_port(), free_udp_port()
        self.stranger = Peer("stranger", 250, dest_port=api)
        self.usb = Peer("usb", 255, 191, dest_port=usb)
        self.vehicle = Vehicle(workdir, [f"udpout:127.0.0.1:{self.gcs.port}", f"udpin:127.0.0.1:{api}",
                                         f"udpin:127.0.0.1:{usb},trusted"])
        self.peers = [self.gcs, self.stranger, self.usb]
        try:
            started(self.vehicle, self.gcs, self.peers)
        except BaseException:
            self.close()
            raise

    def close(self) -> int | None:
        code = self.vehicle.stop()
        for p in self.peers:
            p.close()
        return code


def setup_signing_48bit(bench: Bench) -> dict:
    """Finding 1: SETUP_SIGNING with initial_timestamp 2**64-1 from an unsigned stranger, then
    from the trusted link; the vehicle must refuse both and go on."""
    gcs, stranger, usb, peers = bench.gcs, bench.stranger, bench.usb, bench.peers
    problems = []
    since = gcs.mark()
    stranger.mav.setup_signing_send(1, 1, list(STRANGER_KEY), 2**64 - 1)
    untrusted = wait_text(gcs, peers, "SETUP_SIGNING refused", since)
    since = gcs.mark()
    usb.mav.setup_signing_send(1, 1, list(OPERATOR_KEY), 2**64 - 1)
    trusted = wait_text(gcs, peers, "SETUP_SIGNING", since)
    hb0, t0 = gcs.counts["HEARTBEAT"], time.monotonic()
    pump(peers, 2.0)
    heartbeats = gcs.counts["HEARTBEAT"] - hb0
    alive = bench.vehicle.alive
    status = sys_status(gcs, peers)
    faults = None if status is None else status.errors_count4
    # still keyless and obeyed: an unsigned mode change from the GCS
    mode_result = do(gcs, peers, m.MAV_CMD_DO_SET_MODE, 1, LOITER)
    hb = gcs.last.get("HEARTBEAT")
    signed = hb is not None and bool(gcs.last_frame["HEARTBEAT"][2] & 1)
    if untrusted is None or "not from a trusted link" not in untrusted:
        problems.append(f"the stranger's SETUP_SIGNING was not refused as untrusted: {untrusted!r}")
    if trusted is None or "beyond 48 bits" not in trusted:
        problems.append(f"the trusted link's SETUP_SIGNING was not refused for its timestamp: {trusted!r}")
    if not alive:
        problems.append(f"the vehicle exited: {bench.vehicle.output[-800:]}")
    if heartbeats < 1:
        problems.append("no HEARTBEAT in the next 2 s")
    if faults != 0:
        problems.append(f"SYS_STATUS errors_count4 (internal faults) = {faults}")
    if signed or mode_result != m.MAV_RESULT_ACCEPTED:
        problems.append(f"a key was set after all (signed telemetry {signed}, mode change {mode_result})")
    return _entry("setup_signing_48bit", "SETUP_SIGNING initial_timestamp 2**64-1 killed a keyless vehicle",
                  problems, stranger_text=untrusted, trusted_text=trusted, process_alive=alive,
                  heartbeats_in_2_s=heartbeats, listened_s=_r(time.monotonic() - t0),
                  internal_faults=faults, still_keyless=not signed)


def setup_signing_lockout(bench: Bench) -> dict:
    """Finding 2: a stranger's unsigned SETUP_SIGNING on a keyless vehicle; the owner sets a key
    over the trusted link, the stranger tries again, the owner clears it (all-zero key)."""
    gcs, stranger, usb, peers = bench.gcs, bench.stranger, bench.usb, bench.peers
    problems: list[str] = []
    stranger_tries = stranger_refused = 0
    operator_cmds = operator_ok = 0

    def operator(peer: Peer, mode: int) -> bool:
        nonlocal operator_cmds, operator_ok
        operator_cmds += 1
        seen = gcs.mark()
        result = do(peer, peers, m.MAV_CMD_DO_SET_MODE, 1, mode)
        moved = result == m.MAV_RESULT_ACCEPTED and pump(
            peers, 2.0, lambda: gcs.find("HEARTBEAT", lambda hb: hb.custom_mode == mode, seen) is not None)
        operator_ok += moved
        return moved

    # a) keyless: the stranger tries to put its key on the vehicle
    since = gcs.mark()
    stranger.mav.setup_signing_send(1, 1, list(STRANGER_KEY), timestamp_from_unix(time.time()))
    stranger_tries += 1
    text = wait_text(gcs, peers, "SETUP_SIGNING", since)
    refused_a = text is not None and "not from a trusted link" in text
    stranger_refused += refused_a
    pump(peers, 0.3)
    keyless = not bool(gcs.last_frame["HEARTBEAT"][2] & 1)
    if not refused_a or not keyless:
        problems.append(f"the stranger's SETUP_SIGNING was not refused ({text!r}, keyless {keyless})")
    if not operator(gcs, GUIDED) or not operator(gcs, LOITER):
        problems.append("the operator's GCS could not change mode after the stranger's attempt")

    # b) the owner sets a key over the trusted link, unsigned
    since = gcs.mark()
    usb.mav.setup_signing_send(1, 1, list(OPERATOR_KEY), timestamp_from_unix(time.time()))
    key_set = wait_text(gcs, peers, "Signing key set", since)
    if key_set is None:
        problems.append(f"the trusted link could not set a key: {gcs.texts_since(since)}")
    before = errors_of(sys_status(usb, peers)) or {}
    # the stranger again: its own key, the all-zero key (signing off), a command; unsigned and
    # signed with its own key
    for key in (None, STRANGER_KEY):
        sign(stranger.mav, key)
        stranger.mav.setup_signing_send(1, 1, list(STRANGER_KEY), timestamp_from_unix(time.time()))
        stranger.mav.setup_signing_send(1, 1, list(ZERO_KEY), 0)
        stranger.command(m.MAV_CMD_DO_SET_MODE, 1, GUIDED)
        stranger_tries += 3
    sign(stranger.mav, None)
    pump(peers, 0.5)
    after = errors_of(sys_status(usb, peers)) or {}
    counted = after.get("errors_count2", 0) - before.get("errors_count2", 0)
    still_ours = signed_with(usb.last_frame.get("SYS_STATUS", b""), OPERATOR_KEY)  # the fresh one
    mode_now = gcs.last["HEARTBEAT"].custom_mode
    if still_ours and mode_now != GUIDED:
        stranger_refused += min(counted, 6)
    if counted < 6 or not still_ours or mode_now == GUIDED:
        problems.append(f"the stranger's 6 frames with a key set: {counted} refused, the vehicle signs "
                        f"with the owner's key {still_ours}, mode {mode_now}")
    # the owner, unsigned over the trusted link, is obeyed with the key set
    if not operator(usb, GUIDED):
        problems.append("the owner's unsigned command over the trusted link was not obeyed")
    # ... and recovers: the all-zero key over the trusted link, unsigned
    since = gcs.mark()
    usb.mav.setup_signing_send(1, 1, list(ZERO_KEY), 0)
    off = wait_text(gcs, peers, "Signing off", since)
    pump(peers, 0.3)
    if off is None:
        problems.append(f"the owner could not clear the key: {gcs.texts_since(since)}")
    if not operator(gcs, LOITER):
        problems.append("the operator's GCS was not obeyed again after the key was cleared")
    return _entry("setup_signing_lockout", "a stranger's unsigned SETUP_SIGNING locked the owner out",
                  problems,
                  stranger_attempts=stranger_tries, stranger_refused=stranger_refused,
                  refused_frames_counted_errors_count2=counted, operator_commands=operator_cmds,
                  operator_accepted=operator_ok, key_set_over_trusted_link=key_set is not None,
                  cleared_over_trusted_link=off is not None, stranger_text=text)


def statustext_flood(bench: Bench, window: int = 32) -> dict:
    """Finding 6: 2000 REQUEST_MESSAGE for an unsupported id, 500 PARAM_SET of distinct unknown
    names and 500 out-of-range PARAM_SETs from a stranger; what the operator's GCS hears."""
    gcs, stranger, peers = bench.gcs, bench.stranger, bench.peers
    problems: list[str] = []
    # 1: 2000 unsupported requests, at most `window` unanswered at a time
    since_g, since_s = gcs.mark(), stranger.mark()
    acks = _windowed(stranger, peers, 2000, window,
                     lambda: stranger.command(m.MAV_CMD_REQUEST_MESSAGE, 9999),
                     lambda: sum(1 for x in stranger.log[since_s[0]:] if x.get_type() == "COMMAND_ACK"
                                 and x.command == m.MAV_CMD_REQUEST_MESSAGE))
    t1 = time.monotonic()
    pump(peers, 0.3)
    warnings1 = [t for t in gcs.texts_since(since_g) if "9999" in t]
    dur1 = _span(gcs, since_g, t1)
    bound1 = 1 + math.ceil(dur1 / ratelimit.PER_CAUSE_S) + 1
    if acks != 2000:
        problems.append(f"{acks} of 2000 REQUEST_MESSAGE answered")
    if not 1 <= len(warnings1) <= bound1:
        problems.append(f"{len(warnings1)} warnings for one cause in {dur1:.1f} s (allowed 1..{bound1})")

    # 2: 500 distinct unknown names; a PARAM_REQUEST_READ after each 25 paces it (and is answered)
    since_g, since_s = gcs.mark(), stranger.mark()
    t0 = time.monotonic()
    reads = 0
    for batch in range(20):
        for i in range(25):
            n = batch * 25 + i
            name = f"NOPE_{chr(65 + n % 26)}{chr(65 + n // 26 % 26)}{n}"
            stranger.mav.param_set_send(1, 1, name.encode(), 1.0, m.MAV_PARAM_TYPE_REAL32)
        mark = stranger.mark()
        stranger.mav.param_request_read_send(1, 1, b"SIM_MASS", -1)
        reads += pump(peers, ANSWER_S, lambda mk=mark: stranger.find("PARAM_VALUE", since=mk) is not None)
    pump(peers, 0.3)
    t2 = time.monotonic()
    unknown_texts = [t for t in gcs.texts_since(since_g) if "unknown parameter" in t]
    dur2 = t2 - t0
    bound2 = ratelimit.BURST + math.ceil(dur2 * ratelimit.RATE_HZ) + 1
    if len(unknown_texts) > bound2 or reads != 20:
        problems.append(f"unknown names: {len(unknown_texts)} texts (bound {bound2}), "
                        f"{reads}/20 reads answered")

    # 3: 500 out-of-range PARAM_SETs over every parameter in turn: each answered with PARAM_VALUE
    defs = [p for p in REGISTRY.defs if p.hi is not None]
    since_g, since_s = gcs.mark(), stranger.mark()
    t0 = time.monotonic()
    sent = 0

    def bad_set() -> None:
        nonlocal sent
        p = defs[sent % len(defs)]
        stranger.mav.param_set_send(1, 1, p.name.encode(), float(p.hi) + max(1.0, abs(float(p.hi))),
                                    p.mav_type)
        sent += 1
    answered = _windowed(stranger, peers, 500, window, bad_set,
                         lambda: sum(1 for x in stranger.log[since_s[0]:] if x.get_type() == "PARAM_VALUE"))
    pump(peers, 0.3)
    t3 = time.monotonic()
    refused_texts = [t for t in gcs.texts_since(since_g) if "refused" in t]
    dur3 = t3 - t0
    bound3 = ratelimit.BURST + math.ceil(dur3 * ratelimit.RATE_HZ) + 1
    if answered != 500 or len(refused_texts) > bound3:
        problems.append(f"out of range: {answered}/500 PARAM_VALUE, {len(refused_texts)} texts "
                        f"(bound {bound3})")
    values = REGISTRY.values(Tree())  # nothing before changed a parameter
    changed = [x.param_id for x in stranger.log[since_s[0]:] if x.get_type() == "PARAM_VALUE"
               and not _same32(x.param_value, values.get(x.param_id, x.param_value))]
    if changed:
        problems.append(f"out-of-range values were taken: {sorted(set(changed))[:5]}")
    return _entry("statustext_flood", "2000 unsupported REQUEST_MESSAGE sent 2000 warnings to every peer",
                  problems,
                  unsupported_requests=2000, command_acks=acks, operator_warnings=len(warnings1),
                  warnings_allowed=f"1..{bound1}", requests_s=_r(dur1),
                  unknown_param_sets=500, operator_unknown_texts=len(unknown_texts),
                  unknown_texts_bound=bound2, unknown_s=_r(dur2), paced_reads_answered=reads,
                  out_of_range_sets=500, param_values=answered, operator_refused_texts=len(refused_texts),
                  refused_texts_bound=bound3, out_of_range_s=_r(dur3),
                  note="an unknown name gets no PARAM_VALUE (as ArduPilot): 25 of them, then a "
                       "PARAM_REQUEST_READ that must be answered")


def _span(peer: Peer, since: tuple[int, int], end: float) -> float:
    """Wall seconds from the first text after ``since`` (or now) to ``end``."""
    first = peer.texts[since[1]][0] if len(peer.texts) > since[1] else end
    return max(end - first, 0.0)


def _windowed(peer: Peer, peers: list[Peer], n: int, window: int, send: Callable[[], None],
              answered: Callable[[], int], stall_s: float = ANSWER_S) -> int:
    """``send()`` ``n`` times, at most ``window`` unanswered at once; the answers counted."""
    sent, got, last_progress = 0, 0, time.monotonic()
    while True:
        while sent < n and sent - got < window:
            send()
            sent += 1
        pump(peers, 0.01)
        now_got = answered()
        if now_got > got:
            got, last_progress = now_got, time.monotonic()
        if got >= n or time.monotonic() - last_progress > stall_s:
            return got


def _same32(a: float, b: float) -> bool:
    return bool(np.float32(a) == np.float32(b))


def bench_scenarios(full: bool = False) -> list[dict]:
    """Findings 1, 2 and 6 on one vehicle (in that order: 6 empties the text bucket)."""
    with tempfile.TemporaryDirectory(prefix="hostile-bench-") as tmp:
        bench = Bench(tmp)
        out = []
        try:
            for fn in (setup_signing_48bit, setup_signing_lockout, statustext_flood):
                out.append(_guard(fn.__name__, fn, bench))
        finally:
            code = bench.close()
            tracebacks = bench.vehicle.tracebacks()
        for e in out:
            e["vehicle_exit_status"] = code
            e["vehicle_tracebacks"] = tracebacks
            if tracebacks:
                e["ok"] = False
                e["problems"].append(f"{tracebacks} traceback(s) in the vehicle's output")
    return out


# --------------------------------------------------------------------------- 3: write failures


@contextlib.contextmanager
def small_disk(size: str = "256k"):
    """A tmpfs of ``size`` mounted on a fresh folder (root only); yields (folder, None), or
    (folder, reason) with a plain folder when mounting is not permitted."""
    folder = Path(tempfile.mkdtemp(prefix="hostile-disk-"))
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                          capture_output=True, text=True)
    mounted = proc.returncode == 0
    try:
        yield folder, None if mounted else (proc.stderr.strip() or f"mount exit {proc.returncode}")
    finally:
        if mounted:
            if subprocess.run(["umount", str(folder)], capture_output=True).returncode != 0:
                subprocess.run(["umount", "-l", str(folder)], capture_output=True)
        shutil.rmtree(folder, ignore_errors=True)


def fill(folder: Path) -> int:
    """Write a filler file in ``folder`` until the disk is full; the bytes written."""
    written = 0
    with open(folder / "filler", "ab", buffering=0) as fh:
        for size in (1 << 16, 4096, 256, 1):
            chunk = bytes(size)
            while True:
                try:
                    n = fh.write(chunk)
                except OSError as exc:
                    if exc.errno != errno.ENOSPC:
                        raise
                    break
                if not n:
                    break
                written += n
    return written


class Flight:
    """What the GCS sees of the flight: mode, armed, altitude, simulation time."""

    def __init__(self, gcs: Peer) -> None:
        self.gcs = gcs

    @property
    def armed(self) -> bool:
        hb = self.gcs.last.get("HEARTBEAT")
        return hb is not None and bool(hb.base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self) -> int | None:
        hb = self.gcs.last.get("HEARTBEAT")
        return None if hb is None else hb.custom_mode

    @property
    def alt_m(self) -> float | None:
        g = self.gcs.last.get("GLOBAL_POSITION_INT")
        return None if g is None else g.relative_alt / 1000.0

    @property
    def sim_s(self) -> float | None:
        a = self.gcs.last.get("ATTITUDE")
        return None if a is None else a.time_boot_ms / 1000.0


def _param_set(peer: Peer, name: str, value: float) -> None:
    p = REGISTRY.defs[REGISTRY.index[name]]
    peer.mav.param_set_send(1, 1, name.encode(), float(value), p.mav_type)


def _file_value(path: Path, name: str) -> float | None:
    try:
        return {n: v for _, n, v in load_file(path)}.get(name)
    except Exception:  # noqa: BLE001 - a file that does not parse has no value
        return None


def _file_whole(path: Path) -> bool:
    try:
        rows = load_file(path)
    except Exception:  # noqa: BLE001
        return False
    return set(REGISTRY.index) <= {n for _, n, _v in rows}


def _tlog_check(path: Path) -> dict:
    log = mavutil.mavlink_connection(str(path))
    count = bad = 0
    while (msg := log.recv_match()) is not None:
        count += 1
        bad += msg.get_type() == "BAD_DATA"
    log.close()
    return {"tlog_messages": count, "tlog_bad_records": bad}


def write_failures(full: bool = False) -> dict:
    """Finding 3: a full disk under --log and --params (on a small tmpfs), then a --params
    folder removed; the vehicle flies on, says so, refuses to arm, and recovers."""
    fly_s = 10.0 if full else 2.0
    problems: list[str] = []
    figures: dict = {}
    with small_disk() as (disk, why_not):
        if why_not is None:
            figures["disk"] = "tmpfs 256k"
            figures.update(_full_disk(disk, fly_s, problems))
        else:
            figures["disk"] = f"mount not permitted ({why_not}): --log /dev/full, params in a removed folder"
            figures.update(_dev_full(disk, fly_s, problems))
    figures.update(_removed_folder(problems))
    return _entry("write_failures", "--log on a full disk, --params on a full disk or in a removed folder "
                  "crashed the vehicle", problems, **figures)


def _storage_episode(vehicle: Vehicle, gcs: Peer, disk: Path, tlog: Path, parm: Path, value: float,
                     label: str, problems: list[str], flight: Flight, fly_s: float = 0.0) -> dict:
    """Fill ``disk``; the texts, an arming attempt (on the ground) or ``fly_s`` of flight, then
    free it and time the recovery."""
    peers = [gcs]
    out: dict = {}
    since = gcs.mark()
    t_fill = time.monotonic()
    out["filler_bytes"] = fill(disk)
    log_text = wait_text(gcs, peers, "Log write failed", since, 5.0)
    out["log_failed_after_s"] = _after(gcs, "Log write failed", since, t_fill)
    _param_set(gcs, "BATT_LOW_TIMER", value)
    par_text = wait_text(gcs, peers, "Parameters write failed", since, 5.0)
    out["log_text"], out["params_text"] = log_text, par_text
    if log_text is None or par_text is None:
        problems.append(f"{label}: texts {gcs.texts_since(since)}")
    if flight.armed:
        t0, sim0 = time.monotonic(), flight.sim_s
        alts = []
        while time.monotonic() - t0 < fly_s:
            pump(peers, 0.1)
            if flight.alt_m is not None:
                alts.append(flight.alt_m)
        out["flew_on_s_wall"] = _r(time.monotonic() - t0)
        out["flew_on_s_sim"] = _r((flight.sim_s or 0.0) - (sim0 or 0.0))
        out["alt_min_max_m"] = [_r(min(alts)), _r(max(alts))] if alts else None
        out["still_flying"] = flight.armed and flight.mode == GUIDED and bool(alts) and min(alts) > 1.0
        if not out["still_flying"] or not vehicle.alive:
            problems.append(f"{label}: stopped flying (armed {flight.armed}, mode {flight.mode}, "
                            f"alt {out['alt_min_max_m']}, alive {vehicle.alive})")
    else:
        since_arm = gcs.mark()
        result = do(gcs, peers, m.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        prearm = wait_text(gcs, peers, "PreArm", since_arm, 1.0)
        out["arm_result"], out["prearm_text"] = result, prearm
        if result == m.MAV_RESULT_ACCEPTED or prearm is None or "Log not writable" not in prearm \
                or "Parameters not writable" not in prearm:
            problems.append(f"{label}: arming with a full disk: result {result}, {prearm!r}")
    since = gcs.mark()
    t_free = time.monotonic()
    (disk / "filler").unlink()
    log_back = wait_text(gcs, peers, "Log written again", since, 5.0)
    par_back = wait_text(gcs, peers, "Parameters written again", since, 5.0)
    out["log_recovered_s"] = _after(gcs, "Log written again", since, t_free)
    out["params_recovered_s"] = _after(gcs, "Parameters written again", since, t_free)
    pump(peers, 0.2)
    out["params_file_value"] = _file_value(parm, "BATT_LOW_TIMER")
    if log_back is None or par_back is None or out["params_file_value"] != value:
        problems.append(f"{label}: no recovery: {gcs.texts_since(since)}, file {out['params_file_value']}")
    if not vehicle.alive:
        problems.append(f"{label}: the vehicle exited")
    return out


def _after(peer: Peer, words: str, since: tuple[int, int], t0: float) -> float | None:
    """Seconds from ``t0`` to the text containing ``words`` (None: it never came)."""
    when = peer.said_at(words, since)
    return None if when is None else _r(when - t0)


def _full_disk(disk: Path, fly_s: float, problems: list[str]) -> dict:
    with tempfile.TemporaryDirectory(prefix="hostile-out-") as tmp:  # its output: not on the disk
        return _full_disk_in(disk, fly_s, problems, tmp)


def _full_disk_in(disk: Path, fly_s: float, problems: list[str], workdir: str) -> dict:
    gcs = Peer("gcs", 255)
    tlog, parm = disk / "v.tlog", disk / "v.parm"
    vehicle = Vehicle(workdir, [f"udpout:127.0.0.1:{gcs.port}"], speedup=2,
                      extra=("--log", str(tlog), "--params", str(parm)))
    flight = Flight(gcs)
    out: dict = {}
    try:
        started(vehicle, gcs)
        out["on_the_ground"] = _storage_episode(vehicle, gcs, disk, tlog, parm, 11.0, "on the ground",
                                                problems, flight)
        if do(gcs, [gcs], m.MAV_CMD_DO_SET_MODE, 1, GUIDED) != 0 or \
                do(gcs, [gcs], m.MAV_CMD_COMPONENT_ARM_DISARM, 1) != 0:
            problems.append(f"arming refused after the recovery: {gcs.texts[-3:]}")
        else:
            gcs.command(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 4.0)
            pump([gcs], 15.0, lambda: (flight.alt_m or 0.0) > 3.5)
            out["in_flight"] = _storage_episode(vehicle, gcs, disk, tlog, parm, 12.0, "in flight",
                                                problems, flight, fly_s)
    finally:
        code = vehicle.stop()
        gcs.close()
    out["exit_status"] = code
    out["vehicle_tracebacks"] = vehicle.tracebacks()
    out.update(_tlog_check(tlog))
    out["params_file_whole"] = _file_whole(parm)
    if code != 0 or out["vehicle_tracebacks"] or out["tlog_bad_records"] or not out["params_file_whole"]:
        problems.append(f"full disk: exit {code}, {out['vehicle_tracebacks']} tracebacks, "
                        f"{out['tlog_bad_records']} bad tlog records, "
                        f"params whole {out['params_file_whole']}")
    return {"full_disk": out}


def _dev_full(folder: Path, fly_s: float, problems: list[str]) -> dict:
    """Without a mount: ``--log /dev/full`` (every write fails); arming is refused, a forced arm
    flies on. The log cannot recover there."""
    gcs = Peer("gcs", 255)
    vehicle = Vehicle(folder, [f"udpout:127.0.0.1:{gcs.port}"], speedup=2, extra=("--log", "/dev/full"))
    flight = Flight(gcs)
    out: dict = {}
    try:
        started(vehicle, gcs)
        since = gcs.mark()
        out["log_text"] = wait_text(gcs, [gcs], "Log write failed", since, 5.0)
        do(gcs, [gcs], m.MAV_CMD_DO_SET_MODE, 1, GUIDED)
        out["arm_result"] = do(gcs, [gcs], m.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        out["prearm_text"] = wait_text(gcs, [gcs], "PreArm", since, 1.0)
        do(gcs, [gcs], m.MAV_CMD_COMPONENT_ARM_DISARM, 1, FORCE_ARM)
        gcs.command(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 4.0)
        pump([gcs], 15.0, lambda: (flight.alt_m or 0.0) > 3.5)
        t0 = time.monotonic()
        pump([gcs], fly_s)
        out["flew_on_s_wall"] = _r(time.monotonic() - t0)
        out["still_flying"] = flight.armed and (flight.alt_m or 0.0) > 1.0 and vehicle.alive
        if out["log_text"] is None or out["arm_result"] == 0 or not out["still_flying"]:
            problems.append(f"/dev/full: {out}")
    finally:
        out["exit_status"] = vehicle.stop()
        gcs.close()
    return {"dev_full": out}


def _removed_folder(problems: list[str]) -> dict:
    """--params in a folder that is removed while the vehicle runs, then made again."""
    out: dict = {}
    with tempfile.TemporaryDirectory(prefix="hostile-params-") as tmp:
        sub = Path(tmp) / "sub"
        sub.mkdir()
        parm = sub / "v.parm"
        gcs = Peer("gcs", 255)
        vehicle = Vehicle(tmp, [f"udpout:127.0.0.1:{gcs.port}"], extra=("--params", str(parm)))
        peers = [gcs]
        try:
            started(vehicle, gcs)
            do(gcs, peers, m.MAV_CMD_DO_SET_MODE, 1, GUIDED)
            shutil.rmtree(sub)
            since = gcs.mark()
            t0 = time.monotonic()
            _param_set(gcs, "BATT_LOW_TIMER", 13.0)
            out["text"] = wait_text(gcs, peers, "Parameters write failed", since, 5.0)
            out["failed_after_s"] = _after(gcs, "Parameters write failed", since, t0)
            since_arm = gcs.mark()
            out["arm_result"] = do(gcs, peers, m.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            out["prearm_text"] = wait_text(gcs, peers, "PreArm", since_arm, 1.0)
            out["alive_while_failing"] = vehicle.alive
            t_back = time.monotonic()
            sub.mkdir()
            back = wait_text(gcs, peers, "Parameters written again", since, 5.0)
            out["recovered_s"] = _after(gcs, "Parameters written again", since, t_back)
            out["file_value"] = _file_value(parm, "BATT_LOW_TIMER")
            out["arm_after_recovery"] = do(gcs, peers, m.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            do(gcs, peers, m.MAV_CMD_COMPONENT_ARM_DISARM, 0)
            if (out["text"] is None or out["arm_result"] == 0 or not out["prearm_text"]
                    or "Parameters not writable" not in out["prearm_text"] or back is None
                    or out["file_value"] != 13.0 or out["arm_after_recovery"] != 0):
                problems.append(f"removed folder: {out}")
        finally:
            out["exit_status"] = vehicle.stop()
            out["vehicle_tracebacks"] = vehicle.tracebacks()
            gcs.close()
        if out["exit_status"] != 0 or out["vehicle_tracebacks"]:
            problems.append(f"removed folder: exit {out['exit_status']}, "
                            f"{out['vehicle_tracebacks']} tracebacks")
    return {"removed_folder": out}


# --------------------------------------------------------------------------- 4: the peer table


class Attackers:
    """17 sockets (one more than a link's peer table holds, the GCS besides) sending once a
    second each, spread over the second: one garbage byte (``junk``) or a valid HEARTBEAT."""

    COUNT = PEERS_MAX + 1

    def __init__(self, port: int, kind: str) -> None:
        self.kind, self.dest = kind, ("127.0.0.1", port)
        self.socks = []
        for _ in range(self.COUNT):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
            self.socks.append(s)
        self.mavs = [mavlink.MAVLink(None, 100 + i, 190) for i in range(self.COUNT)]
        self.received = [0] * self.COUNT
        self.sent = 0
        self._next = [time.monotonic() + i / self.COUNT for i in range(self.COUNT)]

    def tick(self) -> None:
        now = time.monotonic()
        for i, s in enumerate(self.socks):
            if now >= self._next[i]:
                self._next[i] += 1.0
                if self.kind == "junk":
                    data = bytes([(37 * self.sent + 11) % 256])
                else:
                    mav = self.mavs[i]
                    hb = mav.heartbeat_encode(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                    data = bytes(hb.pack(mav))
                    mav.seq = (mav.seq + 1) % 256
                with contextlib.suppress(OSError):
                    s.sendto(data, self.dest)
                self.sent += 1
            while True:
                try:
                    s.recv(65536)
                except OSError:  # nothing more (or an ICMP error): next socket
                    break
                self.received[i] += 1

    @property
    def admitted(self) -> int:
        """Attackers that got anything back: the vehicle took them as peers."""
        return sum(1 for n in self.received if n)

    def close(self) -> None:
        for s in self.socks:
            s.close()


class MavGcs:
    """The GCS on the vehicle's udpin link: a pymavlink connection (``udpout:``), heartbeating
    at 1 Hz, signing with ``conn.setup_signing`` when there is a key."""

    def __init__(self, port: int, key: bytes | None) -> None:
        self.conn = conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                                      source_component=190)
        # MAVLink 2 from the first frame, whatever MAVLINK20 says: on a udpin link the GCS
        # speaks first, and a vehicle with a key admits it only on a signed frame (pymavlink
        # would start in MAVLink 1 and switch only on hearing a MAVLink 2 frame)
        conn.mav = mavlink.MAVLink(conn, srcSystem=255, srcComponent=190)
        conn.mav.robust_parsing = True
        conn.WIRE_PROTOCOL_VERSION = "2.0"
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True)
        self.counts: Counter[str] = Counter()
        self.msgs: list[Any] = []
        self._next_hb = 0.0

    def tick(self) -> None:
        now = time.monotonic()
        if now >= self._next_hb:
            self._next_hb = now + 1.0
            self.conn.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def recv(self, timeout_s: float) -> None:
        msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
        while msg is not None:
            kind = msg.get_type()
            self.counts[kind] += 1
            if kind in ("COMMAND_ACK", "PARAM_VALUE", "MESSAGE_INTERVAL", "SYS_STATUS", "HEARTBEAT"):
                self.msgs.append(msg)
            msg = self.conn.recv_match(blocking=False)

    def find(self, kind: str, cond: Callable[[Any], bool] = lambda _m: True, since: int = 0) -> Any:
        return next((x for x in reversed(self.msgs[since:]) if x.get_type() == kind and cond(x)), None)

    def close(self) -> None:
        self.conn.close()


def _run(gcs: MavGcs, attackers: Attackers | None, seconds: float,
         until: Callable[[], bool] | None = None) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        gcs.tick()
        if attackers is not None:
            attackers.tick()
        gcs.recv(0.01)
        if until is not None and until():
            return True
    return until is not None and until()


def _gcs_command(gcs: MavGcs, attackers: Attackers | None, cmd: int, *params: float) -> Any:
    since = len(gcs.msgs)
    p = ([float(v) for v in params] + [0.0] * 7)[:7]
    gcs.conn.mav.command_long_send(1, 1, cmd, 0, *p)
    _run(gcs, attackers, ANSWER_S,
         lambda: gcs.find("COMMAND_ACK", lambda a: a.command == cmd, since) is not None)
    return gcs.find("COMMAND_ACK", lambda a: a.command == cmd, since)


VFR_HUD_US = 100_000  # the GCS asks for VFR_HUD at 10 Hz (default 4): kept only if never evicted


def _peer_variant(gcs: MavGcs, port: int, kind: str, window_s: float, signed: bool) -> dict:
    """One attack on the GCS's link: ATTITUDE counted over ``window_s``, a parameter download,
    the GCS's message interval read back, the refusals counted."""
    problems: list[str] = []
    status0 = _gcs_sys_status(gcs, None)
    attackers = Attackers(port, kind)
    try:
        _run(gcs, attackers, 1.0)  # every attacker has sent once
        att0, hud0, t0 = gcs.counts["ATTITUDE"], gcs.counts["VFR_HUD"], time.monotonic()
        _run(gcs, attackers, window_s)
        span = time.monotonic() - t0
        attitude, hud = gcs.counts["ATTITUDE"] - att0, gcs.counts["VFR_HUD"] - hud0
        since, t1 = len(gcs.msgs), time.monotonic()
        gcs.conn.mav.param_request_list_send(1, 1)
        got: dict[int, float] = {}
        total = [len(REGISTRY)]

        def done() -> bool:
            for x in gcs.msgs[since:]:
                if x.get_type() == "PARAM_VALUE":
                    got[x.param_index] = x.param_value
                    total[0] = x.param_count
            del gcs.msgs[since:]
            return len(got) >= total[0]
        complete = _run(gcs, attackers, 5.0, done)
        download_s = time.monotonic() - t1
        asked = len(gcs.msgs)
        ack = _gcs_command(gcs, attackers, m.MAV_CMD_GET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_VFR_HUD)

        def interval_msg() -> Any:  # it follows the COMMAND_ACK, in a datagram of its own
            return gcs.find("MESSAGE_INTERVAL", lambda x: x.message_id == m.MAVLINK_MSG_ID_VFR_HUD, asked)
        _run(gcs, attackers, ANSWER_S, lambda: interval_msg() is not None)
        interval = interval_msg()
        interval_us = None if interval is None else interval.interval_us
        status1 = _gcs_sys_status(gcs, attackers)
        _run(gcs, attackers, 0.2)
    finally:
        attackers.close()
    e0, e1 = errors_of(status0) or {}, errors_of(status1) or {}
    delta = {k: e1.get(k, 0) - e0.get(k, 0) for k in ("errors_count1", "errors_count2", "errors_count3")}
    if not complete:
        problems.append(f"parameter download stalled: {len(got)} of {total[0]}")
    if ack is None or interval_us != VFR_HUD_US:
        problems.append(f"the GCS's SET_MESSAGE_INTERVAL was lost (now {interval_us}): it was evicted")
    if attitude == 0:
        problems.append("no ATTITUDE at the GCS during the attack")
    if kind == "junk" or signed:
        if attackers.admitted:
            problems.append(f"{attackers.admitted} attackers became peers")
    elif attackers.admitted != PEERS_MAX - 1:
        problems.append(f"{attackers.admitted} attackers became peers (room for {PEERS_MAX - 1})")
    refused_key = ("errors_count1" if kind == "junk" else "errors_count2" if signed else "errors_count3")
    if delta[refused_key] <= 0:
        problems.append(f"the attackers' refused frames were not counted in {refused_key}: {delta}")
    return {"variant": f"{kind}{' signed' if signed else ''}", "attackers": Attackers.COUNT,
            "attitude_received": attitude, "window_s": _r(span),
            "attitude_expected": round(15.0 * span), "vfr_hud_hz": _r(hud / span, 1),
            "params_received": len(got), "params_count": total[0], "download_complete": complete,
            "download_s": _r(download_s), "message_interval_us": interval_us,
            "interval_kept": interval_us == VFR_HUD_US, "attackers_admitted": attackers.admitted,
            "refused_counted": {refused_key: delta[refused_key]}, "sys_status_delta": delta,
            "ok": not problems, "problems": problems}


def _gcs_sys_status(gcs: MavGcs, attackers: Attackers | None) -> Any:
    since = len(gcs.msgs)
    gcs.conn.mav.command_long_send(1, 1, m.MAV_CMD_REQUEST_MESSAGE, 0, m.MAVLINK_MSG_ID_SYS_STATUS,
                                   0, 0, 0, 0, 0, 0)
    _run(gcs, attackers, ANSWER_S, lambda: gcs.find("SYS_STATUS", since=since) is not None)
    return gcs.find("SYS_STATUS", since=since)


def peer_table_run(signed: bool, window_s: float, kinds: tuple[str, ...] = ("junk", "valid")) -> dict:
    """One vehicle whose only link is the GCS's udpin (``signed``: ``--signing-key``, the GCS
    signs): each attack in ``kinds`` in turn."""
    with tempfile.TemporaryDirectory(prefix="hostile-peers-") as tmp:
        port = free_udp_port()
        extra: tuple[str, ...] = ()
        if signed:
            key_file = Path(tmp) / "key"
            key_file.write_text(OPERATOR_KEY.hex() + "\n")
            extra = ("--signing-key", str(key_file))
        vehicle = Vehicle(tmp, [f"udpin:127.0.0.1:{port}"], extra=extra)
        gcs = MavGcs(port, OPERATOR_KEY if signed else None)
        variants = []
        try:
            if not _run(gcs, None, START_S, lambda: gcs.counts["HEARTBEAT"] > 0 or not vehicle.alive) \
                    or not vehicle.alive:
                raise RuntimeError(f"no heartbeat: {vehicle.output[-1500:]}")
            ack = _gcs_command(gcs, None, m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_VFR_HUD,
                               VFR_HUD_US)
            if ack is None or ack.result != 0:
                raise RuntimeError(f"SET_MESSAGE_INTERVAL not accepted: {ack}")
            for kind in kinds:
                variants.append(_peer_variant(gcs, port, kind, window_s, signed))
        finally:
            gcs.close()
            code = vehicle.stop()
        summary = vehicle.summary()
        tracebacks = vehicle.tracebacks()
    return {"signed": signed, "variants": variants, "exit_status": code, "vehicle_tracebacks": tracebacks,
            "late_fraction": summary.get("late_fraction")}


def peer_table(full: bool = False, window_s: float = 4.0) -> dict:
    """Finding 4: the attacks on an unsigned vehicle and on one with ``--signing-key`` (the two
    vehicles side by side)."""
    with ThreadPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(lambda signed: _run_or_error(signed, window_s), (False, True)))
    problems = [f"{'signed' if r['signed'] else 'unsigned'} run could not run: {r['error']}"
                for r in runs if "error" in r]
    runs = [r for r in runs if "error" not in r]
    problems += [f"{v['variant']}: {p}" for r in runs for v in r["variants"] for p in v["problems"]]
    problems += [f"{'signed' if r['signed'] else 'unsigned'} run: exit {r['exit_status']}, "
                 f"{r['vehicle_tracebacks']} tracebacks" for r in runs
                 if r["exit_status"] != 0 or r["vehicle_tracebacks"]]
    variants = [v for r in runs for v in r["variants"]]
    return _entry("peer_table", "junk from 17 source ports pushed the GCS off a udpin link", problems,
                  variants=variants, peers_max=PEERS_MAX,
                  late_fraction={("signed" if r["signed"] else "unsigned"): r["late_fraction"] for r in runs})


def _run_or_error(signed: bool, window: float) -> dict:
    try:
        return peer_table_run(signed, window)
    except Exception as exc:  # noqa: BLE001 - reported as a problem of the scenario
        return {"signed": signed, "error": f"{type(exc).__name__}: {exc}"}


# --------------------------------------------------------------------------- 5: the GCS failsafe (lockstep)


def gcs_failsafe_sysid(full: bool = False) -> dict:
    """Finding 5: QGC (system 255) and a MAVSDK-like script (245) both heartbeat; QGC dies."""
    from ground_tools.robustness.failsafes import fly
    from ground_tools.robustness.fuzz import Hovering
    from mavhexa.core.autopilot.modes import Mode

    timeout = 5.0
    problems: list[str] = []

    def case(mygcs: int, script_goes_on_s: float, script_stops: bool) -> dict:
        h = Hovering(params={"FS_GCS_ENABLE": 1, "FS_GCS_TIMEOUT": timeout, "SYSID_MYGCS": mygcs})
        sim = h.sim
        script = mavlink.MAVLink(sim.mav.file, 245, 190)
        last = {"qgc": None, "script": None}

        def both(s):
            s.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            last["qgc"] = s.time_s
            script_only(s)

        def script_only(s):
            script.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            last["script"] = s.time_s

        fly(sim, 5.0, each_s=both)
        f = fly(sim, script_goes_on_s, until=lambda s: s.autopilot.modes.mode != Mode.GUIDED,
                each_s=script_only)
        changed = f.first(lambda i: f.mode[i] != Mode.GUIDED)
        out = {"sysid_mygcs": mygcs, "qgc_last_heartbeat_s": _r(last["qgc"]),
               "script_heartbeats_for_s": script_goes_on_s,
               "mode": Mode(sim.autopilot.modes.mode).name,
               "action_after_qgc_s": _r(None if changed is None else changed - last["qgc"]),
               "failsafe_text": next((t for _, t in f.texts if "Failsafe" in t), None)}
        if script_stops:
            g = fly(sim, 3 * timeout, until=lambda s: s.autopilot.modes.mode != Mode.GUIDED)
            later = g.first(lambda i: g.mode[i] != Mode.GUIDED)
            out["then_script_stops"] = {
                "mode": Mode(sim.autopilot.modes.mode).name,
                "action_after_script_s": _r(None if later is None else later - last["script"])}
        return out

    dead_qgc = case(255, 20.0, False)
    if dead_qgc["mode"] != "RTL" or not timeout <= (dead_qgc["action_after_qgc_s"] or 0.0) <= timeout + 1.0:
        problems.append(f"SYSID_MYGCS 255, QGC dead, script alive: {dead_qgc}")
    script_gcs = case(245, 3 * timeout, True)
    if script_gcs["action_after_qgc_s"] is not None:
        problems.append(f"SYSID_MYGCS 245: the failsafe tripped with the script alive: {script_gcs}")
    if script_gcs["then_script_stops"]["mode"] != "RTL":
        problems.append(f"SYSID_MYGCS 245, then the script stops: no RTL: {script_gcs}")
    return _entry("gcs_failsafe_sysid", "a MAVSDK script's heartbeat (system 245) kept FS_GCS quiet with "
                  "QGC (255) dead", problems, fs_gcs_timeout_s=timeout, qgc_dies=dead_qgc,
                  sysid_mygcs_245=script_gcs, where="lockstep (simulation time)")


# --------------------------------------------------------------------------- 7: saves off the loop


FLOOD_PARAM = "GUID_DIST_MAX"  # a setting (not the flight core's config): the save is the cost
FLOOD_BASE = 1000.0             # values FLOOD_BASE + n, exact in float32 up to n = 2**24


def param_flood(port: int, rate_per_s: float, seconds: float, name: str = FLOOD_PARAM) -> tuple[int, float]:
    """PARAM_SET ``name`` = FLOOD_BASE + n, n = 1, 2, ... at ``rate_per_s`` for ``seconds`` to
    127.0.0.1:``port``; (sent, the newest value)."""
    p = REGISTRY.defs[REGISTRY.index[name]]
    mav = mavlink.MAVLink(None, 255, 190)
    limit = int(rate_per_s * seconds)
    sent, t0 = 0, time.monotonic()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        while sent < limit and time.monotonic() - t0 < seconds + 1.0:
            due = t0 + sent / rate_per_s
            now = time.monotonic()
            if due > now:
                time.sleep(due - now)
            sent += 1
            msg = mav.param_set_encode(1, 1, name.encode(), FLOOD_BASE + sent, p.mav_type)
            with contextlib.suppress(OSError):
                s.sendto(msg.pack(mav), ("127.0.0.1", port))
            mav.seq = (mav.seq + 1) % 256
    return sent, FLOOD_BASE + sent


def _param_flood_run(with_params: bool, seconds: float, rate: float) -> dict:
    with tempfile.TemporaryDirectory(prefix="hostile-save-") as tmp:
        parm = Path(tmp) / "v.parm"
        gcs = Peer("gcs", 255)
        api = free_udp_port()
        extra = ("--params", str(parm)) if with_params else ()
        vehicle = Vehicle(tmp, [f"udpout:127.0.0.1:{gcs.port}", f"udpin:127.0.0.1:{api}"], extra=extra)
        flooder = None
        try:
            started(vehicle, gcs)
            t0, cpu0 = time.monotonic(), vehicle.cpu_s()
            flooder = subprocess.Popen([sys.executable, "-m", "ground_tools.robustness.hostile",
                                        "--param-flood", str(api), "--rate", str(rate), "--seconds",
                                        str(seconds)], stdout=subprocess.PIPE, text=True)
            values0 = gcs.counts["PARAM_VALUE"]
            pump([gcs], seconds + 15.0, lambda: flooder.poll() is not None)
            out_text = flooder.communicate(timeout=10)[0].split()
            flood_s = time.monotonic() - t0
            cpu1 = vehicle.cpu_s()
            pump([gcs], 0.5)
            answered = gcs.counts["PARAM_VALUE"] - values0
            newest_seen = gcs.last["PARAM_VALUE"].param_value if "PARAM_VALUE" in gcs.last else None
        finally:
            if flooder is not None and flooder.poll() is None:
                flooder.kill()
            code = vehicle.stop()
            gcs.close()
        sent, newest = int(out_text[0]), float(out_text[1])
        figures = {"params_file": with_params, "rate_per_s": rate, "seconds": seconds, "sent": sent,
                   "param_values_heard": answered, "newest_sent": newest, "newest_heard": newest_seen,
                   "flood_wall_s": _r(flood_s), "exit_status": code,
                   "vehicle_cpu_s_during_flood": None if None in (cpu0, cpu1) else _r(cpu1 - cpu0),
                   "load_average_1min": _loadavg(),
                   "vehicle_tracebacks": vehicle.tracebacks(), **vehicle.summary()}
        if with_params:
            figures["file_whole"] = _file_whole(parm)
            figures["file_value"] = _file_value(parm, FLOOD_PARAM)
    return figures


def _loadavg() -> float | None:
    """The machine's 1-minute load average: late ticks depend on what else runs."""
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def param_save_load(full: bool = False, rate: float = 400.0) -> dict:
    """Finding 7: 400 PARAM_SET/s at real time with --params, and the same without."""
    seconds = 30.0 if full else 5.0
    saved = _param_flood_run(True, seconds, rate)
    plain = _param_flood_run(False, seconds, rate)
    problems = []
    if not saved["file_whole"] or saved["file_value"] != saved["newest_sent"]:
        problems.append(f"the file after the flood: whole {saved['file_whole']}, {FLOOD_PARAM} = "
                        f"{saved['file_value']}, newest sent {saved['newest_sent']}")
    for r in (saved, plain):
        if r["exit_status"] != 0 or r["vehicle_tracebacks"] or not r.get("ticks"):
            problems.append(f"run with params={r['params_file']}: exit {r['exit_status']}, "
                            f"{r['vehicle_tracebacks']} tracebacks, summary {bool(r.get('ticks'))}")
    return _entry("param_save_load", "parameter saves blocked the loop: 7.1 % late ticks at 440 PARAM_SET/s",
                  problems, late_fraction_with_params=saved.get("late_fraction"),
                  late_fraction_without=plain.get("late_fraction"), goal_late_fraction="< 0.01 (a figure)",
                  cpu_s_with_params=saved.get("vehicle_cpu_s_during_flood"),
                  cpu_s_without=plain.get("vehicle_cpu_s_during_flood"),
                  with_params=saved, without_params=plain)


# --------------------------------------------------------------------------- 8: the file round trip


def _read_all(gcs: Peer, seconds: float = 5.0) -> dict[str, float]:
    """Every parameter by name, from PARAM_REQUEST_LIST (then PARAM_REQUEST_READ for gaps)."""
    since = gcs.mark()
    gcs.mav.param_request_list_send(1, 1)
    n = len(REGISTRY)
    values: dict[str, float] = {}

    def complete() -> bool:
        for x in gcs.log[since[0]:]:
            if x.get_type() == "PARAM_VALUE":
                values[x.param_id] = x.param_value
        return len(values) >= n
    pump([gcs], seconds, complete)
    for name in set(REGISTRY.index) - set(values):
        since = gcs.mark()
        gcs.mav.param_request_read_send(1, 1, name.encode(), -1)
        pump([gcs], 1.0,
             lambda: gcs.find("PARAM_VALUE", lambda x, nm=name: x.param_id == nm, since) is not None)
        complete()
    return values


def _set_all(gcs: Peer, targets: dict[str, float]) -> tuple[dict[str, float], list[dict]]:
    """PARAM_SET every target, one at a time; (what the vehicle holds, the refused ones)."""
    held, refused = {}, []
    for name, target in targets.items():
        since = gcs.mark()
        _param_set(gcs, name, target)
        pump([gcs], ANSWER_S,
             lambda nm=name: gcs.find("PARAM_VALUE", lambda x: x.param_id == nm, since) is not None)
        pv = gcs.find("PARAM_VALUE", lambda x, nm=name: x.param_id == nm, since)
        if pv is None:
            refused.append({"name": name, "target": target, "answer": None})
            continue
        held[name] = pv.param_value
        if not _same32(pv.param_value, target):
            pump([gcs], 0.02)
            refused.append({"name": name, "target": target, "held": pv.param_value,
                            "text": next((t for t in gcs.texts_since(since) if name in t), None)})
    return held, refused


def _limits(kind: str) -> dict[str, float]:
    """Targets: every parameter at its ``lo`` or ``hi`` limit, or alternating (``mixed``, ``mixed2``)."""
    out = {}
    for i, p in enumerate(REGISTRY.defs):
        lo = 0.0 if p.lo is None else float(p.lo)
        hi = lo if p.hi is None else float(p.hi)
        pick = {"lo": lo, "hi": hi, "mixed": lo if i % 2 else hi, "mixed2": hi if i % 2 else lo}[kind]
        out[p.name] = pick
    return out


def param_file_roundtrip(full: bool = False) -> dict:
    """Finding 8: every parameter at both of its limits, saved by a vehicle with --params,
    stopped (SIGTERM), reloaded by the next start and read back.

    Each round sets every parameter (in name order) on the vehicle that loaded the previous
    round's file, so one process both checks a file and writes the next. A parameter the
    vehicle refuses (PARAM_VALUE with the old value) is listed, and must read back as what the
    vehicle kept. What the vehicle does meanwhile (internal errors, a disarmed vehicle leaving
    the ground) is reported under ``observations``: extreme values are legal input.
    """
    rounds = ["lo", "hi", "mixed", "mixed2"] if full else ["lo", "hi"]
    problems: list[str] = []
    observations: list[str] = []
    results = []
    vehicles: list[Vehicle] = []
    with tempfile.TemporaryDirectory(prefix="hostile-roundtrip-") as tmp:
        parm = Path(tmp) / "v.parm"

        def start() -> tuple[Vehicle, Peer, str]:
            peer = Peer("gcs", 255)
            v = Vehicle(tmp, [f"udpout:127.0.0.1:{peer.port}"], extra=("--params", str(parm)))
            vehicles.append(v)
            try:
                started(v, peer)
                return v, peer, "running"
            except RuntimeError:
                v.stop()
                return v, peer, f"exit {v.proc.returncode}: {v.output.strip()[-300:]}"

        vehicle, gcs, state = start()
        try:
            if state != "running":
                raise RuntimeError(f"the first vehicle did not start: {state}")
            for kind in rounds:
                since = gcs.mark()
                targets = _limits(kind)
                held, refused = _set_all(gcs, targets)
                pump([gcs], 1.0)  # a second at these values, on the ground, disarmed
                faults = sorted({t for t in gcs.texts_since(since) if t.startswith("Internal error")})
                lpn = gcs.last.get("LOCAL_POSITION_NED")
                alt = None if lpn is None else round(-lpn.z, 1)
                armed = Flight(gcs).armed
                stop_code = vehicle.stop()
                gcs.close()
                vehicle, gcs, state = start()
                back = _read_all(gcs) if state == "running" else {}
                refused_names = {r["name"] for r in refused}
                compared = {n: v for n, v in held.items() if n not in refused_names}
                mismatches = [{"name": n, "set": v, "read": back.get(n)} for n, v in compared.items()
                              if n not in back or not _same32(back[n], v)]
                kept_wrong = [r["name"] for r in refused if "held" in r
                              and (r["name"] not in back or not _same32(back[r["name"]], r["held"]))]
                results.append({"round": kind, "set": len(targets),
                                "compared": len(compared), "mismatches": mismatches, "refused": refused,
                                "refused_kept_wrong": kept_wrong, "stop_exit_status": stop_code,
                                "restart": state, "internal_error_texts": faults,
                                "disarmed_alt_after_1_s_m": alt, "armed": armed})
                if state != "running" or mismatches or kept_wrong or stop_code != 0:
                    problems.append(f"round {kind}: restart {state}, {len(mismatches)} mismatches "
                                    f"{mismatches[:3]}, refused ones read back wrong {kept_wrong[:3]}, "
                                    f"stop {stop_code}")
                if faults or (alt is not None and abs(alt) > 1.0 and not armed):
                    observations.append(f"round {kind}: disarmed at {alt} m after 1 s; "
                                        f"{len(faults)} kinds of internal error: {faults}")
                if state != "running":
                    break
        finally:
            final = vehicle.stop()
            gcs.close()
        tracebacks = sum(v.tracebacks() for v in vehicles)
    return _entry("param_file_roundtrip", "a saved parameter file could refuse to load (%.9g)", problems,
                  parameters=len(REGISTRY), rounds=results,
                  compared=sum(r["compared"] for r in results),
                  mismatches=sum(len(r["mismatches"]) for r in results),
                  refused_as_conflicting=sorted({r["name"] for x in results for r in x["refused"]}),
                  restarts=len(vehicles) - 1, last_exit_status=final,
                  vehicle_tracebacks_printed=tracebacks, observations=observations)


# --------------------------------------------------------------------------- 9: the dashboard


IDLE_CONNECTIONS = 1100
CONNECT_BATCH, CONNECT_PAUSE_S = 50, 0.02  # let the server accept: a full backlog drops SYNs
CHILD_FD_LIMIT = 1024


def _ws_reply(ws, want: Callable[[dict], bool], seconds: float = ANSWER_S) -> dict | None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            msg = json.loads(ws.recv(timeout=max(end - time.monotonic(), 0.01)))
        except TimeoutError:
            return None
        if want(msg):
            return msg
    return None


def _ws_connect(port: int, seconds: float):
    """A websocket client that got its hello, or the error text."""
    from websockets.sync.client import connect
    end = time.monotonic() + seconds
    last = "not tried"
    while time.monotonic() < end:
        try:
            # entered as its context manager (closed by the caller): no legacy-use warning
            ws = connect(f"ws://127.0.0.1:{port}/ws", open_timeout=2, close_timeout=1).__enter__()
        except Exception as exc:  # noqa: BLE001 - refused, reset, timed out: try again
            last = f"{type(exc).__name__}: {exc}"
            time.sleep(0.1)
            continue
        hello = _ws_reply(ws, lambda x: x.get("type") == "hello")
        if hello is not None:
            return ws
        ws.close()
        last = "no hello"
    return last


def _fd_limit_of(pid: int) -> int | None:
    """The soft RLIMIT_NOFILE of process ``pid`` (from /proc; None where unavailable)."""
    try:
        for line in Path(f"/proc/{pid}/limits").read_text().splitlines():
            if line.startswith("Max open files"):
                return int(line.split()[3])
    except (OSError, ValueError, IndexError):
        pass
    return None


def raise_fd_limit(need: int) -> tuple[int, int]:
    """This process's RLIMIT_NOFILE soft limit raised to ``need`` (the client sockets); the old."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft != resource.RLIM_INFINITY and soft < need:
        new = need if hard == resource.RLIM_INFINITY else min(need, hard)
        resource.setrlimit(resource.RLIMIT_NOFILE, (new, hard))
    return soft, hard


def dashboard(full: bool = False) -> dict:
    """Finding 9: a 400-digit integer in a control message; 1100 idle TCP connections to a
    vehicle limited to 1024 descriptors, then a parameter save and a new websocket client."""
    problems: list[str] = []
    out: dict = {}
    with tempfile.TemporaryDirectory(prefix="hostile-dash-") as tmp:
        parm = Path(tmp) / "v.parm"
        ws_port = free_tcp_port()
        gcs = Peer("gcs", 255)
        vehicle = Vehicle(tmp, [f"udpout:127.0.0.1:{gcs.port}"], ws=True, fd_limit=CHILD_FD_LIMIT,
                          extra=("--ws", f"127.0.0.1:{ws_port}", "--params", str(parm)))
        idle: list[socket.socket] = []
        old_limit = None
        try:
            started(vehicle, gcs)
            # a) the huge number
            ws = _ws_connect(ws_port, 5.0)
            if isinstance(ws, str):
                raise RuntimeError(f"the dashboard did not accept a websocket: {ws}")
            try:
                ws.send('{"type":"set_param","name":"SIM_WIND_SPD","value":1' + "0" * 400 + ',"id":1}')
                reply = _ws_reply(ws, lambda x: x.get("id") == 1 and x.get("type") != "frame")
                ws.send('{"type":"get_params","names":["SIM_WIND_SPD"],"id":2}')
                after = _ws_reply(ws, lambda x: x.get("id") == 2 and x.get("type") != "frame")
            finally:
                ws.close()
            out["huge_number_reply"] = reply
            out["connection_kept"] = after is not None and after.get("type") == "params"
            if reply is None or reply.get("type") != "error" or not out["connection_kept"]:
                problems.append(f"400-digit integer: reply {reply}, then {after}")
            # b) 1100 idle connections
            old_limit = raise_fd_limit(IDLE_CONNECTIONS + 256)
            base = vehicle.fds()
            t0 = time.monotonic()
            failed = 0
            for i in range(IDLE_CONNECTIONS):
                if i and i % CONNECT_BATCH == 0:
                    time.sleep(CONNECT_PAUSE_S)
                try:
                    idle.append(socket.create_connection(("127.0.0.1", ws_port), timeout=3))
                except OSError:
                    failed += 1
            out["idle_opened"], out["idle_connect_failed"] = len(idle), failed
            out["idle_open_s"] = _r(time.monotonic() - t0)
            peak = base or 0
            for _ in range(10):
                pump([gcs], 0.05)
                peak = max(peak, vehicle.fds() or 0)
            out["vehicle_fd_limit"] = _fd_limit_of(vehicle.proc.pid)
            out["vehicle_fds_before"], out["vehicle_fds_held"] = base, vehicle.fds()
            out["vehicle_fds_peak_seen"] = peak
            # the parameter save, with the connections held
            since = gcs.mark()
            _param_set(gcs, "BATT_LOW_TIMER", 42)
            pump([gcs], 3.0, lambda: _file_value(parm, "BATT_LOW_TIMER") == 42)
            out["param_saved"] = _file_value(parm, "BATT_LOW_TIMER") == 42
            out["write_failed_text"] = gcs.said("write failed", since)
            if not out["param_saved"] or out["write_failed_text"]:
                problems.append(f"parameter save with {IDLE_CONNECTIONS} idle connections: "
                                f"saved {out['param_saved']}, {out['write_failed_text']!r}")
            probe = _ws_connect(ws_port, 0.5)
            out["websocket_while_held"] = "connected" if not isinstance(probe, str) else f"refused ({probe})"
            if not isinstance(probe, str):
                probe.close()
            for s in idle:
                s.close()
            idle.clear()
            t1 = time.monotonic()
            ws = _ws_connect(ws_port, 10.0)
            out["new_websocket_after_s"] = _r(time.monotonic() - t1) if not isinstance(ws, str) else None
            if isinstance(ws, str):
                problems.append(f"no new websocket client after the idle connections: {ws}")
            else:
                ws.close()
            out["alive"] = vehicle.alive
            hb0 = gcs.counts["HEARTBEAT"]
            pump([gcs], 1.2)
            out["heartbeats_after"] = gcs.counts["HEARTBEAT"] - hb0
            if not out["alive"] or not out["heartbeats_after"]:
                problems.append("the vehicle stopped")
        finally:
            for s in idle:
                s.close()
            if old_limit is not None:
                with contextlib.suppress(ValueError, OSError):
                    resource.setrlimit(resource.RLIMIT_NOFILE, old_limit)
            out["exit_status"] = vehicle.stop()
            gcs.close()
        text = vehicle.output
        out["vehicle_tracebacks"] = text.count("Traceback")
        out["overflow_error_logged"] = "OverflowError" in text
        out["too_many_open_files_logged"] = "Too many open files" in text or "EMFILE" in text
        if out["exit_status"] != 0 or out["vehicle_tracebacks"] or out["overflow_error_logged"] \
                or out["too_many_open_files_logged"]:
            problems.append(f"exit {out['exit_status']}, {out['vehicle_tracebacks']} tracebacks, "
                            f"OverflowError {out['overflow_error_logged']}, EMFILE "
                            f"{out['too_many_open_files_logged']}: {text[-600:]}")
    return _entry("dashboard", "a 400-digit integer raised OverflowError; 1100 idle TCP connections used up "
                  "1024 descriptors", problems, **out)


# --------------------------------------------------------------------------- the campaign


def _guard(name: str, fn: Callable[..., dict], *args: Any) -> dict:
    """``fn(*args)``, or an entry saying why it could not run (a failure)."""
    t0 = time.monotonic()
    try:
        out = fn(*args)
    except Exception as exc:  # noqa: BLE001 - one scenario that cannot run fails alone
        out = _entry(name, "", [f"could not run: {type(exc).__name__}: {exc}"],
                     where=traceback.format_exc(limit=6))
    out["seconds"] = round(time.monotonic() - t0, 1)
    return out


def _list(name: str, fn: Callable[..., list[dict]], *args: Any) -> list[dict]:
    t0 = time.monotonic()
    try:
        return fn(*args)
    except Exception as exc:  # noqa: BLE001
        return [_entry(name, "", [f"could not run: {type(exc).__name__}: {exc}"],
                       where=traceback.format_exc(limit=6), seconds=round(time.monotonic() - t0, 1))]


ORDER = ("setup_signing_48bit", "setup_signing_lockout", "write_failures", "peer_table",
         "gcs_failsafe_sysid", "statustext_flood", "param_save_load", "param_file_roundtrip", "dashboard")


SCENARIOS: dict[str, Callable[[bool], dict]] = {
    "write_failures": write_failures,
    "peer_table": peer_table,
    "gcs_failsafe_sysid": gcs_failsafe_sysid,
    "param_file_roundtrip": param_file_roundtrip,
    "dashboard": dashboard,
    "param_save_load": param_save_load,
}  # and bench_scenarios: setup_signing_48bit, setup_signing_lockout, statustext_flood


def campaign(full: bool = False) -> dict:
    """Every scenario; ``{name: entry, ..., "scenarios": n, "failures": [names],
    "observations": {name: [...]}}``.

    Each vehicle idles at a few per cent of a core, so the scenarios run side by side, each
    with its own vehicle(s); only the save flood, whose figure is the late-tick fraction, runs
    alone afterwards.
    """
    t0 = time.monotonic()
    entries: list[dict] = []
    with ThreadPoolExecutor(max_workers=6) as pool:
        bench = pool.submit(_list, "bench", bench_scenarios, full)
        jobs = [pool.submit(_guard, name, fn, full) for name, fn in SCENARIOS.items()
                if name != "param_save_load"]
        entries += bench.result()
        entries += [job.result() for job in jobs]
    entries.append(_guard("param_save_load", param_save_load, full))
    by_name = {e["scenario"]: e for e in entries}
    report = {name: by_name.pop(name) for name in ORDER if name in by_name} | by_name
    failures = [name for name, e in report.items() if not e["ok"]]
    return {**report, "scenarios": len(report), "failures": failures,
            "observations": {name: e["observations"] for name, e in report.items() if e.get("observations")},
            "elapsed_s": round(time.monotonic() - t0, 1)}


def main(argv: list[str] | None = None) -> int:
    """The flooder process of ``param_save_load``: ``--param-flood PORT --rate R --seconds S``."""
    p = argparse.ArgumentParser(prog="python -m ground_tools.robustness.hostile")
    p.add_argument("--param-flood", type=int, required=True, metavar="PORT", help="127.0.0.1 port")
    p.add_argument("--rate", type=float, default=400.0, metavar="PER_S")
    p.add_argument("--seconds", type=float, default=5.0, metavar="S")
    p.add_argument("--name", default=FLOOD_PARAM, choices=sorted(REGISTRY.index), metavar="PARAM")
    args = p.parse_args(argv)
    if not (0 < args.rate <= 5000 and 0 < args.seconds <= 120):
        p.error("--rate must be in (0, 5000] and --seconds in (0, 120]")
    sent, newest = param_flood(args.param_flood, args.rate, args.seconds, args.name)
    print(sent, newest, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
