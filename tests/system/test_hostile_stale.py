"""Stale telemetry in real time (issue 4, item 4): the vehicle process is frozen (SIGSTOP) three
times while mavaug holds ~1.37 N m against a load. From mavaug's own .tlog (every frame in and
out, wall-stamped): stale input is detected within 3 input periods, u_a reaches exactly zero
within 200 ms of the last input, and on the way no output moves more than 1 % of the torque
limit. Tolerant of a loaded machine: the detection bound allows the scheduler's delay on top of
the 3 periods (the figures are printed)."""

from __future__ import annotations

import struct
import time

import numpy as np

from conftest import SIGINT, csv_last, free_port, load_scenario_file, read_csv, wait_for

from mavaug.mavlink import codec as C

LIMIT_NM = 2.0          # pitch torque limit (configs/vehicle.toml)
DT = 0.002              # 500 Hz
STALE_PERIODS = 3
SIGSTOP, SIGCONT = 19, 18


def tlog_records(path):
    """[(t_unix_s, sample)] of every frame in a .tlog that the codec can read."""
    data = open(path, "rb").read()
    dec = C.Decoder(C.AllowList([(1, None)]))
    out, i, n = [], 0, len(data)
    while i + 8 < n:
        (t_us,) = struct.unpack_from(">Q", data, i)
        j = i + 8
        if data[j] != 0xFD:
            break
        ln = 12 + data[j + 1] + (13 if data[j + 2] & 1 else 0)
        dec.reset_time()
        for s in dec.decode(data[j:j + ln]):
            out.append((t_us * 1e-6, s))
        i = j + ln
    return out


def test_stale_input_is_detected_within_3_periods_and_u_a_fades_to_zero_rate_limited(procs, tmp_path):
    port = free_port()
    scen = load_scenario_file(tmp_path, 6.0, load_at_s=0.3)
    plant = procs.plant("--realtime", "--scenario", scen, "--out", f"udpout:127.0.0.1:{port}")
    csv, tlog = tmp_path / "mavaug.csv", tmp_path / "mavaug.tlog"
    m = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config", scen,
                     "--csv", csv, "--log", tlog, "--status-period", 0.1)
    for t_at in (1.5, 2.7, 3.9):
        wait_for(lambda: (csv_last(csv, "t_s") or 0) > t_at, 30, what=f"vehicle time {t_at} s")
        plant.signal(SIGSTOP)
        time.sleep(0.35)
        plant.signal(SIGCONT)
    assert plant.wait(60) == 0, plant.err
    m.signal(SIGINT)
    assert m.wait(20) == 0, m.err
    assert "STALE" in m.out                                   # the status line says so

    recs = tlog_records(tlog)
    rx = [(t, s) for t, s in recs if type(s) is C.Imu and (s.sysid, s.compid) == C.PLANT]
    tx = [(t, s) for t, s in recs if type(s) is C.SetActuatorTarget]
    t_rx = np.array([t for t, _ in rx])
    gaps = np.flatnonzero(np.diff(t_rx) > 0.2)                # the three freezes
    assert len(gaps) == 3, np.diff(t_rx).max()
    figures = []
    for g in gaps:
        t_last, last = rx[g]
        t_back = rx[g + 1][0]
        # the answers after the last input: the stale steps echo its time stamp
        echo = [(t, s) for t, s in tx if t_last <= t < t_back and s.time_usec == last.time_usec]
        answer, stale = echo[0], echo[1:]                     # the tick's answer, then the fade
        assert answer[0] - t_last < 0.002, "the last tick was answered at once"
        u0 = answer[1].torque_norm[1] * LIMIT_NM
        assert abs(u0) > 0.5                                  # holding (most of) the load
        assert len(stale) > 10
        t_detect = stale[0][0] - t_last
        u = np.array([u0] + [s.torque_norm[1] * LIMIT_NM for _, s in stale])
        zero = np.flatnonzero(u == 0.0)
        assert len(zero), "u_a reached zero"
        t_zero = stale[zero[0] - 1][0] - t_last
        steps = np.abs(np.diff(u[:zero[0] + 1]))
        figures.append((t_detect * 1e3, t_zero * 1e3, steps.max() / LIMIT_NM * 100, len(steps)))
        # rate limit on the way: at most 1 % of the limit per output (float32 on the wire)
        assert steps.max() <= 0.01 * LIMIT_NM * (1 + 1e-6) + 1e-6, figures[-1]
        assert np.all(np.diff(np.abs(u[:zero[0] + 1])) <= 1e-7)   # monotone towards zero
        assert np.all(u[zero[0]:] == 0.0)                          # and stays there
        # zero within 200 ms of the last input
        assert t_zero <= 0.200, figures[-1]
        # detected within 3 input periods; the scheduler of a loaded machine may add to it
        assert t_detect <= STALE_PERIODS * DT + 0.030, figures[-1]
    print("stale episodes (detect ms, zero ms, largest step % of limit, steps):", figures)
    # on an idle machine every episode is within the 3 periods (2.5 periods + loop latency);
    # at least the best one must be, however loaded the machine
    assert min(f[0] for f in figures) <= STALE_PERIODS * DT * 1e3, figures
    # and mavaug's CSV counts the episodes
    d = read_csv(csv)
    assert d["stale_events"][-1] >= 3
