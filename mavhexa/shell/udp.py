"""UDP endpoints as asyncio datagram protocols, named by pymavlink/MAVProxy connection strings.

- ``udpout:HOST:PORT`` sends to HOST:PORT from an ephemeral port and answers whoever
  answers back (a GCS listening on 14550, a script on ``udpin:``).
- ``udpin:HOST:PORT`` (or ``udp:HOST:PORT``, pymavlink's spelling) listens on HOST:PORT
  and answers each sender.
- ``,trusted`` after either marks the link as the operator's own, like ArduPilot's USB
  channel: its peers may set up signing and are obeyed unsigned. On ``udpout`` that is the
  destination only; on ``udpin`` every sender that can reach the socket (bind it to 127.0.0.1).

``udpin://`` and ``udpout://`` (MAVSDK's spelling) are accepted too. The protocol only
queues datagrams; the runtime drains the queue a bounded amount per tick. ICMP errors
(ConnectionRefused when nobody listens yet) are counted and ignored: clients often start
after the vehicle.

Peers: a sender becomes a peer (it gets telemetry) only once it has sent a valid frame (the
runtime decides, :meth:`UdpLink.admit`). A link keeps at most :data:`PEERS_MAX`; at the
limit, a new sender takes the place of the least recently heard peer only if that one has
been quiet for :data:`PEER_QUIET_S`, and is refused otherwise, so nobody can push a live GCS
out. The udpout destination is never forgotten.
"""

from __future__ import annotations

import asyncio
import ipaddress
import math
import os
import socket
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

Addr = tuple[str, int]

INBOX_MAX = 4096   # queued datagrams per endpoint; beyond this the oldest are dropped
PROC_NET_UDP = "/proc/net/udp"  # Linux: per-socket counts of datagrams the kernel dropped
PEERS_MAX = 16     # peers per endpoint
PEER_QUIET_S = 10.0  # wall seconds without a valid frame before a peer may lose its place
OPTIONS = ("trusted",)


class LinkError(ValueError):
    """A connection string that cannot be used; the message says why."""


@dataclass(frozen=True)
class LinkUrl:
    """A parsed connection string: ``kind`` is 'udpin' or 'udpout'; ``trusted``: the
    operator's own link."""

    kind: str
    host: str
    port: int
    trusted: bool = False

    def __str__(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}" + (",trusted" if self.trusted else "")


def parse_url(text: str) -> LinkUrl:
    """Parse ``udpin:HOST:PORT`` / ``udpout:HOST:PORT`` (also ``udp:`` and ``scheme://``),
    optionally followed by ``,trusted``."""
    full = text
    text, _, opts = text.partition(",")
    options = [o.strip().lower() for o in opts.split(",")] if opts else []
    for option in options:
        if option not in OPTIONS:
            raise LinkError(f"link {full!r}: unknown option {option!r}; allowed: {', '.join(OPTIONS)}")
    scheme, sep, rest = text.partition(":")
    if not sep:
        raise LinkError(f"link {text!r}: expected udpin:HOST:PORT or udpout:HOST:PORT")
    kind = {"udpin": "udpin", "udp": "udpin", "udpout": "udpout"}.get(scheme.lower())
    if kind is None:
        raise LinkError(f"link {text!r}: unknown scheme {scheme!r}; use udpin: or udpout:")
    rest = rest.removeprefix("//")
    host, sep, port_text = rest.rpartition(":")
    host = host.strip("[]")
    if not sep or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise LinkError(f"link {text!r}: expected a port number 1..65535 after the host")
    if not host:
        host = "0.0.0.0" if kind == "udpin" else ""
    if not host:
        raise LinkError(f"link {text!r}: udpout needs a host to send to")
    return LinkUrl(kind, host, int(port_text), trusted="trusted" in options)


def resolve(host: str, port: int) -> Addr:
    """The IPv4 address of ``host`` (a name or a dotted quad)."""
    try:
        infos = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
    except socket.gaierror as exc:
        raise LinkError(f"cannot resolve host {host!r}: {exc.strerror}") from None
    return infos[0][4][0], port


