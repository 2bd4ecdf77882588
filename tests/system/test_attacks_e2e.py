"""The attacks of docs/MAVLINK.md ("TCP slots and stream links", "Timestamps ahead of the
clock") end to end, with real processes: sitl-plant in real time and mavaug connect.

- TCP: 200 idle connections held to the vehicle's ``tcpin:`` port and an attacker process that
  opens and closes connections in a loop; the companion (through a relay in the test,
  tests/support/tcp_relay.py, that can cut its link) is flying within 2 s of its connection,
  and again within 2 s after the cut, although its old connection held the vehicle (the
  hold ends when that connection closes, not 0.5 s later). A second companion prints one line
  and exits 2.
- Signing: a key holder sends one u_a frame as 1/191 stamped 59 s ahead of the clock; the
  vehicle drops it (``future_timestamp``), then restarts on the same key and state file, and
  takes the genuine companion's u_a again within 2 s.

Times are the vehicle's (its per-tick CSV: ``u_a_valid``, ``u_a_echo_s``); the relay puts the
wall moments it saw (the accept, the cut) on the vehicle's clock from the HIGHRES_IMUs it
passes on."""

from __future__ import annotations

import json
import socket

import numpy as np
import pytest
from conftest import PY, SIGINT, csv_ends, free_port, load_scenario_file, read_csv, wait_for
from support.stream_links import free_tcp_port
from support.tcp_relay import TcpRelay

pytestmark = pytest.mark.system

RELAY_PY = str(__import__("support.tcp_relay").tcp_relay.__file__)
#: the companions fly the law "off" (u_a = 0, sent and applied every tick as any law's): these
#: tests are about the links and the keys, and a law's preflight (the L1 certificate) would add
#: 1 to 8 s of CPU on a loaded machine before the first u_a
COMPANION = ("--law", "off", "--heartbeat-timeout", 60)


def _flying_since(csv, t_s: float):
    """The vehicle time of the first tick that flew a u_a answering a tick at or after ``t_s``
    (a u_a sent after that moment), or None."""
    try:
        d = read_csv(csv)
        m = (d["u_a_echo_s"] >= t_s) & (d["u_a_valid"] > 0.5)
    except (FileNotFoundError, ValueError):     # not there yet, or no complete row yet
        return None
    return float(d["t_s"][m][0]) if m.any() else None


def _t_last(csv) -> float:
    """The vehicle time of the CSV's last complete row (-1 before there is one), s."""
    ends = csv_ends(csv)
    return -1.0 if ends is None else ends[1]["t_s"]


def _listening(proc) -> bool:
    return "links:" in proc.err


def test_idle_and_churning_connections_and_a_cut_link_with_real_processes(procs, tmp_path):
    port = free_tcp_port()
    scen = load_scenario_file(tmp_path, 3600.0, load_at_s=0.5)
    # u_a stays valid 0.5 s (MAVAUG_UA_TOUT), and so does the companion's hold: a stall of the
    # loaded machine does not let the second companion below take the vehicle, and the
    # reconnect must not wait for the hold of the connection that was cut
    plant = procs.plant("--realtime", "--scenario", scen, "--duration", 3600, "--ua-timeout", 0.5,
                        "--out", f"tcpin:127.0.0.1:{port}", "--csv", tmp_path / "plant.csv",
                        "--stats-json", tmp_path / "plant.json")
    wait_for(lambda: _listening(plant), 60, what="the vehicle to listen")
    idle = [socket.create_connection(("127.0.0.1", port)) for _ in range(200)]
    stop = tmp_path / "stop"
    churner = procs.start([PY, RELAY_PY, "churn", str(port), str(stop)], "churn")
    relay = TcpRelay(("127.0.0.1", port))
    csv = tmp_path / "plant.csv"
    try:
        m = procs.mavaug("connect", f"tcp:127.0.0.1:{relay.port}", *COMPANION)
        # connected: the vehicle answers its parameter requests (the connection passed the
        # slot rules); flying: its u_a is applied
        wait_for(lambda: relay.answered, 60, what="the vehicle to answer the companion")
        t_in = relay.answered[0] - relay.accepts[0]
        t_acc = relay.vehicle_time_s(relay.accepts[0])
        t_fly = wait_for(lambda: _flying_since(csv, t_acc), 60, what="u_a applied") - t_acc
        # a second companion, straight to the vehicle: told who holds it, it does not fly
        r = procs.run_mavaug("connect", f"tcp:127.0.0.1:{port}", *COMPANION, name="second")
        # the link is cut mid-flight; the companion reconnects (to the relay, which connects to
        # the vehicle anew)
        n_acc = len(relay.accepts)
        relay.cut()
        t_cut = relay.vehicle_time_s(relay.cuts[0])
        wait_for(lambda: len(relay.accepts) > n_acc, 30, what="the companion to reconnect")
        # the first tick flown with a u_a that answers a tick after the cut: it came over the
        # new connection
        t_back = wait_for(lambda: _flying_since(csv, t_cut), 60,
                          what="u_a applied after the cut") - t_cut
        t_end = _t_last(csv)                    # the vehicle's time as the companion stops
        stop.touch()
        assert churner.wait(30) == 0, churner.err
        m.signal(SIGINT)
        assert m.wait(60) == 0, m.err
        plant.signal(SIGINT)
        assert plant.wait(60) == 0, plant.err
    finally:
        stop.touch()
        relay.close()
        for s in idle:
            s.close()
    st = json.loads((tmp_path / "plant.json").read_text())
    links = st["links"][f"tcpin:127.0.0.1:{port}"]
    churned = int(churner.out.split("churned ")[1])
    d = read_csv(csv)
    print(f"companion served {t_in:.3f} s after its connection (flying after {t_fly:.3f} s), "
          f"flying again {t_back:.3f} s after the cut; "
          f"churned {churned} connections; vehicle: "
          f"pending_evicted {links['pending_evicted']} idle_closed {links['idle_closed']} "
          f"refused_full {links['refused_full']} connects {links['connects']}; "
          f"other_companions {st['other_companions']}; second companion rc {r.returncode}")
    assert t_in <= 2.0 and t_fly <= 2.0 and t_back <= 2.0
    assert churned > 100 and links["pending_evicted"] >= 200 - 32
    assert links["connects"] >= 200 + churned + 2
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "another companion (" in r.stdout and "holds the vehicle; not engaging" in r.stdout
    assert sum(st["other_companions"].values()) >= 1
    # it flew on before and after the cut (the last u_a flies on for up to 0.5 s)
    flown = d["u_a_valid"][(d["t_s"] > t_acc + t_fly) & (d["t_s"] < t_end)]
    assert np.mean(flown) > 0.95, np.mean(flown)


