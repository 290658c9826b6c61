"""A socket-free ground station for the autopilot tests: frames both ways, simulation time."""

from __future__ import annotations

import dataclasses

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from pymavlink.dialects.v20 import all as every

from mavhexa.autopilot.autopilot import Autopilot
from mavhexa.autopilot.params import Tree
from mavhexa.link.codec import PeerCodec

RATE_HZ = 100.0  # the flight core is stable at 100 Hz; 4x fewer steps than the default


def tree(**settings) -> Tree:
    """A Tree at RATE_HZ, with some AutopilotSettings sections replaced."""
    t = Tree()
    config = dataclasses.replace(t.config, sim=dataclasses.replace(t.config.sim, rate_hz=RATE_HZ))
    return Tree(config, dataclasses.replace(t.settings, **settings))


class Gcs:
    """A ground station wired to an Autopilot through real MAVLink frames, no sockets.

    Everything the autopilot sends to this peer (or to all) is packed by the vehicle's codec
    and parsed here, so every message is checked to encode. ``inbox`` collects them.
    """

    def __init__(self, ap: Autopilot, peer="gcs", sysid: int = 255, compid: int = 190) -> None:
        self.ap, self.peer = ap, peer
        self.tx = mavlink.MAVLink(None, sysid, compid)
        self.rx = every.MAVLink(None, sysid, compid)  # ArduPilot's and the standard-modes messages
        self.rx.robust_parsing = True
        self.vehicle_side = PeerCodec(ap.sysid, ap.compid)
        self.inbox: list = []
        ap.connect(peer)

    def deliver(self, out) -> list:
        got = []
        for peer, msg in out:
            if peer is None or peer == self.peer:
                frame = self.vehicle_side.encode(msg)
                msgs = self.rx.parse_buffer(frame) or []
                assert len(msgs) == 1 and msgs[0].get_type() == msg.get_type(), msgs
                got.extend(msgs)
        self.inbox.extend(got)
        return got

    def send(self, msg) -> list:
        """Send one message; the replies it got at once."""
        frame = msg.pack(self.tx)
        self.tx.seq = (self.tx.seq + 1) % 256
        out = []
        for m in self.vehicle_side.decode(bytes(frame)):
            out += self.ap.handle(m, self.peer)
        return self.deliver(out)

    def command(self, command: int, *params: float, confirmation: int = 0):
        p = (list(params) + [0.0] * 7)[:7]
        replies = self.send(self.tx.command_long_encode(self.ap.sysid, 1, command, confirmation, *p))
        acks = [m for m in replies if m.get_type() == "COMMAND_ACK"]
        assert len(acks) == 1, replies
        return acks[0]

    def command_int(self, command: int, frame: int, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0, y=0, z=0.0):
        replies = self.send(self.tx.command_int_encode(self.ap.sysid, 1, frame, command, 0, 0,
                                                       p1, p2, p3, p4, x, y, z))
        return [m for m in replies if m.get_type() == "COMMAND_ACK"][0]

    def run(self, seconds: float, until=None, others=()) -> list:
        """Tick for ``seconds`` of simulation time (or until ``until(ap)``); messages received.

        ``others`` (more Gcs on the same autopilot) get their share of each tick too.
        """
        dt = 1.0 / self.ap.tree.config.sim.rate_hz
        got = []
        for _ in range(int(round(seconds / dt))):
            out = self.ap.tick(dt)
            got += self.deliver(out)
            for other in others:
                other.deliver(out)
            if until is not None and until(self.ap):
                break
        return got

    def texts(self, msgs=None) -> list[str]:
        """STATUSTEXTs received, chunked ones joined."""
        out, chunks = [], {}
        for m in (self.inbox if msgs is None else msgs):
            if m.get_type() != "STATUSTEXT":
                continue
            if m.id == 0:
                out.append(m.text)
            elif m.chunk_seq == 0:
                chunks[m.id] = len(out)
                out.append(m.text)
            else:
                out[chunks[m.id]] += m.text
        return out

    def last(self, mtype: str):
        for m in reversed(self.inbox):
            if m.get_type() == mtype:
                return m
        return None

    def set_params(self, **values: float) -> None:
        """Set parameters directly (as a PARAM_SET would, without the round trip)."""
        for name, value in values.items():
            result, text = self.ap.set_param(name, value)
            assert result == mavlink.MAV_RESULT_ACCEPTED, text

    # flight helpers
    def guided_takeoff(self, alt_m: float = 10.0) -> None:
        assert self.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4).result == 0
        assert self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        assert self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt_m).result == 0
        self.run(30.0, until=lambda ap: not ap.modes.takeoff_active)
        assert abs(-self.ap.position_ned_m()[2] - alt_m) < 0.5


@pytest.fixture
def ap() -> Autopilot:
    return Autopilot(tree())


@pytest.fixture
def gcs(ap) -> Gcs:
    return Gcs(ap)
