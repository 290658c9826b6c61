"""A socket-free ground station for the autopilot tests: frames both ways, simulation time."""

from __future__ import annotations

import dataclasses
import weakref

import pytest
from pymavlink.dialects.v20 import all as every
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.autopilot import Autopilot
from mavhexa.core.autopilot.params import Tree
from mavhexa.core.link.session import PeerSession

RATE_HZ = 100.0  # the flight core is stable at 100 Hz; 4x fewer steps than the default
# id(autopilot) -> its session while a Gcs holds it (a weak key would be kept alive by the value)
_SESSIONS: weakref.WeakValueDictionary[int, PeerSession] = weakref.WeakValueDictionary()


def tree(navigation: str = "truth", **settings) -> Tree:
    """A Tree at RATE_HZ, with some AutopilotSettings sections replaced, flying on the truth
    (exact positions and times from the first tick) unless ``navigation`` is "estimate" (the
    vehicle's default: tests/autopilot/test_navigation.py)."""
    t = Tree()
    config = dataclasses.replace(t.config, sim=dataclasses.replace(t.config.sim, rate_hz=RATE_HZ),
                                 sensors=t.config.sensors.replace(navigation=navigation))
    return Tree(config, dataclasses.replace(t.settings, **settings))


def session_of(ap: Autopilot) -> PeerSession:
    """The one session of ``ap``, shared by every Gcs on it (each Gcs is one of its peers)."""
    session = _SESSIONS.get(id(ap))
    if session is None or session.ap is not ap:
        session = _SESSIONS[id(ap)] = PeerSession(ap)
    return session


class Gcs:
    """A ground station wired to an Autopilot through real MAVLink frames, no sockets.

    Its frames go through the vehicle's :class:`PeerSession` (decoded, drops counted, handled),
    and everything the autopilot sends to this peer (or to all) is encoded there and parsed
    here, so every message is checked to encode. ``inbox`` collects them. ``trusted``: the
    peer is on a trusted link (unsigned frames pass a signing key, it may set one up).
    """

    def __init__(self, ap: Autopilot, peer="gcs", sysid: int = 255, compid: int = 190,
                 trusted: bool = False) -> None:
        self.ap, self.peer = ap, peer
        self.tx = mavlink.MAVLink(None, sysid, compid)
        self.rx = every.MAVLink(None, sysid, compid)  # ArduPilot's and the standard-modes messages
        self.rx.robust_parsing = True
        self.session = session_of(ap)
        self.session.connect(peer, trusted=trusted)
        self.inbox: list = []

    def deliver(self, out) -> list:
        """Encode ``(peer or None, message)`` pairs the autopilot returned; those this peer got."""
        self.session.send(out)
        return self._receive()

    def _receive(self, others=()) -> list:
        """Parse the frames waiting for this peer (and for ``others``, into their inboxes); the
        messages this peer got. Frames for any other peer are dropped."""
        frames = self.session.all_data_to_send()
        for g in others:
            g._parse(frame for peer, frame in frames if peer == g.peer)
        return self._parse(frame for peer, frame in frames if peer == self.peer)

    def _parse(self, frames) -> list:
        got = []
        for frame in frames:
            msgs = self.rx.parse_buffer(frame) or []
            assert len(msgs) == 1 and not isinstance(msgs[0], (every.MAVLink_bad_data,
                                                               every.MAVLink_unknown)), msgs
            got.extend(msgs)
        self.inbox.extend(got)
        return got

    def send(self, msg) -> list:
        """Send one message; the replies it got at once."""
        frame = msg.pack(self.tx)
        self.tx.seq = (self.tx.seq + 1) % 256
        self.session.receive_data(self.peer, bytes(frame))
        return self._receive()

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
            self.session.tick(dt)
            got += self._receive(others)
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
