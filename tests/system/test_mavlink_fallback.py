"""Real time: SIGKILL the companion mid-run, the plant flies u_b alone within its timeout; restart
the companion, it engages again without a torque step."""

from __future__ import annotations

import numpy as np

from conftest import load_scenario_file, SIGKILL, csv_last, free_port, read_csv, wait_for

LIMIT_NM = 2.0  # configs/vehicle.toml pitch torque limit


def test_sigkill_then_restart_in_real_time(procs, tmp_path):
    port = free_port()
    scen = load_scenario_file(tmp_path, 8.0)
    plant = procs.plant("--realtime", "--scenario", scen, "--out", f"udpout:127.0.0.1:{port}",
                        "--csv", tmp_path / "plant.csv", "--ua-timeout", 0.02)
    c1, c2 = tmp_path / "first.csv", tmp_path / "second.csv"
    first = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config", scen,
                         "--csv", c1, "--quiet", name="first")
    wait_for(lambda: (csv_last(c1, "t_s") or 0) > 2.5, 30, what="the load to be compensated")
    first.p.send_signal(SIGKILL)
    first.wait(10)
    second = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config", scen,
                          "--csv", c2, "--quiet", name="second")
    assert plant.wait(60) == 0, plant.err
    second.p.terminate()
    assert second.wait(20) == 0
    p = read_csv(tmp_path / "plant.csv")
    t, valid, echo, ua = p["t_s"], p["u_a_valid"], p["u_a_echo_s"], p["u_a_pitch_nm"]
    # the gap between the two companions
    d2 = read_csv(c2)
    t_back = d2["t_s"][0]                                   # first tick the second one answered
    gap = (t > 2.5) & (t < t_back)
    k_gap = np.flatnonzero(gap & (valid == 0))
    assert len(k_gap) > 50
    k_fb = k_gap[0]                                          # first tick flown on u_b alone
    last_echo = echo[k_fb - 1]                               # the last u_a the plant got
    assert ua[k_fb - 1] < -1.0                               # it was holding the load
    assert t[k_fb] - last_echo <= 0.050                      # <= 50 ms: u_b alone
    assert t[k_fb] - last_echo <= 0.020 + 2 * 0.002          # in fact its 20 ms timeout
    fb = slice(k_fb, k_gap[-1] + 1)
    assert np.all(ua[fb] == 0.0)
    assert np.max(np.abs(np.degrees(p["pitch_rad"][fb]))) < 10.0   # bounded on the baseline
    # the second companion engages again; at the handover and through the ramp-in no step of
    # the applied u_a exceeds 1 % of the axis limit
    k_back = int(np.flatnonzero((valid == 1) & (t >= t_back))[0])
    handover = np.abs(ua[k_back] - ua[k_back - 1])
    assert handover <= 0.01 * LIMIT_NM + 1e-9
    # through the ramp-in: every tick answered in time (the echo names that very tick) moves
    # u_a by <= 1 % of the limit. A tick the companion answered late on a loaded machine keeps
    # the previous u_a (zero-order hold) and is left out, and counted below.
    ramp = slice(k_back, k_back + int(1.0 / 0.002))         # the 0.5 s ramp-in and after
    fresh = np.abs(echo[ramp] - t[ramp]) < 1e-6
    both = fresh[1:] & fresh[:-1]
    assert np.max(np.abs(np.diff(ua[ramp]))[both]) <= 0.01 * LIMIT_NM + 1e-9
    assert np.count_nonzero(fresh) > 0.9 * len(fresh)
    ok = valid[k_fb:] == 1
    assert d2["engaged"][-1] == 1 and d2["gain"][-1] == 1.0
    assert ua[-1] < -1.0                                      # holding the load again
    # a stray real-time deadline miss on a loaded machine is allowed, but not a habit
    assert np.count_nonzero(~ok[k_back - k_fb:]) < 0.02 * len(ok)
