"""Bounded work per tick against the real-time vehicle: a datagram packed with thousands of
frames costs 64 of them, and a source that sends only garbage is turned away unread. The short
version of ``benchmarks/bench_flood_realtime.py``, which prints the schedule and u_a figures."""

from __future__ import annotations

import json
import socket

import pytest
from conftest import SIGINT, csv_last, free_port, read_csv, wait_for

from mavaug.mavlink import codec, mavlink2
from support.flood import udp_sockets

pytestmark = pytest.mark.system


def test_packed_and_garbage_floods_cost_a_bounded_amount_and_the_companion_flies_on(procs,
                                                                                  tmp_path):
    p_comp, p_gcs = free_port(), free_port()
    plant = procs.plant("--realtime", "--scenario", "paper-load", "--duration", 3600,
                        "--ua-timeout", 0.5, "--out", f"udpout:127.0.0.1:{p_comp}",
                        "--out", f"udp:127.0.0.1:{p_gcs}", "--csv", tmp_path / "plant.csv",
                        "--stats-json", tmp_path / "plant.json")
    m = procs.mavaug("connect", f"udp:127.0.0.1:{p_comp}", "--law", "l1", "--config",
                     "paper-load", "--quiet")
    csv = tmp_path / "plant.csv"
    wait_for(lambda: (csv_last(csv, "t_s") or 0) > 1.0, 60, what="the loop to fly")
    hb = codec.Encoder(255, 190).heartbeat(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID)
    packed = hb * (60_000 // len(hb))                # ~2,800 valid frames a datagram
    # valid CRC, but from a system the vehicle does not talk to: the decoder drops every one
    garbage = codec.Encoder(77, 1).heartbeat(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID)
    plant_dec = codec.Decoder(codec.plant_allow_list(ground=[(255, None)]))
    assert plant_dec.decode(garbage) == [] and plant_dec.drops == {codec.DROP_SOURCE: 1}
    drops0 = udp_sockets()[p_gcs][1]

    def served():   # the vehicle's kernel queue is empty: it has read all that was sent
        return udp_sockets()[p_gcs][0] == 0

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s1, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s2:
        for _ in range(20):   # in chunks that fit the socket's buffer: no kernel drop
            s1.sendto(packed, ("127.0.0.1", p_gcs))
            wait_for(served, 30, what="the vehicle to read the packed datagram")
        for _ in range(10):
            for _ in range(200):
                s2.sendto(garbage, ("127.0.0.1", p_gcs))
            wait_for(served, 30, what="the vehicle to read the garbage")
    assert udp_sockets()[p_gcs][1] == drops0          # the kernel dropped nothing
    t_flood = csv_last(csv, "t_s")
    wait_for(lambda: (csv_last(csv, "t_s") or 0) > t_flood + 2.0, 60,
             what="two more seconds of flight")
    m.signal(SIGINT)
    assert m.wait(60) == 0, m.err
    plant.signal(SIGINT)
    assert plant.wait(60) == 0, plant.err
    st = json.loads((tmp_path / "plant.json").read_text())
    assert st["drops"].get(codec.DROP_BUDGET, 0) == 20     # each packed datagram: 64 frames read
    # the garbage source: decoded until the gate's 32 strikes, then turned away unread for 1 s,
    # then 32 more strikes, and so on
    assert st["sources_blocked"] >= 1 and st["turned_away"] > 1000
    assert st["drops"].get(codec.DROP_SOURCE, 0) + st["turned_away"] == 2000
    assert st["drops"][codec.DROP_SOURCE] <= 32 * st["sources_blocked"] + 31
    p = read_csv(csv)
    after = p["t_s"] > t_flood + 1.0
    assert after.any() and p["u_a_valid"][after].mean() > 0.5   # the companion still flies it
