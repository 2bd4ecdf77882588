"""Safe switching end to end, over UDP in lockstep, where mavaug's CSV has
every tick: engage, disengage, a stop, and a fallback on a law fault each move u_a by at most
1 % of the torque limit per step; the fault resets the law, latches a flag in the status line
and in NAMED_VALUE_FLOAT mvg_fault, and leaves the vehicle on its baseline.

Lockstep makes every figure here vehicle time, so the runs are deterministic as long as the plant
waits for each answer: its --lockstep-timeout is generous (10 s of wall time for one tick's
answer), and the runs last until the test stops them, however slowly the machine gets there."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import (
    ROOT,
    SIGINT,
    csv_ends,
    free_port,
    load_scenario_file,
    read_csv,
    scenario_file,
    wait_for,
)

from mavaug.mavlink import codec
from mavaug.mavlink.links.client import GcsClient

pytestmark = pytest.mark.system

STEP = 0.01               # 1 % of the limit per step
AX = ("roll", "pitch", "yaw")
LOCKSTEP_TIMEOUT_S = 10   # wall; the default 0.5 s would make a loaded machine's stall a miss


def _t_last(path) -> float:
    ends = csv_ends(path)
    return ends[1]["t_s"] if ends else 0.0


def _limits():
    from mavaug.config import load_vehicle
    return tuple(load_vehicle("vehicle").torque_limit_nm)


def _assert_steps(d, lim, what):
    for i, a in enumerate(AX):
        u = d[f"u_a_{a}_nm"]
        worst = float(np.max(np.abs(np.diff(u)))) if len(u) > 1 else 0.0
        assert worst <= STEP * lim[i] * (1 + 1e-9) + 1e-12, (what, a, worst / lim[i])
        assert abs(u[0]) <= STEP * lim[i] + 1e-12, (what, a, "first step from 0")


def test_engage_disengage_and_stop_move_u_a_by_at_most_1_percent_per_step(procs, tmp_path):
    lim = _limits()
    port = free_port()
    scen = load_scenario_file(tmp_path, 3600.0, load_at_s=0.3)   # until the test stops it
    plant = procs.plant("--lockstep", "--scenario", scen, "--out", f"udpout:127.0.0.1:{port}",
                        "--wait-companion", 60, "--lockstep-timeout", LOCKSTEP_TIMEOUT_S,
                        "--csv", tmp_path / "plant.csv", "--stats-json", tmp_path / "plant.json")
    csv = tmp_path / "mavaug.csv"
    m = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config", scen,
                     "--csv", csv, "--quiet")
    gcs = GcsClient(f"udpout:127.0.0.1:{port}")
    try:
        gcs.wait_heartbeat(codec.COMPANION, 60)
        t = 2.0
        for on in (0.0, 1.0, 0.0, 1.0):        # disengage, engage, disengage, engage
            wait_for(lambda t=t: _t_last(csv) > t, 60, what=f"vehicle time {t}")
            ack = gcs.command(codec.COMPANION, codec.CMD_MAVAUG_ENGAGE, (on,), 30.0)
            assert ack.result == 0 and ack.result_param2 == int(on)
            t = _t_last(csv) + 2.5
        wait_for(lambda t=t: _t_last(csv) > t, 60, what="the last ramp in")
    finally:
        gcs.close()
    m.signal(SIGINT)                            # a stop: ramps out, then exits
    assert m.wait(60) == 0, m.err
    plant.signal(SIGINT)                        # (it may first wait out the tick mavaug left)
    assert plant.wait(60) == 0
    d = read_csv(csv)
    assert np.all(np.diff(d["time_usec"]) == 2000)          # every tick is in the CSV
    _assert_steps(d, lim, "the whole run")
    eng = d["engaged"]
    switches = np.flatnonzero(np.diff(eng) != 0)
    assert len(switches) == 5                               # 4 commands and the stop
    # each transition completed: the gain reached 0 after a disengage, 1 after an engage
    for k, nxt in zip(switches, list(switches[1:]) + [len(d) - 1]):
        g = d["gain"][k + 1:nxt + 1]
        assert g[-1] == (1.0 if eng[k + 1] == 1 else 0.0), (k, g[-1])
    assert d["u_a_pitch_nm"][-1] == 0.0 and np.min(d["u_a_pitch_nm"]) < -1.0
    # the plant applied exactly those outputs, tick by tick, and flies u_b alone after
    p = read_csv(tmp_path / "plant.csv")
    ok = p["u_a_valid"] == 1
    assert np.max(np.abs(np.diff(p["u_a_pitch_nm"]))) <= STEP * lim[1] * (1 + 1e-6) + 1e-7
    assert np.all(p["u_a_pitch_nm"][~ok] == 0.0)
    st = json.loads((tmp_path / "plant.json").read_text())
    assert st["lockstep_misses"] <= 1                       # the companion's exit


def _nvf_from_tlog(path, name):
    data = open(path, "rb").read()
    dec = codec.Decoder(codec.AllowList([(1, None)]))
    out, i = [], 0
    while i + 8 < len(data):
        j = i + 8
        ln = 12 + data[j + 1] + (13 if data[j + 2] & 1 else 0)
        for s in dec.decode(data[j:j + ln]):
            if type(s) is codec.NamedValueFloat and s.name == name:
                out.append((s.time_boot_ms, s.value))
        i = j + ln
    return out


def test_an_exploding_law_state_resets_the_law_latches_a_fault_and_leaves_the_baseline(
        procs, tmp_path):
    lim = _limits()
    # the same L1 law, but its predictor state counts as exploding above 0.5 rad/s; the load
    # from 0.3 s has u_a at ~-1.37 N m when a 30 deg pulse at 2 s drives the state there
    text = (ROOT / "configs" / "l1.toml").read_text()
    law = tmp_path / "l1-fragile.toml"
    law.write_text(text.replace("explode_limit = 1000000.0", "explode_limit = 0.5"))
    assert "explode_limit = 0.5" in law.read_text()
    scen = scenario_file(tmp_path, "load-pulse", 'duration_s = 6.0\n[reference]\nkind = "pulse"\n'
                         'axis = "pitch"\namplitude_deg = 30.0\nstart_s = 2.0\nperiod_s = 10.0\n'
                         'duty = 0.5\n[[events]]\nt_s = 0.3\nkind = "load"\narm = 3\n'
                         'mass_kg = 0.5\n')
    port = free_port()
    plant = procs.plant("--lockstep", "--scenario", scen, "--out", f"udpout:127.0.0.1:{port}",
                        "--wait-companion", 60, "--lockstep-timeout", LOCKSTEP_TIMEOUT_S,
                        "--csv", tmp_path / "plant.csv")
    csv, tlog = tmp_path / "mavaug.csv", tmp_path / "mavaug.tlog"
    m = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config", scen,
                     "--law-file", law, "--csv", csv, "--log", tlog, "--status-period", 0.05)
    assert plant.wait(60) == 0, plant.err
    # the vehicle says its run ended (docs/MAVLINK.md, "The end of a run"): mavaug ends, status 0
    assert m.wait(60) == 0, m.err
    assert "the vehicle ended its run" in m.out
    d = read_csv(csv)
    fault = d["fault"]
    k = int(np.flatnonzero(fault == 1)[0])
    t_fault = d["t_s"][k]
    assert 2.0 < t_fault < 2.5                              # at the pulse's edge
    assert np.all(fault[k:] == 1)                           # latched
    # the law was reset to its initial state
    assert d["lam_pitch"][k] == 1.0 and d["sigma_pitch_nm"][k] == 0.0
    assert d["alpha1_pitch_nm_s_rad"][k] == 0.0 and d["alpha2_pitch"][k] == 0.0
    # before the fault u_a was working; after it fades at <= 1 % a step to 0 and stays there
    assert d["u_a_pitch_nm"][k - 1] < -1.0
    _assert_steps(d, lim, "fault fade")
    z = np.flatnonzero(d["u_a_pitch_nm"] == 0.0)
    k0 = int(z[z > k][0])
    assert np.all(d["u_a_roll_nm"][k0:] == 0.0) and np.all(d["u_a_pitch_nm"][k0:] == 0.0)
    g0 = d["t_s"] >= t_fault + 0.5 + 1e-9                    # the gain is out after ramp_s
    assert np.all(d["gain"][g0] == 0.0) and np.all(np.diff(d["gain"][k:]) <= 0.0)
    # the status line and the telemetry say so
    assert "FAULT(" in m.out
    nvf = _nvf_from_tlog(tlog, "mvg_fault")
    assert any(v == 1.0 for ms, v in nvf if ms >= t_fault * 1e3)
    assert all(v == 0.0 for ms, v in nvf if ms < t_fault * 1e3 - 1)
    # the vehicle flies its baseline: u_cmd = sat(u_b) once u_a is 0
    p = read_csv(tmp_path / "plant.csv")
    after = p["t_s"] >= d["t_s"][k0]
    assert np.all(p["u_a_pitch_nm"][after] == 0.0)
    assert np.array_equal(p["u_cmd_pitch_nm"][after],
                          np.clip(p["u_b_pitch_nm"][after], -lim[1], lim[1]))
    err = np.degrees(np.abs(p["pitch_rad"] - p["ref_pitch_rad"]))[after & (p["t_s"] > 4.0)]
    assert np.max(err) < 6.0                                 # and holds the attitude
