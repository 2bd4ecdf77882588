"""Real time: SIGKILL the companion mid-run, the plant hands over to u_b alone once its u_a
timeout passed, in a ramp of at most 1 % of the torque limit a tick (sitl_plant/ua_guard.py);
restart the companion, it engages again without a torque step.

Both programs run until the test stops them; every step waits for its event. The timeout is
checked in vehicle time (the plant's CSV), which is deterministic; how many ticks a loaded
machine answers late is a figure (``benchmarks/bench_realtime.py``)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import (
    SIGINT,
    SIGKILL,
    SIGTERM,
    csv_ends,
    free_port,
    load_scenario_file,
    read_csv,
    wait_for,
)

pytestmark = pytest.mark.system

LIMIT_NM = 2.0  # configs/vehicle.toml pitch torque limit


def _last(path):
    ends = csv_ends(path)
    return ends[1] if ends else {}


def test_sigkill_then_restart_in_real_time(procs, tmp_path):
    port = free_port()
    scen = load_scenario_file(tmp_path, 3600.0)              # until the test stops it
    plant = procs.plant("--realtime", "--scenario", scen, "--out", f"udpout:127.0.0.1:{port}",
                        "--csv", tmp_path / "plant.csv", "--ua-timeout", 0.02)
    c1, c2 = tmp_path / "first.csv", tmp_path / "second.csv"
    first = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config", scen,
                         "--csv", c1, "--quiet", name="first")
    wait_for(lambda: _last(c1).get("t_s", 0) > 2.5, 60, what="the load to be compensated")
    first.p.send_signal(SIGKILL)
    first.wait(10)
    second = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config", scen,
                          "--csv", c2, "--quiet", name="second")
    # engaged again, through the 0.5 s ramp-in and 1 s more (vehicle time)
    wait_for(lambda: (e := csv_ends(c2)) is not None and e[1]["gain"] == 1.0
             and e[1]["t_s"] > e[0]["t_s"] + 1.5, 60, what="the second companion to ramp in")
    plant.signal(SIGINT)
    assert plant.wait(60) == 0, plant.err
    second.p.send_signal(SIGTERM)
    assert second.wait(60) == 0, second.err
    p = read_csv(tmp_path / "plant.csv")
    t, valid, echo, ua = p["t_s"], p["u_a_valid"], p["u_a_echo_s"], p["u_a_pitch_nm"]
    d2 = read_csv(c2)
    t_back = d2["t_s"][0]                                   # first tick the second one answered
    k_back = int(np.flatnonzero((valid == 1) & (t >= t_back))[0])
    # the gap between the two companions: the run of ticks without a u_a that ends at k_back
    # (a tick the first one answered too late on a loaded machine, before the kill, is not it)
    k_fb = k_back
    while valid[k_fb - 1] == 0:
        k_fb -= 1
    assert t[k_fb] > 2.5
    last_echo = echo[k_fb - 1]                               # the last u_a the plant got
    assert ua[k_fb - 1] < -1.0                               # it was holding the load
    assert t[k_fb] - last_echo <= 0.050                      # <= 50 ms: no valid u_a
    assert t[k_fb] - last_echo <= 0.020 + 2 * 0.002          # in fact its 20 ms timeout
    # from there the plant ramps what it applied to 0 at <= 1 % of the limit a tick, then flies
    # u_b alone until the second companion is back (it needs far longer to start than the ramp)
    fb = slice(k_fb - 1, k_back)
    assert np.max(np.abs(np.diff(ua[fb]))) <= 0.01 * LIMIT_NM + 1e-6
    assert np.all(np.diff(np.abs(ua[fb])) <= 1e-9)           # monotone towards 0
    n_ramp = int(np.ceil(abs(ua[k_fb - 1]) / (0.01 * LIMIT_NM))) + 1
    zero = slice(k_fb + n_ramp, k_back)
    assert k_back - k_fb > n_ramp + 50
    assert np.all(ua[zero] == 0.0)
    assert np.array_equal(p["u_cmd_pitch_nm"][zero],
                          np.clip(p["u_b_pitch_nm"][zero], -LIMIT_NM, LIMIT_NM))
    assert np.max(np.abs(np.degrees(p["pitch_rad"][fb]))) < 10.0   # bounded on the baseline
    # the second companion engages again; at the handover and through the ramp-in no step of
    # the applied u_a exceeds 1 % of the axis limit
    handover = np.abs(ua[k_back] - ua[k_back - 1])
    assert handover <= 0.01 * LIMIT_NM + 1e-9
    # through the ramp-in: between two ticks both answered in time (the echo names that very
    # tick) u_a moves by <= 1 % of the limit. Left out: a tick answered late (the plant holds the
    # previous u_a, or none), and a pair with a stale episode of the companion in between (a
    # stall of the plant >= stale_s: the fade's outputs lie between the two answers)
    ramp = slice(k_back, k_back + int(1.0 / 0.002))         # the 0.5 s ramp-in and after
    fresh = np.abs(echo[ramp] - t[ramp]) < 1e-6
    t_us = np.rint(t[ramp] * 1e6)
    row = np.searchsorted(d2["time_usec"], t_us)            # the companion's row of each tick
    row = np.minimum(row, len(d2) - 1)
    fresh &= d2["time_usec"][row] == t_us
    stale_n = d2["stale_events"][row]
    both = fresh[1:] & fresh[:-1] & (stale_n[1:] == stale_n[:-1])
    assert np.count_nonzero(both) > 0
    assert np.max(np.abs(np.diff(ua[ramp]))[both]) <= 0.01 * LIMIT_NM + 1e-9
    assert d2["engaged"][-1] == 1 and d2["gain"][-1] == 1.0
    assert ua[-1] < -1.0                                      # holding the load again
