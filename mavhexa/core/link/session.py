"""One vehicle's MAVLink traffic, sans-I/O: datagrams in, frames out.

:class:`PeerSession` is the data path between the bytes of the peers and the
:class:`~mavhexa.core.autopilot.autopilot.Autopilot`, written once for every shell (the runtime's
UDP links, :class:`~mavhexa.testing.lockstep.LockstepSim`, the tests' ``Gcs``). As in
websockets' sans-I/O protocols, the caller hands in what arrived and takes out what to send::

    session.receive_data(peer, datagram)   # decode, count drops, handle, encode the replies
    session.tick(dt_s)                     # step the vehicle, encode the telemetry now due
    for peer, frame in session.all_data_to_send():
        transport.send(frame, peer)

Each peer has its own :class:`~mavhexa.core.link.codec.PeerCodec` (its sequence numbers, MAVLink 1
or 2, a ``trusted`` link, the ``link_id`` its signed frames carry); every codec shares the
autopilot's :class:`~mavhexa.core.link.signing.Signing`, so SETUP_SIGNING and every check see one
state. Frames a codec refuses are told to ``Autopilot.rejected`` by reason. A message the
autopilot addresses to None goes to every connected peer, one addressed to a peer to that
peer alone (to nobody once it is disconnected). The optional ``log(msg, incoming)`` hook sees
each message handled and each message object sent exactly once, however many peers receive
it; it never sees SETUP_SIGNING, which carries the key.

Strangers. A sender that is not a peer yet becomes one on its first valid frame (with a signing
key set: its first signed frame, unless its link is trusted), if there is room for it. The
first half is about MAVLink and signing, so it is here: :meth:`PeerSession.receive_stranger`
decodes the datagram with a codec kept for strangers, counts its drops, refuses (as
``stranger``) what may not introduce a new peer, and returns what may, unhandled. Room is the
transport's business (the runtime's bounded peer table, whose eviction of quiet peers reads
the wall clock), so the shell decides it with those messages in hand, disconnects whom it
evicted and calls :meth:`PeerSession.admit`, which connects the stranger and handles them.
A policy hook would be called twice per datagram (trust before decoding, room after); the two
explicit calls say the same more plainly and keep clocks and peer tables out of this module.

Nothing here reads a clock, opens a socket or catches what the autopilot raises: the shells
guard each call as a last resort, as before.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable
from typing import TYPE_CHECKING, Any

from mavhexa.core.link.codec import CodecStats, PeerCodec

if TYPE_CHECKING:
    from mavhexa.core.autopilot.autopilot import Autopilot

Peer = Hashable  # a shell's opaque key for one peer: (link index, address) in the runtime
Log = Callable[[Any, bool], None]  # log(message, incoming)
NEVER_LOGGED = frozenset({"SETUP_SIGNING"})  # carries the signing key


class PeerSession:
    """The data path of one autopilot and its peers: bytes in, frames out, no I/O.

    ``log(msg, incoming)``: told of each message handled (``incoming`` True) and of each
    message sent (False, once per message object), SETUP_SIGNING excepted.
    """

    def __init__(self, autopilot: Autopilot, log: Log | None = None) -> None:
        self.ap = autopilot
        self.log = log
        self.codecs: dict[Peer, PeerCodec] = {}  # connected peers, in the order they came
        self.stranger = self._codec(link_id=0, trusted=False)  # decodes senders not yet peers
        self.ticked_s = 0.0  # simulation time stepped by tick (s); never goes back at a reset
        self._outbox: list[tuple[Peer, bytes]] = []  # encoded, not yet taken, oldest first

    def __contains__(self, peer: Peer) -> bool:
        return peer in self.codecs

    # ------------------------------------------------------------------ peers

    def connect(self, peer: Peer, trusted: bool = False, link_id: int = 0,
                mavlink1: bool = False) -> None:
        """A new peer, told to the autopilot (banner, default telemetry). ``trusted``: on a link
        the operator trusts (unsigned frames pass, it may set up signing); ``link_id``: the
        link id of our signed frames to it; ``mavlink1``: answer it in MAVLink 1 from the start."""
        codec = self.codecs[peer] = self._codec(link_id, trusted)
        codec.mavlink1 = mavlink1
        self.ap.connect(peer, trusted=trusted)

    def disconnect(self, peer: Peer) -> None:
        """Forget ``peer``: its codec, its frames not yet taken, its place in the autopilot."""
        self.codecs.pop(peer, None)
        self._outbox = [(p, frame) for p, frame in self._outbox if p != peer]
        self.ap.disconnect(peer)

    def _codec(self, link_id: int, trusted: bool) -> PeerCodec:
        ap = self.ap
        return PeerCodec(ap.sysid, ap.compid, ap.signing, link_id=link_id, trusted=trusted,
                         on_fault=ap.fault)

    # ------------------------------------------------------------------ bytes in

    def receive_data(self, peer: Peer, datagram: bytes) -> list[Any]:
        """One datagram from a connected ``peer``: its valid messages, each handled (the
        replies wait in :meth:`data_to_send`); refused frames are counted."""
        msgs = self._decode(self.codecs[peer], datagram)
        self._handle(peer, msgs)
        return msgs

    def receive_stranger(self, datagram: bytes, trusted: bool = False) -> list[Any]:
        """One datagram from a sender that is not a peer: the messages that may make it one,
        not handled. Refused frames are counted; with a signing key set and ``trusted`` False,
        a datagram without a signed message is refused whole (counted as ``stranger``)."""
        codec = self.stranger
        codec.trusted = trusted
        msgs = self._decode(codec, datagram)
        if msgs and self.ap.signing.active and not trusted and not any(m._signed for m in msgs):
            self.ap.rejected("stranger", len(msgs))
            return []
        return msgs

    def admit(self, peer: Peer, msgs: list[Any], trusted: bool = False, link_id: int = 0) -> None:
        """Make the sender whose datagram :meth:`receive_stranger` just returned ``msgs`` a peer
        (answered in MAVLink 1 if its latest frame was), and handle them."""
        self.connect(peer, trusted, link_id, mavlink1=self.stranger.mavlink1)
        self._handle(peer, msgs)

    def _decode(self, codec: PeerCodec, datagram: bytes) -> list[Any]:
        msgs = codec.decode(datagram)
        for reason, count in codec.dropped.items():
            self.ap.rejected(reason, count)
        return msgs

    def _handle(self, peer: Peer, msgs: list[Any]) -> None:
        for msg in msgs:
            if self.log is not None and msg.get_type() not in NEVER_LOGGED:
                self.log(msg, True)
            self.send(self.ap.handle(msg, peer))

    # ------------------------------------------------------------------ time

    def tick(self, dt_s: float) -> None:
        """Step the autopilot by ``dt_s`` (s of simulation time); what it sends waits in
        :meth:`data_to_send`."""
        self.ticked(dt_s, self.ap.tick(dt_s))

    def ticked(self, dt_s: float, out: Iterable[tuple[Peer | None, Any]]) -> None:
        """What the autopilot sent for a tick of ``dt_s`` that was stepped elsewhere (by a
        :class:`~mavhexa.core.fleet.Fleet`, with its other vehicles)."""
        self.ticked_s += dt_s
        self.send(out)

    # ------------------------------------------------------------------ frames out

    def send(self, out: Iterable[tuple[Peer | None, Any]]) -> None:
        """Encode ``(peer or None, message)`` pairs as the autopilot returns them (None: every
        peer), each message once per receiving peer with that peer's codec."""
        logged: set[int] = set()
        for peer, msg in out:
            targets = self.codecs.items() if peer is None else ((peer, self.codecs.get(peer)),)
            for target, codec in targets:
                frame = None if codec is None else codec.encode(msg)
                if frame is not None:
                    self._outbox.append((target, frame))
            if self.log is not None and id(msg) not in logged and msg.get_type() not in NEVER_LOGGED:
                logged.add(id(msg))
                self.log(msg, False)

    def data_to_send(self, peer: Peer) -> list[bytes]:
        """The frames waiting for ``peer``, oldest first; taken (the others stay)."""
        mine = [frame for p, frame in self._outbox if p == peer]
        if mine:
            self._outbox = [(p, frame) for p, frame in self._outbox if p != peer]
        return mine

    def all_data_to_send(self) -> list[tuple[Peer, bytes]]:
        """Every frame waiting, as ``(peer, frame)`` in the order they were encoded; taken."""
        out, self._outbox = self._outbox, []
        return out

    def codec_stats(self) -> list[CodecStats]:
        """The counters of every peer's codec and of the strangers' one."""
        return [c.stats for c in (*self.codecs.values(), self.stranger)]
