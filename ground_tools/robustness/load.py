"""Load: a flood from a second process at rising rates, and many GCS links at once.

:func:`flood_step` starts a vehicle at real time (``--speedup 1``, so a late tick is a real
overrun) with a GCS link to a probe here and a ``udpin`` API link; a *second process*
(``python -m ground_tools.robustness.load --flood PORT --rate R --seconds S``) floods the API
link with valid COMMAND_LONG (DO_SET_MODE GUIDED, a no-op) and SET_POSITION_TARGET_LOCAL_NED
(hold) frames, bounded in count and time, to 127.0.0.1 only. Meanwhile the probe measures
telemetry continuity (the largest gap between ATTITUDE messages, wall time) and the COMMAND_ACK
latency of its own commands; the vehicle's summary gives ticks, late ticks and what was shed.

:func:`many_links` runs one vehicle with 20 ``udpout`` links, each to its own GCS socket, and
checks every one gets its streams at their rates and an answer to a command.
"""

from __future__ import annotations

import argparse
import re
import signal
import socket
import subprocess
import sys
import time

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.testing.process import free_udp_port

m = mavlink
PROBE_EVERY_S = 0.05      # one probe command this often (wall)
ACK_TIMEOUT_S = 1.0       # a probe not answered within this counts as lost
SUMMARY = re.compile(r"(\d+) ticks, (\d+) late, (\d+) slips.*?; (\d+) datagrams in, (\d+) malformed, "
                     r"(\d+) unknown, (\d+) dropped, (\d+) shed by the kernel")
ATTITUDE_HZ = 15.0        # its default rate: gaps are measured against 1/15 s
TRAIL_S = 1.5             # the probe listens this long after the flood (the shed count comes
                          # in SYS_STATUS, read from the kernel once a second)


def flood_frames() -> list[bytes]:
    """The flood's two frames: a no-op mode command and a hold set point."""
    mav = m.MAVLink(None, 200, 190)
    cmd = mav.command_long_encode(1, 1, m.MAV_CMD_DO_SET_MODE, 0, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                  4, 0, 0, 0, 0, 0)
    sp = mav.set_position_target_local_ned_encode(0, 1, 1, m.MAV_FRAME_LOCAL_NED, 0b100111111000,
                                                  0, 0, -10, 0, 0, 0, 0, 0, 0, 0, 0)
    return [bytes(cmd.pack(mav)), bytes(sp.pack(mav))]


def flood(port: int, rate_per_s: float, seconds: float) -> tuple[int, float]:
    """Send at ``rate_per_s`` to 127.0.0.1:``port`` for ``seconds`` (at most rate x seconds
    datagrams); (sent, achieved rate)."""
    frames = flood_frames()
    limit = int(rate_per_s * seconds)
    burst = max(1, int(rate_per_s / 1000.0))  # paced in 1 ms bursts
    sent, t0 = 0, time.monotonic()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
        while sent < limit:
            due = t0 + sent / rate_per_s
            now = time.monotonic()
            if now - t0 > seconds + 1.0:
                break
            if due > now:
                time.sleep(due - now)
            for _ in range(min(burst, limit - sent)):
                try:
                    s.sendto(frames[sent & 1], ("127.0.0.1", port))
                except OSError:
                    pass  # ENOBUFS: the kernel sheds it
                sent += 1
    return sent, sent / max(time.monotonic() - t0, 1e-9)


class GcsProbe:
    """The GCS side of a vehicle process: a socket the vehicle sends to, raw frame decoding."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.mav = m.MAVLink(None, 255, 190)
        self.vehicle: tuple[str, int] | None = None

    def recv(self, timeout_s: float) -> tuple[int, bytes] | None:
        """(message id, datagram) of the next MAVLink 2 datagram, or None."""
        self.sock.settimeout(max(timeout_s, 1e-4))
        try:
            data, self.vehicle = self.sock.recvfrom(65536)
        except (TimeoutError, BlockingIOError):
            return None
        if len(data) < 10 or data[0] != m.PROTOCOL_MARKER_V2:
            return None
        return data[7] | data[8] << 8 | data[9] << 16, data

    def command(self, cmd: int, *params: float) -> None:
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self.sock.sendto(self.mav.command_long_encode(1, 1, cmd, 0, *p).pack(self.mav), self.vehicle)

    def close(self) -> None:
        self.sock.close()


def _vehicle(probe_ports: list[int], extra: tuple[str, ...] = ()) -> subprocess.Popen:
    links = [a for port in probe_ports for a in ("--link", f"udpout:127.0.0.1:{port}")]
    return subprocess.Popen([sys.executable, "-m", "mavhexa", *links, "--speedup", "1", "--no-ws", *extra],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)


def _stop(proc: subprocess.Popen) -> str:
    proc.send_signal(signal.SIGTERM)
    try:
        return proc.communicate(timeout=20)[1]
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()[1]


def _wait_for(probe: GcsProbe, msg_id: int = m.MAVLINK_MSG_ID_HEARTBEAT, seconds: float = 20.0) -> bool:
    """Whether a message ``msg_id`` arrives within ``seconds``."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        got = probe.recv(min(0.2, end - time.monotonic()))
        if got is not None and got[0] == msg_id:
            return True
    return False


