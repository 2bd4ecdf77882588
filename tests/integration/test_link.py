"""UDP links over real loopback sockets: connection strings, bind/out pairs, peer learning.
(The stream links: tests/integration/test_link_stream.py.)"""

from __future__ import annotations

import pytest

from mavaug.mavlink.links.base import LinkError, parse_url
from mavaug.mavlink.links.connect import Poller
from mavaug.mavlink.links.udp import UdpLink

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("url,scheme,host,port", [
    ("udp:127.0.0.1:14540", "udp", "127.0.0.1", 14540),
    ("udpin:0.0.0.0:14550", "udp", "0.0.0.0", 14550),
    ("udpout:127.0.0.1:14540", "udpout", "127.0.0.1", 14540),
    ("UDP::0", "udp", "0.0.0.0", 0),
    ("tcp:127.0.0.1:5760", "tcp", "127.0.0.1", 5760),
    ("tcpin:5760", "tcpin", "0.0.0.0", 5760),
    ("tcpin:127.0.0.1:0", "tcpin", "127.0.0.1", 0),
    ("serial:/dev/ttyACM0:921600", "serial", "/dev/ttyACM0", 921600),
    ("serial:/dev/serial0", "serial", "/dev/serial0", 921600),
    ("/dev/ttyUSB0", "serial", "/dev/ttyUSB0", 921600),
    ("/dev/ttyUSB0:57600", "serial", "/dev/ttyUSB0", 57600),
    ("pty:", "pty", "", 921600),
    ("pty:115200", "pty", "", 115200),
])
def test_connection_strings_parse(url, scheme, host, port):
    ep = parse_url(url)
    assert (ep.scheme, ep.host, ep.port) == (scheme, host, port)


@pytest.mark.parametrize("url", ["tcp:127.0.0.1", "udp:127.0.0.1", "udpout:h:0", "tcp:h:0",
                                 "udp:127.0.0.1:70000", "udp:127.0.0.1:x", "serial:",
                                 "serial:/dev/ttyS0:12", "pty:fast", "tcpin:x",
                                 "ftp:127.0.0.1:21"])
def test_bad_connection_strings_are_refused_with_the_reason(url):
    with pytest.raises(LinkError, match="connection string"):
        parse_url(url)


def test_binding_a_busy_port_is_a_clear_error():
    with UdpLink("udp:127.0.0.1:0") as a:
        port = a.local_address[1]
        with pytest.raises(LinkError, match="cannot open"):
            UdpLink(f"udp:127.0.0.1:{port}")


def test_out_and_bind_talk_and_the_bound_side_answers_who_it_heard():
    with UdpLink("udp:127.0.0.1:0") as server:
        port = server.local_address[1]
        with UdpLink(f"udpout:127.0.0.1:{port}") as client:
            assert server.send(b"nobody yet") == 0  # no peer learned: nothing sent, and said so
            assert client.send(b"hello") == 1
            data, addr = server.recv(2.0)
            assert data == b"hello" and addr == client.local_address
            assert server.peers() == []  # learning is the caller's decision (valid input only)
            server.note_peer(addr)
            assert server.send(b"world") == 1
            assert client.recv(2.0)[0] == b"world"
            assert server.stats["tx"] == 1 and client.stats["rx"] == 1


def test_recv_timeout_returns_none_and_poller_waits_on_several_links():
    with UdpLink("udp:127.0.0.1:0") as a, UdpLink("udp:127.0.0.1:0") as b:
        assert a.recv(0.01) is None
        assert a.recv(0.0) is None
        p = Poller([a, b])
        assert p.wait(0.005) == []
        with UdpLink(f"udpout:127.0.0.1:{b.local_address[1]}") as c:
            c.send(b"x")
            assert p.wait(2.0) == [b]


def test_peers_are_bounded_and_forgotten():
    with UdpLink("udp:127.0.0.1:0", peer_ttl_s=5.0, max_peers=3) as a:
        for i in range(5):
            a.note_peer(("127.0.0.1", 40000 + i), now=100.0 + i)
        assert len(a.peers(now=104.0)) == 3
        assert a.peers(now=110.0) == []
