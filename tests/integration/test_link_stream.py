"""Stream links over real TCP sockets on 127.0.0.1 and a real pseudo-terminal pair: whole frames
out of the byte stream, several clients, reconnects, the paced pty and its bounded TX queue."""

from __future__ import annotations

import socket

import pytest

from mavaug.mavlink import codec
from mavaug.mavlink.links.base import LinkError, monotonic
from mavaug.mavlink.links.connect import Poller, open_link
from mavaug.mavlink.links.udp import UdpLink
from mavaug.mavlink.links.serial_port import PtyLink, SerialLink
from mavaug.mavlink.links.tcp import TcpClientLink, TcpServerLink

pytestmark = pytest.mark.integration

ENC = codec.Encoder(*codec.PLANT)
DEADLINE_S = 30.0


def _tick(k: int) -> list:
    t = 2000 * (k + 1)
    return [ENC.highres_imu(t, (0.1, 0.2, 0.3), (0.0, 0.0, -9.8)),
            ENC.attitude(t // 1000, (0.0, 0.0, 0.1), (0.1, 0.2, 0.3)),
            ENC.actuator_control_target(t, (0.1, -0.1, 0.0))]


def _recv_until(link, want: int, deadline_s: float = DEADLINE_S) -> list:
    """Frames (bytes) read until ``want`` arrived or the deadline; each recv's chunk split."""
    from mavaug.mavlink.codec.stream_framer import split_frames
    got = []
    end = monotonic() + deadline_s
    while len(got) < want and monotonic() < end:
        r = link.recv(0.2)
        if r is not None:
            got += split_frames(r[0])
    return got


def test_tcp_client_and_server_carry_whole_frames_through_garbage():
    with open_link("tcpin:127.0.0.1:0") as srv:
        assert isinstance(srv, TcpServerLink)
        port = srv.local_address[1]
        with open_link(f"tcp:127.0.0.1:{port}") as cli:
            assert isinstance(cli, TcpClientLink)
            frames = [f for k in range(20) for f in _tick(k)]
            end = monotonic() + DEADLINE_S
            while not srv.peers() and monotonic() < end:
                cli.recv(0.01)
                srv.recv(0.01)
            assert len(srv.peers()) == 1
            for k in range(20):  # garbage and a false frame start between the ticks
                assert srv.send(b"\x00\xfd\xff\x07" + b"".join(frames[3 * k:3 * k + 3])) == 1
            got = _recv_until(cli, 60)
            assert got == frames
            assert cli.drops["stream_resync"] == 4 * 20
            # one recv never holds two frames of one message: at most one tick
            srv.send(b"".join(frames[:6]))
            r = cli.recv(DEADLINE_S)
            assert r is not None and r[1] == ("tcp", "127.0.0.1", port)
            assert len(r[0]) == sum(map(len, frames[:3]))
            # the other way: the server sees the client by its address and can answer it
            ans = codec.Encoder(*codec.COMPANION).set_actuator_control_target(4000, (0.1, 0.0, 0.0))
            assert cli.send(ans) == 1
            r = srv.recv(DEADLINE_S)
            assert r is not None and r[0] == ans and r[1] == srv.peers()[0]
            assert srv.note_peer(r[1]) is True and srv.note_peer(r[1]) is False


def test_a_tcp_server_serves_several_clients_and_forgets_one_that_goes():
    with open_link("tcpin:127.0.0.1:0") as srv:
        port = srv.local_address[1]
        a, b = open_link(f"tcp:127.0.0.1:{port}"), open_link(f"tcp:127.0.0.1:{port}")
        end = monotonic() + DEADLINE_S
        while len(srv.peers()) < 2 and monotonic() < end:
            for ln in (a, b, srv):
                ln.recv(0.01)
        assert len(srv.peers()) == 2
        assert srv.send(b"".join(_tick(0))) == 2
        assert len(_recv_until(a, 3)) == 3 and len(_recv_until(b, 3)) == 3
        a.close()
        end = monotonic() + DEADLINE_S
        while len(srv.peers()) > 1 and monotonic() < end:
            srv.recv(0.05)
        assert len(srv.peers()) == 1
        b.close()


def test_a_tcp_client_reconnects_after_the_server_comes_back():
    srv = open_link("tcpin:127.0.0.1:0")
    port = srv.local_address[1]
    cli = open_link(f"tcp:127.0.0.1:{port}")
    try:
        end = monotonic() + DEADLINE_S
        while not srv.peers() and monotonic() < end:
            cli.recv(0.01)
            srv.recv(0.01)
        srv.close()  # the peer goes
        assert cli.recv(0.3) is None
        assert not cli.connected
        assert cli.send(b"x") == 0  # nothing to send to: not an error, not a hang
        srv = open_link(f"tcpin:127.0.0.1:{port}")
        end = monotonic() + DEADLINE_S
        while not (cli.connected and srv.peers()) and monotonic() < end:
            cli.recv(0.02)
            srv.recv(0.02)
        assert cli.connected and srv.peers()
        assert cli.stats["connects"] == 2
        t1 = _tick(1)
        srv.send(b"".join(t1))
        assert _recv_until(cli, 3) == t1
    finally:
        cli.close()
        srv.close()


def test_a_refused_tcp_connect_is_retried_not_fatal():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nobody listens there
    with open_link(f"tcp:127.0.0.1:{port}") as cli:
        assert cli.recv(0.3) is None
        assert not cli.connected


def test_a_pty_pair_carries_frames_both_ways_as_a_serial_port():
    with open_link("pty:921600") as veh:
        assert isinstance(veh, PtyLink) and veh.slave_path.startswith("/dev/")
        with open_link(f"serial:{veh.slave_path}:921600") as comp:
            assert isinstance(comp, SerialLink)
            assert comp.capacity_bytes_s == 92160.0
            frames = [f for k in range(10) for f in _tick(k)]
            for k in range(10):
                veh.send(b"".join(frames[3 * k:3 * k + 3]))
            got = []
            end = monotonic() + DEADLINE_S
            while len(got) < 30 and monotonic() < end:
                veh.recv(0.0)  # the paced queue goes out as the vehicle's loop runs
                got += _recv_until(comp, 1, 0.01)
            assert got == frames
            ans = codec.Encoder(*codec.COMPANION).set_actuator_control_target(4000, (0.1, 0.0, 0.0))
            assert comp.send(ans) == 1
            r = veh.recv(DEADLINE_S)
            assert r is not None and r[0] == ans and r[1] == ("pty", veh.slave_path)
            assert veh.note_peer(r[1]) is True


def test_a_paced_pty_drops_whole_writes_it_has_no_room_for():
    with open_link("pty:9600") as veh:  # 960 bytes/s: the queue holds 512 bytes
        with open_link(f"serial:{veh.slave_path}:9600") as comp:
            t0 = _tick(0)
            tick = b"".join(t0)
            t_a = monotonic()
            sent = sum(veh.send(tick) for _ in range(50))
            # the token bucket starts full (512 bytes to the kernel), the queue holds 512 more
            paced = 960.0 * (monotonic() - t_a)
            assert 1 <= sent <= (2 * 512 + paced) // len(tick)
            assert veh.stats["tx_dropped"] == 50 - sent
            assert veh.stats["tx_dropped_bytes"] == (50 - sent) * len(tick)
            assert len(veh.conns[0].out) <= veh.tx_queue_bytes
            got = []
            end = monotonic() + DEADLINE_S
            while len(got) < 3 * sent and monotonic() < end:
                veh.recv(0.0)
                got += _recv_until(comp, 1, 0.05)
            assert got == t0 * sent  # what was queued arrives whole, nothing torn
            assert comp.drops["stream_resync"] == 0


def test_the_poller_waits_on_datagram_and_stream_links_together():
    with open_link("tcpin:127.0.0.1:0") as srv, UdpLink("udp:127.0.0.1:0") as u:
        cli = open_link(f"tcp:127.0.0.1:{srv.local_address[1]}")
        p = Poller([srv, u])
        end = monotonic() + DEADLINE_S
        while not srv.peers() and monotonic() < end:
            cli.recv(0.01)
            for ln in p.wait(0.05):
                ln.recv(0.0)
        assert srv.peers()
        assert p.wait(0.05) == []
        t2 = b"".join(_tick(2))
        cli.send(t2)
        end = monotonic() + DEADLINE_S
        ready = []
        while not ready and monotonic() < end:
            ready = p.wait(1.0)
        assert ready == [srv]
        assert srv.recv(0.0)[0] == t2
        cli.close()


def test_a_missing_serial_device_is_one_clear_error():
    with pytest.raises(LinkError, match="/dev/nonexistent-tty.*cannot open the serial port"):
        open_link("serial:/dev/nonexistent-tty:921600")
