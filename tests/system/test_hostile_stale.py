"""Stale telemetry in real time: the vehicle process is frozen (SIGSTOP) three
times while mavaug holds ~1.37 N m against a load. From mavaug's own .tlog (every frame in and
out, wall-stamped): after the last input mavaug goes stale, and u_a fades from the held value to
exactly zero, monotonically, no output moving more than 1 % of the torque limit, and stays zero
until the vehicle is back; the status line says STALE and the CSV counts the episodes.

Each freeze lasts until mavaug's status line shows the fade completed (STALE, gain 0.00), so a
loaded machine only makes it longer. How fast: detection within 3 input periods and zero within
200 ms of the last input are figures, printed by ``benchmarks/bench_realtime.py`` (stale)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import SIGINT, csv_ends, free_port, load_scenario_file, read_csv, wait_for

from mavaug.mavlink import codec
from support.tlog_read import tlog_records

pytestmark = pytest.mark.system

LIMIT_NM = 2.0          # pitch torque limit (configs/vehicle.toml)
SIGSTOP, SIGCONT = 19, 18


def _last(path):
    ends = csv_ends(path)
    return ends[1] if ends else {}


def test_stale_input_is_detected_and_u_a_fades_to_zero_rate_limited(procs, tmp_path):
    port = free_port()
    # the plant runs until the test stops it (the freezes take as long as they take)
    scen = load_scenario_file(tmp_path, 3600.0, load_at_s=0.3)
    plant = procs.plant("--realtime", "--scenario", scen, "--out", f"udpout:127.0.0.1:{port}")
    csv, tlog = tmp_path / "mavaug.csv", tmp_path / "mavaug.tlog"
    m = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config", scen,
                     "--csv", csv, "--log", tlog, "--status-period", 0.1)
    freezes = []                                              # SIGCONT times, time.time()
    for t_at in (1.5, 2.7, 3.9):
        # holding the load, fully engaged (a stall of a loaded machine may have faded it)
        wait_for(lambda t_at=t_at: (r := _last(csv)).get("t_s", 0) > t_at and r["gain"] == 1.0
                 and r["u_a_pitch_nm"] < -1.0, 60, what=f"u_a holding the load after {t_at} s")
        n_out = len(m.out)
        plant.signal(SIGSTOP)
        # frozen until mavaug says the fade is complete: stale, u_a 0 and so the gain 0
        wait_for(lambda n_out=n_out: any("STALE" in ln and "gain 0.00" in ln
                                         for ln in m.out[n_out:].splitlines()[:-1]), 60,
                 what="mavaug to fade u_a to zero")
        t_cont = time.time()
        plant.signal(SIGCONT)
        freezes.append(t_cont)
        # fresh input again, and the gain ramped in again from 0
        n_out = len(m.out)
        wait_for(lambda n_out=n_out: any("STALE" not in ln and "gain 1.00" in ln
                                         for ln in m.out[n_out:].splitlines()[:-1]), 60,
                 what="mavaug to ramp in again")
    plant.signal(SIGINT)
    assert plant.wait(60) == 0, plant.err
    m.signal(SIGINT)
    assert m.wait(60) == 0, m.err
    assert "STALE" in m.out                                   # the status line says so

    recs = tlog_records(tlog)
    rx = [(t, s) for t, s in recs if type(s) is codec.Imu and (s.sysid, s.compid) == codec.PLANT]
    tx = [(t, s) for t, s in recs if type(s) is codec.SetActuatorTarget]
    t_rx = np.array([t for t, _ in rx])
    for t_cont in freezes:
        # the last input before the freeze: mavaug had read everything the plant sent before it
        # stopped (it fades only once nothing is waiting), and nothing came until SIGCONT
        g = int(np.searchsorted(t_rx, t_cont)) - 1
        assert 0 <= g < len(rx) - 1
        t_last, last = rx[g]
        t_back = rx[g + 1][0]
        assert t_back > t_cont
        # the answers after the last input: the stale steps echo its time stamp
        echo = [(t, s) for t, s in tx if t_last <= t < t_back and s.time_usec == last.time_usec]
        answer, stale = echo[0], echo[1:]                     # the tick's answer, then the fade
        u0 = answer[1].torque_norm[1] * LIMIT_NM
        assert abs(u0) > 0.5                                  # holding (most of) the load
        assert len(stale) > 10                                # stale detected: mavaug fades
        u = np.array([u0] + [s.torque_norm[1] * LIMIT_NM for _, s in stale])
        zero = np.flatnonzero(u == 0.0)
        assert len(zero), "u_a reached zero"
        steps = np.abs(np.diff(u[:zero[0] + 1]))
        # rate limit on the way: at most 1 % of the limit per output (float32 on the wire)
        assert steps.max() <= 0.01 * LIMIT_NM * (1 + 1e-6) + 1e-6, steps.max()
        assert np.all(np.diff(np.abs(u[:zero[0] + 1])) <= 1e-7)   # monotone towards zero
        assert np.all(u[zero[0]:] == 0.0)                          # and stays there
    # and mavaug's CSV counts the episodes
    d = read_csv(csv)
    assert d["stale_events"][-1] >= 3
