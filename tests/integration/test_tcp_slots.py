"""A TCP server's slots under idle and churning connections (mavaug/mavlink/links/tcp.py), on
real sockets on 127.0.0.1: 200 idle connections and an attacker that keeps opening new ones
never lock the companion out; it gets in, and back in after its connection is cut, within 2 s;
every refusal is counted."""

from __future__ import annotations

import socket
import threading

import pytest

from mavaug.mavlink import codec
from mavaug.mavlink.links.base import monotonic
from mavaug.mavlink.links.connect import open_link
from mavaug.mavlink.links.tcp import TcpServerLink

pytestmark = pytest.mark.integration

PLANT_ENC, COMP_ENC = codec.Encoder(*codec.PLANT), codec.Encoder(*codec.COMPANION)
IDS = {codec.COMPANION}


def _serve(srv: TcpServerLink, dec) -> None:
    """The vehicle's side, as sitl_plant/endpoint.py does it: note the companion, then the peer."""
    while (got := srv.recv(0.0)) is not None:
        data, addr = got
        items = dec.decode(data)
        if any((ev.sysid, ev.compid) in IDS for ev in items):
            srv.note_companion(addr)
        if items:
            srv.note_peer(addr)


def _companion_in(srv, cli, dec, deadline_s=10.0) -> float:
    """Run both ends until the companion's connection is a proven peer and hears a tick; s."""
    t0 = monotonic()
    heard = False
    while monotonic() - t0 < deadline_s:
        got = cli.recv(0.002)
        if got is not None:
            if not heard:                 # the vehicle's greeting: answer with a HEARTBEAT
                cli.send(COMP_ENC.heartbeat(6, 8))
            heard = True
        _serve(srv, dec)
        local = cli.local_address
        if heard and any(p == local for p in srv.peers()) and \
                any(c.addr == local for c in srv._proven):
            srv.sendto(PLANT_ENC.highres_imu(1, (0.0,) * 3, (0.0,) * 3), local)
            if cli.recv(1.0) is not None:
                return monotonic() - t0
    return float("inf")


def test_idle_and_churning_connections_never_lock_the_companion_out():
    srv = open_link("tcpin:127.0.0.1:0")
    assert isinstance(srv, TcpServerLink)
    srv.hello_timeout_s = 0.3              # kept short for the test (3 s by default)
    srv.greet = lambda: PLANT_ENC.heartbeat(2, 0)
    port = srv.local_address[1]
    dec = codec.Decoder(codec.plant_allow_list(companions=[codec.COMPANION], ground=[(255, None)]))
    idle = []
    for _ in range(200):                   # 200 idle connections, served as they come
        idle.append(socket.create_connection(("127.0.0.1", port)))
        srv.service()
    stop = threading.Event()
    churned = [0]

    def churn():
        while not stop.is_set():
            try:
                s = socket.create_connection(("127.0.0.1", port), timeout=0.05)
                churned[0] += 1
                s.close()
            except OSError:
                pass

    th = threading.Thread(target=churn, daemon=True)
    th.start()
    try:
        cli = open_link(f"tcp:127.0.0.1:{port}")
        t_in = _companion_in(srv, cli, dec)
        print(f"companion in after {t_in:.3f} s")
        assert t_in <= 2.0
        cli.conns[0].sock.shutdown(socket.SHUT_RDWR)   # the link is cut mid-flight
        cli.recv(0.05)
        t_back = _companion_in(srv, cli, dec)
        print(f"companion back after {t_back:.3f} s")
        assert t_back <= 2.0
    finally:
        stop.set()
        th.join(2.0)
    st = srv.stats
    assert st["pending_evicted"] >= 200 - srv.max_pending and churned[0] > 0
    assert srv.refused == st["pending_evicted"] + st["idle_closed"] + st["refused_full"]
    assert len(srv.conns) <= srv.max_pending + srv.max_clients
    for s in idle:
        s.close()
    cli.close()
    srv.close()


def test_idle_connections_are_closed_after_the_hello_timeout_and_counted():
    srv = open_link("tcpin:127.0.0.1:0")
    srv.hello_timeout_s = 0.1
    port = srv.local_address[1]
    socks = [socket.create_connection(("127.0.0.1", port)) for _ in range(5)]
    end = monotonic() + 5.0
    while srv.stats["idle_closed"] < 5 and monotonic() < end:
        srv.recv(0.02)
    assert srv.stats["idle_closed"] == 5 and srv.conns == []
    assert socks[0].recv(10) == b""        # the client sees its connection closed
    for s in socks:
        s.close()
    srv.close()


def test_the_vehicle_counts_a_tcp_clients_garbage_and_its_slot_refusals():
    """sitl_plant/endpoint.py hands its stream links the decoder's drops (the framer's resync
    bytes are counted, as the companion counts them) and shows their counters in its stats;
    each accepted client hears the vehicle's HEARTBEAT at once."""
    import os

    from mavaug.config import load_scenario
    from sitl_plant.endpoint import PlantEndpoint
    from sitl_plant.session import EndpointConfig
    from sitl_plant.sim import Plant
    srv = open_link("tcpin:127.0.0.1:0")
    ep = PlantEndpoint(Plant(load_scenario("paper-load").vehicle), [srv],
                       EndpointConfig(lockstep=False), log=lambda s: None)
    port = srv.local_address[1]
    c = socket.create_connection(("127.0.0.1", port))
    c.settimeout(5.0)
    end = monotonic() + 5.0
    while not srv.conns and monotonic() < end:
        ep._drain()
    hello = codec.Decoder(codec.AllowList([codec.PLANT])).decode(c.recv(4096))
    assert [type(ev) for ev in hello] == [codec.Heartbeat]
    c.sendall(bytes(b & 0xF0 for b in os.urandom(5000)))   # no 0xFD / 0xFE: no frame start
    while ep.stats.drops["stream_resync"] < 5000 and monotonic() < end:
        ep._drain()
    assert ep.stats.drops["stream_resync"] == 5000
    d = ep.stats.as_dict()
    assert d["drops"]["stream_resync"] == 5000
    assert d["links"][srv.url]["connects"] == 1 and "idle_closed" in d["links"][srv.url]
    c.close()
    srv.close()
