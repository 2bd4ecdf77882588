"""Lockstep over UDP: the demo's equivalence with the in-process engine, and the fallback when the
companion dies mid-run."""

from __future__ import annotations

import json

import numpy as np

from conftest import SIGKILL, csv_ends, csv_last, free_port, read_csv, wait_for
import pytest

pytestmark = pytest.mark.system


def test_demo_flies_paper_load_over_mavlink_with_the_in_process_indicators(procs, tmp_path):
    png = tmp_path / "demo.png"
    r = procs.run_mavaug("demo", "--json", "--plot", png, timeout=240)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    t, ip = res["table"], res["in_process"]
    # the equivalence the design asks for: same indicators within 2 % (we get float32 rounding)
    assert res["max_rel_diff_vs_in_process"] < 0.02
    for which in ("adaptive", "nominal"):
        for k, v in t[which].items():
            assert abs(v - ip[which][k]) <= 0.02 * abs(ip[which][k]) + 1e-9, (which, k)
    # by construction: the same two sessions through an in-memory pipe (mavaug.pipe) give the
    # same per-tick rows as the two processes over UDP, bit for bit
    assert res["max_abs_diff_vs_pipe"] == {"off": 0.0, "l1": 0.0}
    # and L1 helps: the paper's qualitative result
    assert t["adaptive"]["max_error_deg"] < 0.5 * t["nominal"]["max_error_deg"]
    assert t["adaptive"]["reaction_s"] < t["nominal"]["reaction_s"]
    for run in res["runs"].values():
        assert run["ticks"] == 10000 and run["lockstep_misses"] == 0
    assert png.stat().st_size > 20000


def test_sigkill_in_lockstep_hands_over_to_the_baseline_in_a_ramp(procs, tmp_path):
    port = free_port()
    # a lockstep timeout long enough that a loaded machine never misses a tick by accident:
    # the one miss counted is the companion's death
    plant = procs.plant("--lockstep", "--scenario", "paper-load", "--duration", 30,
                        "--lockstep-timeout", 5,
                        "--out", f"udpout:127.0.0.1:{port}", "--wait-companion", 30,
                        "--csv", tmp_path / "plant.csv", "--stats-json", tmp_path / "plant.json")
    csv = tmp_path / "mavaug.csv"
    m = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config", "paper-load",
                     "--csv", csv, "--quiet")
    # after the 0.5 kg load at 7 s the companion holds u_a ~ -1.37 N m: kill it there
    wait_for(lambda: (csv_last(csv, "t_s") or 0) > 9.0, 60, what="vehicle time 9 s")
    m.p.send_signal(SIGKILL)
    assert plant.wait(60) == 0
    st = json.loads((tmp_path / "plant.json").read_text())
    assert st["lockstep_misses"] == 1 and st["ticks"] == 15000
    p = read_csv(tmp_path / "plant.csv")
    valid = p["u_a_valid"]
    k_last = int(np.flatnonzero(valid == 1)[-1])
    # about -1.37 N m; less if a >= 1 s wall stall on a loaded machine made the companion stale
    # and it was ramping back in when it died (-0.96 once): still a step the ramp must take
    assert p["t_s"][k_last] > 9.0 and p["u_a_pitch_nm"][k_last] < -0.5
    after = slice(k_last + 1, None)
    # no valid u_a after the death; the plant ramps what it applied to 0 at 1 % of the 2 N m
    # limit a tick (a step of 1.4 N m in one tick was the old behaviour), then flies u_b alone
    ua = p["u_a_pitch_nm"]
    assert np.all(valid[after] == 0)
    assert np.max(np.abs(np.diff(ua[k_last:]))) <= 0.01 * 2.0 + 1e-6
    n_ramp = int(np.ceil(abs(ua[k_last]) / 0.02)) + 1
    zero = slice(k_last + 1 + n_ramp, None)
    assert np.all(ua[zero] == 0.0)
    assert np.array_equal(p["u_cmd_pitch_nm"][zero], np.clip(p["u_b_pitch_nm"][zero], -2, 2))
    # and the attitude stays bounded: the baseline alone holds the 0.5 kg load within a few deg
    err_deg = np.degrees(np.abs(p["pitch_rad"][after] - p["ref_pitch_rad"][after]))
    late = p["t_s"][after] > p["t_s"][k_last] + 2.0          # away from the reference steps
    steady = err_deg[late & (np.abs(p["ref_pitch_rad"][after]) < 1e-9)]
    assert np.all(np.isfinite(p["pitch_rad"])) and np.max(np.abs(np.degrees(p["pitch_rad"]))) < 40
    assert np.max(steady[-500:]) < 6.0


def test_sigkill_then_restart_in_lockstep_engages_again_without_a_torque_step(procs, tmp_path):
    port = free_port()
    plant = procs.plant("--lockstep", "--scenario", "paper-load", "--duration", 3600,
                        "--lockstep-timeout", 5,
                        "--out", f"udpout:127.0.0.1:{port}", "--wait-companion", 30,
                        "--csv", tmp_path / "plant.csv", "--quiet")
    c1, c2 = tmp_path / "first.csv", tmp_path / "second.csv"
    first = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config",
                         "paper-load", "--csv", c1, "--quiet", name="first")
    wait_for(lambda: (csv_last(c1, "t_s") or 0) > 9.0, 60, what="vehicle time 9 s")
    first.p.send_signal(SIGKILL)
    first.wait(10)
    # the plant misses one tick, then runs on u_b alone until a companion is heard again
    second = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config",
                          "paper-load", "--csv", c2, "--quiet", name="second")
    # csv_ends reads the file's two ends, not every row, so polling does not load the machine
    wait_for(lambda: (e := csv_ends(c2)) is not None and e[1]["t_s"] - e[0]["t_s"] > 4.0, 60,
             what="the second companion to fly 4 s")
    plant.p.terminate()
    assert plant.wait(30) == 0, plant.err
    second.p.terminate()
    assert second.wait(30) == 0, second.err
    p = read_csv(tmp_path / "plant.csv")
    t, valid, ua = p["t_s"], p["u_a_valid"], p["u_a_pitch_nm"]
    k_gap = np.flatnonzero((t > 9.0) & (valid == 0))
    assert len(k_gap) > 0
    k_back = int(np.flatnonzero((valid == 1) & (t > t[k_gap[0]]))[0])
    # the death, the ramp towards the baseline alone, the handover and the ramp-in (from
    # wherever the ramp out had got to): no step of the applied u_a above 1 % of the 2 N m
    # limit; in lockstep every tick counts
    ramp = slice(k_gap[0] - 1, k_back + 1000)
    assert np.max(np.abs(np.diff(ua[ramp]))) <= 0.01 * 2.0 + 1e-6
    assert np.all(valid[k_back:] == 1)                        # lockstep again: no misses
    d2 = read_csv(c2)
    assert d2["engaged"][-1] == 1 and d2["gain"][-1] == 1.0
    # engaged again: with the 0.5 kg load on arm 3 it holds u_a near the load torque, -1.37 N m
    level = np.abs(p["ref_pitch_rad"][-500:]) < 1e-9
    if np.any(level):
        assert np.median(ua[-500:][level]) < -1.0