def flood_step(rate_per_s: float, seconds: float, same_link: bool = False) -> dict:
    """One rate: a hovering vehicle at real time, flooded for ``seconds``; the figures.
    ``same_link``: flood the GCS's own link instead of the API link."""
    probe = GcsProbe()
    api_port = free_udp_port()
    proc = _vehicle([probe.port], ("--link", f"udpin:127.0.0.1:{api_port}"))
    flooder = None
    try:
        if not _wait_for(probe):
            return {"rate_per_s": rate_per_s, "error": "no heartbeat"}
        probe.command(m.MAV_CMD_DO_SET_MODE, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)
        probe.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        probe.command(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10)
        _drain(probe, 1.0)
        target = probe.vehicle[1] if same_link else api_port
        flooder = subprocess.Popen([sys.executable, "-m", "ground_tools.robustness.load", "--flood",
                                    str(target), "--rate", str(rate_per_s), "--seconds", str(seconds)],
                                   stdout=subprocess.PIPE, text=True)
        figures = _probe_while(probe, flooder, seconds + 5.0)
        sent_text = flooder.communicate(timeout=seconds + 10)[0].split()
    finally:
        if flooder is not None and flooder.poll() is None:
            flooder.kill()
        summary = _stop(proc)
        probe.close()
    sent, achieved = int(sent_text[0]), float(sent_text[1])
    found = SUMMARY.search(summary)
    ticks, late, slips, handled, _mal, _unk, shed, kernel = (int(g) for g in found.groups()) if found \
        else (0,) * 8
    return {"rate_per_s": rate_per_s, "seconds": seconds, "link": "gcs" if same_link else "api",
            "sent": sent, "sent_per_s": round(achieved), "handled": handled, "shed_by_inbox": shed,
            "shed_by_kernel": kernel, "unaccounted": max(sent - handled - shed - kernel, 0),
            "ticks": ticks, "late_ticks": late, "late_fraction": round(late / ticks, 5) if ticks else None,
            "slips": slips, **figures}