def test_a_right_key_frame_59_s_ahead_then_a_restart_locks_the_companion_out_at_most_2_s(
        procs, tmp_path):
    from mavaug.mavlink import codec, mavlink2
    from mavaug.mavlink.codec import signing
    from mavaug.mavlink.links.udp import UdpLink
    key = tmp_path / "k.key"
    key.write_bytes(bytes(range(1, 33)))
    key.chmod(0o600)
    p_comp, p_cmd = free_port(), free_port()

    def vehicle(run: int):
        return procs.plant("--realtime", "--duration", 3600, "--signing-key", key,
                           "--out", f"udpout:127.0.0.1:{p_comp}", "--out", f"udp:127.0.0.1:{p_cmd}",
                           "--csv", tmp_path / f"run{run}.csv",
                           "--stats-json", tmp_path / f"run{run}.json", name=f"plant{run}")

    plant = vehicle(0)
    m = procs.mavaug("connect", f"udp:127.0.0.1:{p_comp}", *COMPANION, "--signing-key", key)
    wait_for(lambda: _flying_since(tmp_path / "run0.csv", 0.0), 60, what="signed u_a applied")
    # the key holder: one u_a frame as the companion (1/191, link 0: the companion's stream),
    # stamped 59 s ahead of the clock
    f = codec.Encoder(*codec.COMPANION).set_actuator_control_target(1, (0.5, 0.5, 0.0))
    crc = mavlink2.mavlink_map[f[7] | (f[8] << 8) | (f[9] << 16)].crc_extra
    ahead = signing.sign_frame(f, crc, key.read_bytes(), 0,
                               signing.wall_timestamp() + 59 * signing.UNITS_PER_S)
    with UdpLink(f"udpout:127.0.0.1:{p_cmd}") as attacker:
        attacker.send(ahead)
    t_sent = _t_last(tmp_path / "run0.csv")
    wait_for(lambda: _t_last(tmp_path / "run0.csv") > t_sent + 0.2, 30,
             what="the vehicle to fly on after the frame")
    plant.signal(SIGINT)                       # the restart: the same port, key and state file
    assert plant.wait(60) == 0, plant.err
    plant = vehicle(1)
    t_back = wait_for(lambda: _flying_since(tmp_path / "run1.csv", 0.0), 60,
                      what="u_a applied after the restart")
    wait_for(lambda: _t_last(tmp_path / "run1.csv") > t_back + 1.0, 30,
             what="a second of flight after the restart")
    m.signal(SIGINT)
    assert m.wait(60) == 0, m.err
    plant.signal(SIGINT)
    assert plant.wait(60) == 0, plant.err
    st0, st1 = (json.loads((tmp_path / f"run{k}.json").read_text()) for k in (0, 1))
    d = read_csv(tmp_path / "run1.csv")
    after = d["u_a_valid"][(d["t_s"] > t_back) & (d["t_s"] <= t_back + 1.0)]
    print(f"59 s ahead, then a restart: the companion's u_a applied again {t_back:.3f} s into "
          f"the new run, then on {100 * after.mean():.1f} % of the next second's ticks; drops "
          f"before the restart {st0['drops']}, after {st1['drops']}")
    assert st0["drops"].get("future_timestamp") == 1           # the frame reached the verifier
    assert st0["ua_applied_ticks"] > 0 and t_back <= 2.0
    assert after.mean() > 0.9
