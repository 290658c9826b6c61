"""Connection strings and the asyncio UDP endpoint, on 127.0.0.1 only."""

import asyncio
import math
import socket

import pytest

from mavhexa.shell.udp import PEER_QUIET_S, PEERS_MAX, LinkError, LinkUrl, UdpLink, parse_url


@pytest.mark.parametrize("text,url", [
    ("udpout:127.0.0.1:14550", LinkUrl("udpout", "127.0.0.1", 14550)),
    ("udpin:0.0.0.0:14540", LinkUrl("udpin", "0.0.0.0", 14540)),
    ("udp:127.0.0.1:14551", LinkUrl("udpin", "127.0.0.1", 14551)),
    ("udpin://0.0.0.0:14540", LinkUrl("udpin", "0.0.0.0", 14540)),
    ("udpin::14540", LinkUrl("udpin", "0.0.0.0", 14540)),
    ("UDPOUT:localhost:9", LinkUrl("udpout", "localhost", 9)),
    ("udpin:127.0.0.1:14560,trusted", LinkUrl("udpin", "127.0.0.1", 14560, trusted=True)),
])
def test_parse(text, url):
    assert parse_url(text) == url


@pytest.mark.parametrize("text", ["tcp:127.0.0.1:5760", "udpout:127.0.0.1", "udpout::14550",
                                  "udpin:127.0.0.1:70000", "udpout:127.0.0.1:x", "14550",
                                  "udpin:127.0.0.1:14560,trusting"])
def test_parse_errors(text):
    with pytest.raises(LinkError):
        parse_url(text)


def test_udpin_receives_and_tracks_peers():
    async def main():
        link = UdpLink(LinkUrl("udpin", "127.0.0.1", 0))
        # port 0 would be "no port" in a URL, so bind directly through open()'s resolver
        await link.open()
        port = link.local[1]
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            s.sendto(b"hello", ("127.0.0.1", port))
            for _ in range(100):
                if link.inbox:
                    break
                await asyncio.sleep(0.01)
            data, addr = link.inbox.popleft()
            assert data == b"hello" and addr == s.getsockname()
            assert link.admit(addr, 0.0) == (True, None) and addr in link.peers
            link.send(b"back", addr)
            s.settimeout(2)
            assert s.recvfrom(100)[0] == b"back"
        link.close()
    asyncio.run(main())


def test_udpout_to_a_closed_port_keeps_going():
    async def main():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        link = UdpLink(LinkUrl("udpout", "127.0.0.1", port))
        await link.open()
        assert link.local[0] == "127.0.0.1" and link.fixed == ("127.0.0.1", port)
        for _ in range(20):
            link.send(b"x" * 10, link.fixed)
            await asyncio.sleep(0.001)
        link.error_received(ConnectionRefusedError())
        link.close()
    asyncio.run(main())


def test_peer_table_is_bounded_keeps_the_destination_and_never_evicts_a_live_peer():
    link = UdpLink(LinkUrl("udpout", "127.0.0.1", 9))
    link.fixed = ("127.0.0.1", 9)
    link.peers[link.fixed] = math.inf
    for i in range(PEERS_MAX - 1):
        assert link.admit(("127.0.0.1", 1000 + i), now_s=float(i)) == (True, None)
    # full of live peers: a newcomer is refused, whatever it sends
    assert link.admit(("127.0.0.1", 2000), now_s=PEER_QUIET_S - 1.0) == (False, None)
    assert ("127.0.0.1", 2000) not in link.peers and len(link.peers) == PEERS_MAX
    # the oldest peer speaks again: it is live, the next oldest (heard at 1 s) is the quiet one
    link.heard(("127.0.0.1", 1000), now_s=PEER_QUIET_S)
    assert link.admit(("127.0.0.1", 2000), now_s=PEER_QUIET_S + 1.0) == (True, ("127.0.0.1", 1001))
    assert link.fixed in link.peers and len(link.peers) == PEERS_MAX
    # the destination is never forgotten, however quiet
    for i in range(3 * PEERS_MAX):
        link.admit(("127.0.0.1", 3000 + i), now_s=1e6 + PEER_QUIET_S * i)
    assert link.fixed in link.peers


def test_a_trusted_link_trusts_its_destination_or_every_sender():
    out = UdpLink(parse_url("udpout:127.0.0.1:14550,trusted"))
    out.fixed = ("127.0.0.1", 14550)
    assert out.trusts(out.fixed) and not out.trusts(("127.0.0.1", 5555))
    inn = UdpLink(parse_url("udpin:127.0.0.1:14560,trusted"))
    assert inn.trusts(("127.0.0.1", 5555))
    assert not UdpLink(parse_url("udpin:127.0.0.1:14560")).trusts(("127.0.0.1", 5555))


def test_inbox_is_bounded():
    link = UdpLink(LinkUrl("udpin", "127.0.0.1", 1))
    for i in range(5000):
        link.datagram_received(b"x", ("127.0.0.1", 5))
    assert len(link.inbox) == 4096 and link.rx_dropped == 5000 - 4096


def test_port_in_use_raises():
    async def main():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            link = UdpLink(LinkUrl("udpin", "127.0.0.1", s.getsockname()[1]))
            with pytest.raises(OSError):
                await link.open()
    asyncio.run(main())
