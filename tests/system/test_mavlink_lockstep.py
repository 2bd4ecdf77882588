"""Lockstep over UDP: the demo's equivalence with the in-process engine, and the fallback when the
companion dies mid-run."""

from __future__ import annotations

import json

import numpy as np

from conftest import SIGKILL, csv_last, free_port, read_csv, wait_for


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
    # and L1 helps: the paper's qualitative result
    assert t["adaptive"]["max_error_deg"] < 0.5 * t["nominal"]["max_error_deg"]
    assert t["adaptive"]["reaction_s"] < t["nominal"]["reaction_s"]
    for run in res["runs"].values():
        assert run["ticks"] == 10000 and run["lockstep_misses"] == 0
    assert png.stat().st_size > 20000


def test_sigkill_in_lockstep_leaves_the_baseline_flying_within_one_tick(procs, tmp_path):
    port = free_port()
    plant = procs.plant("--lockstep", "--scenario", "paper-load", "--duration", 30,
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
    assert p["t_s"][k_last] > 9.0 and p["u_a_pitch_nm"][k_last] < -1.0
    after = slice(k_last + 1, None)
    # the very next tick flies u_b alone (the design allows 3 control periods)
    assert np.all(valid[after] == 0) and np.all(p["u_a_pitch_nm"][after] == 0.0)
    assert np.array_equal(p["u_cmd_pitch_nm"][after], np.clip(p["u_b_pitch_nm"][after], -2, 2))
    # and the attitude stays bounded: the baseline alone holds the 0.5 kg load within a few deg
    err_deg = np.degrees(np.abs(p["pitch_rad"][after] - p["ref_pitch_rad"][after]))
    late = p["t_s"][after] > p["t_s"][k_last] + 2.0          # away from the reference steps
    steady = err_deg[late & (np.abs(p["ref_pitch_rad"][after]) < 1e-9)]
    assert np.all(np.isfinite(p["pitch_rad"])) and np.max(np.abs(np.degrees(p["pitch_rad"]))) < 40
    assert np.max(steady[-500:]) < 6.0
