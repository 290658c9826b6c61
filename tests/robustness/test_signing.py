"""MAVLink 2 signing on a running vehicle: in lockstep (every check of the campaign, the
counters, the STATUSTEXT) and as a process with ``--signing-key`` against pymavlink."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ground_tools.robustness import signing as campaign
from ground_tools.robustness.signing import CHECKS, KEY, NEW_KEY, WRONG_KEY, keyed_sim, sign
from mavhexa.core.autopilot.rejects import REPORT_EVERY_S
from mavhexa.core.link.signing import timestamp_from_unix
from mavhexa.testing.process import VehicleProcess

M = mavlink
WAIT_S = 10.0


@pytest.mark.parametrize("check", CHECKS, ids=lambda c: c.name)
def test_signing_check(check):
    result = campaign.run_check(check)
    assert result["ok"], result


@pytest.mark.parametrize("check", [c for c in CHECKS if "SETUP_SIGNING" not in c.name
                                   and "rotation" not in c.name], ids=lambda c: c.name)
def test_without_a_key_every_check_acts(check):
    """The checks are not vacuous: the same input is acted on when signing is off."""
    result = campaign.run_check(check, key=None)
    assert not result["refused"] and not result["counted"], result


def test_refusals_show_in_sys_status_and_a_rate_limited_statustext():
    sim = keyed_sim()
    unsigned = campaign.sender(sim, None)
    for _ in range(40):
        campaign.arm(unsigned)
        sim.advance(0.05)
    texts = [t.text for t in sim.drain("STATUSTEXT") if t.text.startswith("Refused")]
    assert texts == ["Refused 1 frames: 1 unsigned"]  # the first at once, the rest wait
    sim.advance(REPORT_EVERY_S + 0.1)
    campaign.arm(unsigned)
    sim.step()
    texts = [t.text for t in sim.drain("STATUSTEXT") if t.text.startswith("Refused")]
    assert texts == ["Refused 40 frames: 40 unsigned"]
    status = sim.recv_match(type="SYS_STATUS", blocking=True, timeout=2.0)
    assert (status.errors_comm, status.errors_count1, status.errors_count2) == (41, 0, 41)
    assert not sim.autopilot.modes.armed


class RawPeer:
    """A MAVLink 2 client on a plain socket: frames packed by the test, replies parsed."""

    def __init__(self, port: int) -> None:
        self.addr = ("127.0.0.1", port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(0.2)
        self.parser = mavlink.MAVLink(None, 250, 190)
        self.parser.robust_parsing = True

    def send(self, frame: bytes) -> None:
        self.sock.sendto(frame, self.addr)

    def wait(self, mtype: str, cond=lambda m: True, seconds: float = 2.0):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                data = self.sock.recv(4096)
            except TimeoutError:
                continue
            for m in self.parser.parse_buffer(data) or []:
                if m.get_type() == mtype and cond(m):
                    return m
        return None

    def close(self) -> None:
        self.sock.close()


def command_frame(mav, command: int, *params: float) -> bytes:
    p = (list(params) + [0.0] * 7)[:7]
    return bytes(mav.command_long_encode(1, 1, command, 0, *p).pack(mav))


def sender(key: bytes | None, sysid: int = 250):
    mav = mavlink.MAVLink(None, sysid, 190)
    sign(mav, key, timestamp_from_unix(time.time()))
    return mav


def acked(peer: RawPeer, command: int, seconds: float = 2.0) -> bool:
    return peer.wait("COMMAND_ACK", lambda a: a.command == command, seconds) is not None


@pytest.mark.slow
def test_pymavlink_with_the_key_is_obeyed_others_are_refused_and_counted(tmp_path):
    key_file = tmp_path / "signing.key"
    key_file.write_text(KEY.hex() + "\n")
    vehicle = VehicleProcess(tmp_path, speedup=10, extra_args=("--signing-key", str(key_file)))
    vehicle.start()
    peer = RawPeer(vehicle.api_port)
    try:
        conn = vehicle.conn  # MAVLink 2 after the vehicle's first heartbeat
        conn.setup_signing(KEY, sign_outgoing=True)
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=WAIT_S)
        assert hb.get_signed(), "our frames are signed and verify with the key"
        conn.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 16, 0, 0, 0, 0, 0)  # POSHOLD
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=WAIT_S,
                              condition=f"COMMAND_ACK.command=={M.MAV_CMD_DO_SET_MODE}")
        assert ack.result == 0

        request_home = (M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
        peer.send(command_frame(sender(None), *request_home))
        assert not acked(peer, M.MAV_CMD_REQUEST_MESSAGE), "an unsigned stranger is not a peer"
        assert peer.wait("HEARTBEAT", seconds=0.5) is None, "... and gets no telemetry"
        for mav in (sender(None), sender(WRONG_KEY)):  # unsigned, then signed with the wrong key
            peer.send(command_frame(mav, M.MAV_CMD_DO_SET_MODE, 1, 2))  # ALT_HOLD
            assert not acked(peer, M.MAV_CMD_DO_SET_MODE)
        good = sender(KEY, sysid=251)
        frame = command_frame(good, M.MAV_CMD_DO_SET_MODE, 1, 4)
        peer.send(frame)  # its first signed frame makes it a peer
        assert acked(peer, M.MAV_CMD_DO_SET_MODE)
        peer.send(frame)  # the same frame again: a replay
        assert not acked(peer, M.MAV_CMD_DO_SET_MODE)
        peer.send(command_frame(sender(None), *request_home))
        assert acked(peer, M.MAV_CMD_REQUEST_MESSAGE, WAIT_S), "a peer's unsigned read-only requests pass"

        status = conn.recv_match(type="SYS_STATUS", blocking=True, timeout=WAIT_S,
                                 condition="SYS_STATUS.errors_count2>=4")
        assert status is not None and status.errors_count2 == 4
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=WAIT_S)
        assert hb.custom_mode == 4, "GUIDED from the signed frame; not ALT_HOLD"

        conn.mav.setup_signing_send(1, 1, list(NEW_KEY), 0)  # rotate the key over the link
        conn.setup_signing(NEW_KEY, sign_outgoing=True)
        text = conn.recv_match(type="STATUSTEXT", blocking=True, timeout=WAIT_S,
                               condition="'Signing' in STATUSTEXT.text")
        assert text is not None and text.text == "Signing key set" and text.get_signed()
    finally:
        peer.close()
        vehicle.stop()
    log = vehicle.tlog_path.read_bytes()
    assert NEW_KEY not in log and KEY not in log
    tlog = mavutil.mavlink_connection(str(vehicle.tlog_path))
    types = set()
    while (m := tlog.recv_match()) is not None:
        types.add(m.get_type())
        assert not m.get_msgbuf()[2] & M.MAVLINK_IFLAG_SIGNED, "signatures stay out of the tlog"
    tlog.close()
    assert "COMMAND_LONG" in types and "SETUP_SIGNING" not in types


@pytest.mark.parametrize("content", [b"too short", b"00" * 31 + b"zz", bytes(32)])
def test_a_bad_key_file_is_one_startup_error(tmp_path, content):
    path = tmp_path / "bad.key"
    path.write_bytes(content)
    proc = subprocess.run([sys.executable, "-m", "mavhexa", "--no-ws", "--signing-key", str(path)],
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"mavhexa: error: --signing-key {path}:"), lines
