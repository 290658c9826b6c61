"""Connection strings and the asyncio UDP endpoint, on 127.0.0.1 only."""

import asyncio
import socket

import pytest

from mavhexa.link.udp import PEERS_MAX, LinkError, LinkUrl, UdpLink, parse_url


@pytest.mark.parametrize("text,url", [
    ("udpout:127.0.0.1:14550", LinkUrl("udpout", "127.0.0.1", 14550)),
    ("udpin:0.0.0.0:14540", LinkUrl("udpin", "0.0.0.0", 14540)),
    ("udp:127.0.0.1:14551", LinkUrl("udpin", "127.0.0.1", 14551)),
    ("udpin://0.0.0.0:14540", LinkUrl("udpin", "0.0.0.0", 14540)),
    ("udpin::14540", LinkUrl("udpin", "0.0.0.0", 14540)),
    ("UDPOUT:localhost:9", LinkUrl("udpout", "localhost", 9)),
])
def test_parse(text, url):
    assert parse_url(text) == url


@pytest.mark.parametrize("text", ["tcp:127.0.0.1:5760", "udpout:127.0.0.1", "udpout::14550",
                                  "udpin:127.0.0.1:70000", "udpout:127.0.0.1:x", "14550"])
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
            assert link.heard(addr) == (True, None) and link.heard(addr) == (False, None)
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


def test_peer_table_is_bounded_and_keeps_the_destination():
    link = UdpLink(LinkUrl("udpout", "127.0.0.1", 9))
    link.fixed = ("127.0.0.1", 9)
    link.peers[link.fixed] = None
    evicted = []
    for i in range(PEERS_MAX + 5):
        evicted.append(link.heard(("127.0.0.1", 1000 + i))[1])
    assert len(link.peers) == PEERS_MAX and link.fixed in link.peers
    assert evicted[-1] == ("127.0.0.1", 1000 + 5)  # the destination takes one of the places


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