def _drain(probe: GcsProbe, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        probe.recv(end - time.monotonic())


def _probe_while(probe: GcsProbe, flooder: subprocess.Popen, limit_s: float) -> dict:
    """While the flooder runs (and TRAIL_S after): ATTITUDE gaps, probe COMMAND_ACK latencies
    (wall) and the shed count the vehicle reports (SYS_STATUS errors_count3)."""
    last_att, gaps, rtts, lost, shed_reported = None, [], [], 0, 0
    pending, next_probe = None, time.monotonic()
    end, trail_end = time.monotonic() + limit_s, None
    parser = m.MAVLink(None, 255, 190)
    while time.monotonic() < min(end, trail_end or end):
        if trail_end is None and flooder.poll() is not None:
            trail_end = time.monotonic() + TRAIL_S
        now = time.monotonic()
        if pending is None and now >= next_probe:
            probe.command(m.MAV_CMD_REQUEST_MESSAGE, m.MAVLINK_MSG_ID_HOME_POSITION)
            pending, next_probe = now, now + PROBE_EVERY_S
        elif pending is not None and now - pending > ACK_TIMEOUT_S:
            lost, pending = lost + 1, None
        got = probe.recv(0.005)
        if got is None:
            continue
        now = time.monotonic()
        if got[0] == m.MAVLINK_MSG_ID_ATTITUDE:
            if last_att is not None:
                gaps.append(now - last_att)
            last_att = now
        elif got[0] == m.MAVLINK_MSG_ID_COMMAND_ACK and pending is not None:
            rtts.append(now - pending)
            pending = None
        elif got[0] == m.MAVLINK_MSG_ID_SYS_STATUS:
            status = parser.decode(bytearray(got[1]))
            shed_reported = max(shed_reported, status.errors_count3)
    ms = np.array(rtts) * 1e3 if rtts else np.array([np.nan])
    return {"attitude_max_gap_ms": round(max(gaps) * 1e3, 1) if gaps else None,
            "attitude_received": len(gaps) + (last_att is not None),
            "ack_p50_ms": round(float(np.percentile(ms, 50)), 2),
            "ack_p99_ms": round(float(np.percentile(ms, 99)), 2),
            "acks": len(rtts), "probes_lost": lost, "shed_reported": shed_reported}


def flood_campaign(full: bool = False) -> dict:
    """Rising rates; the full run holds 20,000/s for 30 s."""
    steps = ([(1000, 5.0), (5000, 5.0), (10000, 5.0), (40000, 5.0), (20000, 30.0)] if full
             else [(2000, 2.0), (20000, 3.0)])
    results = [flood_step(rate, secs) for rate, secs in steps]
    if full:
        results.append(flood_step(20000, 5.0, same_link=True))
    held = [r for r in results if r.get("late_fraction") is not None and r["late_fraction"] < 0.01
            and r["attitude_max_gap_ms"] is not None and r["probes_lost"] == 0]
    main = max((r for r in results if r["link"] == "api"), key=lambda r: (r["seconds"], r["rate_per_s"]))
    return {"steps": results, "rate_held_per_s": max((r["sent_per_s"] for r in held), default=0),
            "longest_step": {k: main.get(k) for k in ("rate_per_s", "seconds", "late_fraction",
                                                       "ack_p99_ms", "attitude_max_gap_ms")}}


def many_links(count: int = 20, seconds: float = 3.0) -> dict:
    """One vehicle, ``count`` udpout links: every GCS gets HEARTBEAT and ATTITUDE at their
    rates, and an answer to a command."""
    probes = [GcsProbe() for _ in range(count)]
    proc = _vehicle([p.port for p in probes])
    try:
        ok_hb = [_wait_for(p) for p in probes]
        attitudes = [0] * count
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            for i, p in enumerate(probes):
                while (got := p.recv(0.0001)) is not None:
                    attitudes[i] += got[0] == m.MAVLINK_MSG_ID_ATTITUDE
        counts = [n / (time.monotonic() - t0) for n in attitudes]
        for p in probes:
            p.command(m.MAV_CMD_REQUEST_MESSAGE, m.MAVLINK_MSG_ID_HOME_POSITION)
        acked = [_wait_for(p, m.MAVLINK_MSG_ID_COMMAND_ACK, 2.0) for p in probes]
    finally:
        summary = _stop(proc)
        for p in probes:
            p.close()
    found = SUMMARY.search(summary)
    ticks, late = (int(found[1]), int(found[2])) if found else (0, 0)
    return {"links": count, "all_heard": all(ok_hb), "acked": sum(acked),
            "attitude_hz_min": round(min(counts), 1), "attitude_hz_max": round(max(counts), 1),
            "late_fraction": round(late / ticks, 5) if ticks else None,
            "ok": all(ok_hb) and all(acked) and min(counts) > 0.8 * ATTITUDE_HZ}


def campaign(full: bool = False) -> dict:
    return {"flood": flood_campaign(full), "many_links": many_links()}


def main(argv: list[str] | None = None) -> int:
    """The flooder process: ``--flood PORT --rate R --seconds S``; prints 'sent rate'."""
    p = argparse.ArgumentParser(prog="python -m ground_tools.robustness.load")
    p.add_argument("--flood", type=int, required=True, metavar="PORT", help="127.0.0.1 port to flood")
    p.add_argument("--rate", type=float, required=True, metavar="PER_S")
    p.add_argument("--seconds", type=float, required=True, metavar="S")
    args = p.parse_args(argv)
    if not (0 < args.rate <= 100_000 and 0 < args.seconds <= 120):
        p.error("--rate must be in (0, 100000] and --seconds in (0, 120]")
    sent, rate = flood(args.flood, args.rate, args.seconds)
    print(sent, rate, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