class UdpLink(asyncio.DatagramProtocol):
    """One UDP endpoint: an inbox of (datagram, sender) and the peers to send telemetry to."""

    def __init__(self, url: LinkUrl) -> None:
        self.url = url
        self.inbox: deque[tuple[bytes, Addr]] = deque()
        self.peers: dict[Addr, float] = {}  # -> when last heard (wall s); least recent first
        self.fixed: Addr | None = None     # the udpout destination, never forgotten
        self.transport: asyncio.DatagramTransport | None = None
        self.rx_dropped = 0
        self.tx_errors = 0
        self.local: Addr | None = None
        self.on_datagram: Callable[[], None] | None = None  # told after each arrival

    async def open(self) -> None:
        """Bind the socket (``OSError`` / ``LinkError`` on failure, e.g. the port is in use)."""
        loop = asyncio.get_running_loop()
        addr = resolve(self.url.host, self.url.port)
        if self.url.kind == "udpin":
            local = addr
        else:
            loopback = ipaddress.ip_address(addr[0]).is_loopback
            local = ("127.0.0.1" if loopback else "0.0.0.0", 0)
            self.peers[addr] = math.inf
            self.fixed = addr
        self.transport, _ = await loop.create_datagram_endpoint(lambda: self, local_addr=local)
        sock = self.transport.get_extra_info("socket")
        if addr[0].endswith(".255") or addr[0] == "255.255.255.255":
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        self.local = sock.getsockname()

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()
            self.transport = None

    # ------------------------------------------------------------------ protocol callbacks

    def datagram_received(self, data: bytes, addr: Addr) -> None:  # type: ignore[override]
        if len(self.inbox) >= INBOX_MAX:
            self.inbox.popleft()
            self.rx_dropped += 1
        self.inbox.append((data, addr))
        if self.on_datagram is not None:
            self.on_datagram()

    def error_received(self, exc: Exception) -> None:
        self.tx_errors += 1  # ICMP port unreachable and friends: keep going

    def kernel_drops(self) -> int | None:
        """Datagrams the kernel dropped for this socket (its receive buffer was full), from
        /proc/net/udp: the shedding under a flood happens there. None where unavailable."""
        if self.transport is None:
            return None
        try:
            inode = str(os.fstat(self.transport.get_extra_info("socket").fileno()).st_ino)
            with open(PROC_NET_UDP) as fh:
                for line in fh:
                    fields = line.split()
                    if len(fields) > 12 and fields[9] == inode:
                        return int(fields[12])
        except (OSError, ValueError):
            pass
        return None

    # ------------------------------------------------------------------ peers and sending

    def trusts(self, addr: Addr) -> bool:
        """Whether ``addr`` speaks over the operator's own link (see the module docstring)."""
        return self.url.trusted and (self.url.kind == "udpin" or addr == self.fixed)

    def heard(self, addr: Addr, now_s: float) -> None:
        """A peer sent a valid frame at wall time ``now_s``."""
        if addr in self.peers:
            del self.peers[addr]
            self.peers[addr] = math.inf if addr == self.fixed else now_s

    def admit(self, addr: Addr, now_s: float) -> tuple[bool, Addr | None]:
        """A new sender's first valid frame: (admitted, the quiet peer forgotten to make room)."""
        if addr in self.peers:
            self.heard(addr, now_s)
            return True, None
        evicted = None
        if len(self.peers) >= PEERS_MAX:
            evicted = next((a for a, t in self.peers.items() if now_s - t >= PEER_QUIET_S), None)
            if evicted is None:
                return False, None
            del self.peers[evicted]
        self.peers[addr] = now_s
        return True, evicted

    def send(self, data: bytes, addr: Addr) -> None:
        if self.transport is None:
            return
        try:
            self.transport.sendto(data, addr)
        except OSError:
            self.tx_errors += 1
