"""Signing end to end: `--signing-key FILE` on sitl-plant, `mavaug connect`,
`mavaug inject ...`, `mavaug engage / disengage`. With a key, only frames signed with it move
the vehicle: unsigned and wrong-key commands and replays are dropped (and counted), an unsigned
companion never flies it; key-file errors are clear and never show the key."""

from __future__ import annotations

import json
import os
import time
from concurrent.futures import ThreadPoolExecutor

from conftest import SIGINT, csv_last, free_port, load_scenario_file, read_csv, wait_for

from mavaug.mavlink import codec
from mavaug.mavlink.codec import signing
from mavaug.mavlink.links.client import GcsClient
import pytest

pytestmark = pytest.mark.system


def _key(tmp_path, name="k.key", data=None):
    p = tmp_path / name
    p.write_bytes(os.urandom(32) if data is None else data)
    p.chmod(0o600)
    return p


def _answers(gcs, name, timeout_s=30.0):
    """PARAM_VALUEs of ``name`` heard until the first one arrives (or ``timeout_s`` passes)."""
    end = time.monotonic() + timeout_s
    got = []
    while not got and time.monotonic() < end:
        got = [e for e in gcs.poll(0.1) if type(e) is codec.ParamValue and e.param_id == name]
    return got


def test_signed_programs_fly_and_only_signed_commands_move_the_vehicle(procs, tmp_path):
    key, wrong = _key(tmp_path), _key(tmp_path, "wrong.key")
    p_comp, p_cmd = free_port(), free_port()
    scen = load_scenario_file(tmp_path, 14.0, load_at_s=0.3)
    # both programs run until the test stops them (SIGINT): the commands below each start a
    # process, which can take seconds on a loaded machine, so no fixed duration may end the
    # run under them. A generous u_a timeout: this test is about signing, not about timing.
    plant = procs.plant("--realtime", "--scenario", scen, "--duration", 3600,
                        "--ua-timeout", 0.5, "--out", f"udpout:127.0.0.1:{p_comp}",
                        "--out", f"udp:127.0.0.1:{p_cmd}", "--signing-key", key,
                        "--stats-json", tmp_path / "plant.json", "--csv", tmp_path / "plant.csv")
    csv = tmp_path / "mavaug.csv"
    m = procs.mavaug("connect", f"udp:127.0.0.1:{p_comp}", "--law", "l1", "--config", scen,
                     "--csv", csv, "--signing-key", key)
    wait_for(lambda: (csv_last(csv, "t_s") or 0) > 1.0, 60, what="the signed loop to run")
    vehicle = f"udpout:127.0.0.1:{p_cmd}"
    # a signed fault injection is accepted
    r = procs.run_mavaug("inject", "thrust-loss", "--motor", 2, "--d", -12, "--signing-key", key,
                         vehicle)
    assert r.returncode == 0 and r.stdout.strip() == "vehicle: MAVAUG_D2 = -12", r.stderr
    # unsigned, or signed with another key: not even a heartbeat comes back; nothing is set
    # (the four commands at once: each waits out its 1 s for a heartbeat)
    with ThreadPoolExecutor(4) as pool:
        runs = [(extra, pool.submit(procs.run_mavaug, "inject", "load", "--arm", 3, "--mass",
                                    2.0, "--timeout", 1, *extra, vehicle),
                 pool.submit(procs.run_mavaug, "disengage", "--timeout", 1, *extra,
                             f"udpout:127.0.0.1:{p_comp}"))
                for extra in ([], ["--signing-key", wrong])]
        for extra, inject, disengage in runs:
            r = inject.result()
            assert r.returncode != 0 and "no HEARTBEAT" in r.stderr, (extra, r.stdout, r.stderr)
            r = disengage.result()
            assert r.returncode != 0, (extra, r.stdout)
    # a replay of a genuine signed PARAM_SET is dropped
    gcs = GcsClient(vehicle, signing=signing.from_key_file(key, *codec.GCS, link_id=5))
    try:
        gcs.wait_heartbeat(codec.PLANT, 5)
        recorded = gcs.enc.param_set(codec.PLANT, "MAVAUG_D3", -7.0)
        gcs.link.send(recorded)
        got = _answers(gcs, "MAVAUG_D3")
        assert got and got[0].value == -7.0
        pv, _ = gcs.set_param("MAVAUG_D3", 0.0, 3.0)
        assert pv.value == 0.0
        for _ in range(5):
            gcs.link.send(recorded)
        late = [e for e in gcs.poll(0.5) if type(e) is codec.ParamValue
                and e.param_id == "MAVAUG_D3"]
        assert late == []
        assert gcs.get_param("MAVAUG_D3", 3.0).value == 0.0
        assert gcs.get_param("MAVAUG_LOAD3", 3.0).value == 0.5   # the scenario's, not the 2 kg
        assert gcs.get_param("MAVAUG_D2", 3.0).value == -12.0
    finally:
        gcs.close()
    # a signed disengage through the vehicle's port is routed and acknowledged
    r = procs.run_mavaug("disengage", "--signing-key", key, vehicle)
    assert r.returncode == 0 and "mavaug: disengaged (acknowledged" in r.stdout, r.stderr
    wait_for(lambda: csv_last(csv, "engaged") == 0.0, 60, what="the ramp out to finish")
    m.signal(SIGINT)
    assert m.wait(60) == 0, m.err
    plant.signal(SIGINT)
    assert plant.wait(60) == 0, plant.err
    st = json.loads((tmp_path / "plant.json").read_text())
    d = st["drops"]
    assert d.get("unsigned", 0) > 0 and d.get("bad_signature", 0) > 0 and d.get("replay", 0) >= 5
    assert st["param_sets"] >= 3 and st["param_rejected"] == 0
    assert st["signing"]["streams"] <= 64
    comp = read_csv(csv)
    assert comp["engaged"][-1] == 0.0 and "disengaged by command from 255/190" in m.out
    assert st["ua_applied_ticks"] > 0.9 * len(comp)
    # the timestamps are persisted next to the key, per identity
    for ident in ("1-1-0", "1-191-0"):
        assert (int((tmp_path / f"k.key.ts-{ident}").read_text())
                > signing.wall_timestamp() - 60 * signing.UNITS_PER_S)
    assert not any(key.read_bytes().hex() in x for x in (m.out, m.err, plant.err))


def test_an_unsigned_companion_never_flies_a_signed_vehicle(procs, tmp_path):
    key = _key(tmp_path)
    # the second check (a signed companion, an unsigned vehicle) runs meanwhile, on its own ports
    with ThreadPoolExecutor(1) as pool:
        signed = pool.submit(_signed_companion_against_an_unsigned_vehicle, procs, tmp_path, key)
        _unsigned_companion_against_a_signed_vehicle(procs, tmp_path, key, signed)


def _unsigned_companion_against_a_signed_vehicle(procs, tmp_path, key, signed):
    port = free_port()
    plant = procs.plant("--realtime", "--duration", 3600, "--out", f"udpout:127.0.0.1:{port}",
                        "--signing-key", key, "--stats-json", tmp_path / "plant.json")
    # it hears the signed vehicle, but its parameter requests go unanswered (3 s, then it
    # falls back to the config's torque limits) and its u_a is dropped
    csv = tmp_path / "mavaug.csv"
    # the MRAC: its preflight passes at the 50 Hz it is sent (L1's certificate does not hold
    # there, and the preflight's search for a K that passes costs 10-30 s of CPU before the
    # companion flies; the law is not what this test is about)
    m = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "mrac", "--csv", csv)
    # the vehicle's applied-u_a report tells the companion that none of its u_a flew: it goes
    # stale and says why (mavaug/companion/applied.py). Never heard by the vehicle, it gets the
    # ticks as a ground station does, at 50 Hz.
    wait_for(lambda: "refuses our SET_ACTUATOR_CONTROL_TARGET" in m.out, 60,
             what="the unsigned companion to learn that its u_a is refused")
    m.signal(SIGINT)
    assert m.wait(60) == 0, m.err
    assert "did not report TRQ_LIM_R" in m.out
    ticks = int(m.out.split("mavaug: done: ")[1].split(" ticks")[0])
    assert ticks >= 25                                       # it did answer the ticks
    plant.signal(SIGINT)
    assert plant.wait(60) == 0
    st = json.loads((tmp_path / "plant.json").read_text())
    # every u_a dropped: as unsigned until the source gate has seen 32 datagrams of nothing
    # else from it, then turned away unread
    assert st["ua_applied_ticks"] == 0
    assert st["drops"]["unsigned"] + st["turned_away"] >= ticks and st["sources_blocked"] >= 1
    assert "u_a applied on 0 ticks" in plant.err
    # and a signed companion finds no vehicle that does not sign
    r, plant2_flying = signed.result()
    assert r.returncode == 2 and "no HEARTBEAT from the vehicle" in r.stderr
    assert plant2_flying, "the unsigned vehicle was still flying"


def _signed_companion_against_an_unsigned_vehicle(procs, tmp_path, key):
    """``mavaug connect --signing-key`` against an unsigned vehicle that is up and sending before
    the companion starts listening: (its completed run, whether the vehicle still flew)."""
    port2 = free_port()
    plant2 = procs.plant("--realtime", "--duration", 3600, "--out", f"udpout:127.0.0.1:{port2}",
                         "--csv", tmp_path / "plant2.csv", name="plant2")
    wait_for(lambda: (csv_last(tmp_path / "plant2.csv", "t_s") or 0) > 0.1, 60,
             what="the unsigned vehicle to fly")
    r = procs.run_mavaug("connect", f"udp:127.0.0.1:{port2}", "--heartbeat-timeout", 1.5,
                         "--signing-key", key)
    return r, plant2.poll() is None


def test_key_file_errors_are_clear_and_never_show_the_key(procs, tmp_path):
    short = _key(tmp_path, "short.key", b"0123456789abcdef" * 2 + b"X")
    missing = tmp_path / "missing.key"
    for bad, why in ((short, "expected 32 raw bytes or 64 hexadecimal digits, found 33 bytes"),
                     (missing, "not found"), (tmp_path, "is a directory")):
        for argv in (["connect", "udp:127.0.0.1:0", "--heartbeat-timeout", 0.5],
                     ["inject", "thrust-loss", "--motor", 2, "--d", -1, "udpout:127.0.0.1:9"],
                     ["engage", "udpout:127.0.0.1:9"]):
            r = procs.run_mavaug(*argv, "--signing-key", bad)
            assert r.returncode == 2, (argv, r.stderr)
            assert str(bad) in r.stderr and why in r.stderr, r.stderr   # (click's own words for
            # a directory: "File '...' is a directory")
            assert "0123456789abcdef" not in r.stderr + r.stdout
    import subprocess
    from conftest import PLANT, ROOT, _env
    for bad, why in ((short, "found 33 bytes"), (missing, "not found")):
        p = subprocess.run(PLANT + ["--duration", "1", "--signing-key", str(bad)],
                           capture_output=True, text=True, env=_env(), cwd=str(ROOT), timeout=60)
        assert p.returncode == 2 and f"sitl-plant: error: signing key file {bad}" in p.stderr
        assert why in p.stderr and "0123456789abcdef" not in p.stderr
