"""`mavaug connect` against a `sitl-plant` process: streaming, status lines, logs, exit codes.

The programs run until the test stops them (SIGINT: each flushes its logs and exits 0) and every
step waits for its event. Rates, latencies and the share of ticks answered in time are figures
of the machine: ``benchmarks/bench_realtime.py`` prints them."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import PY, SIGINT, csv_ends, free_port, load_scenario_file, read_csv, wait_for

pytestmark = pytest.mark.system

MAVLOGDUMP = str(Path(PY).parent / "mavlogdump.py")


def _last(path):
    ends = csv_ends(path)
    return ends[1] if ends else {}


def _status_rates(out: str) -> list:
    return [float(x) for x in re.findall(r"rate\s+([\d.]+) Hz", out)]


def test_connect_streams_answers_every_tick_and_prints_status_lines(procs, tmp_path):
    port = free_port()
    plant = procs.plant("--realtime", "--out", f"udpout:127.0.0.1:{port}",  # until stopped
                        "--csv", tmp_path / "plant.csv", "--stats-json", tmp_path / "plant.json")
    csv, tlog = tmp_path / "mavaug.csv", tmp_path / "mavaug.tlog"
    m = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--csv", csv, "--log", tlog)
    # 1100 ticks answered (their time stamps span 2.2 s of vehicle time), two status lines, and
    # one of them after the ramp-in
    wait_for(lambda: (e := csv_ends(csv)) is not None
             and e[1]["time_usec"] - e[0]["time_usec"] >= 1100 * 2000
             and len(_status_rates(m.out)) >= 2 and "engaged gain 1.00" in m.out, 60,
             what="1100 ticks and status lines")
    m.signal(SIGINT)
    assert m.wait(60) == 0, m.err
    out = m.out
    assert "vehicle at 127.0.0.1:" in out and "real time, 500 Hz" in out
    rates = _status_rates(out)
    assert len(rates) >= 2, out
    assert max(rates) > 0.0, out             # ticks answered (how many per second: a figure)
    # the SITL streams its reference (ATTITUDE_TARGET), so the line shows the attitude error
    assert re.search(r"p50/p99 \d+/\d+ us  att err r[-+]\d+\.\d p[-+]\d+\.\d y[-+]\d+\.\d deg  "
                     r"u_a r[-+]\d+\.\d p[-+]\d+\.\d y[-+]\d+\.\d %", out), out
    assert "engaged gain 1.00" in out
    assert "done:" in out
    d = read_csv(csv)
    assert len(d) > 1000
    dt = np.diff(d["time_usec"])
    assert np.all(dt > 0) and np.median(dt) == 2000.0
    assert np.all(np.isfinite(d["u_a_pitch_nm"]))
    # the .tlog reads with pymavlink's own mavlogdump.py
    r = subprocess.run([PY, MAVLOGDUMP, "--types", "SET_ACTUATOR_CONTROL_TARGET", str(tlog)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    n_ua = r.stdout.count("SET_ACTUATOR_CONTROL_TARGET {")
    assert n_ua >= len(d)
    r = subprocess.run([PY, MAVLOGDUMP, "--types", "HIGHRES_IMU,DEBUG_VECT,HEARTBEAT", str(tlog)],
                       capture_output=True, text=True, timeout=60)
    assert "HIGHRES_IMU {" in r.stdout and "DEBUG_VECT {" in r.stdout and "sigma" in r.stdout
    plant.signal(SIGINT)
    assert plant.wait(60) == 0, plant.err
    assert "u_a applied on" in plant.err
    # the plant flew mavaug's answers: every tick answered in time (the echo names that very
    # tick) applied exactly the u_a that mavaug logged for it (float32 on the wire)
    p = read_csv(tmp_path / "plant.csv")
    fresh = (p["u_a_valid"] == 1) & (np.abs(p["u_a_echo_s"] - p["t_s"]) < 1e-9)
    t_us = np.rint(p["t_s"][fresh] * 1e6)
    k = np.searchsorted(d["time_usec"], t_us)
    ok = k < len(d)
    ok[ok] = d["time_usec"][k[ok]] == t_us[ok]
    assert np.count_nonzero(ok) > 0
    assert np.all(np.abs(p["u_a_pitch_nm"][fresh][ok] - d["u_a_pitch_nm"][k[ok]]) <= 1e-6)


def test_no_heartbeat_is_a_clear_error_with_exit_code_2(procs):
    port = free_port()
    r = procs.run_mavaug("connect", f"udp:127.0.0.1:{port}", "--heartbeat-timeout", 0.5)
    assert r.returncode == 2
    assert "no HEARTBEAT from the vehicle" in r.stderr and "within 0.5 s" in r.stderr


def test_a_port_that_cannot_be_bound_is_a_clear_error(procs):
    from mavaug.mavlink.links.udp import UdpLink
    with UdpLink("udp:127.0.0.1:0") as busy:
        r = procs.run_mavaug("connect", f"udp:127.0.0.1:{busy.local_address[1]}",
                             "--heartbeat-timeout", 0.5)
    assert r.returncode == 2 and "cannot open the socket" in r.stderr


def test_ctrl_c_disengages_with_the_ramp_flushes_and_exits_0(procs, tmp_path):
    port = free_port()
    scen = load_scenario_file(tmp_path, 3600.0)              # until the test stops it
    plant = procs.plant("--realtime", "--scenario", scen, "--out", f"udpout:127.0.0.1:{port}",
                        "--csv", tmp_path / "plant.csv")
    csv = tmp_path / "mavaug.csv"
    m = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--csv", csv,
                     "--config", scen)
    # the event itself, not a vehicle time: on a loaded machine the companion may connect
    # seconds after the load landed, and then needs its ramp-in before it compensates
    wait_for(lambda: _last(csv).get("u_a_pitch_nm", 0) < -1.0, 60,
             what="the load to be compensated")
    m.signal(SIGINT)
    assert m.wait(60) == 0, m.err
    assert "stop requested: disengaging with the ramp" in m.out
    d = read_csv(csv)
    ua = d["u_a_pitch_nm"]
    assert np.min(ua) < -1.0                   # it was compensating the 0.5 kg load
    assert ua[-1] == 0.0 and d["gain"][-1] == 0.0
    steps = np.abs(np.diff(ua))
    # a stale-telemetry episode (a >= 5 ms stall of the plant on a loaded machine) is the
    # augmenter's fade, not the ramp: its outputs lie between two rows, so leave that step out
    # (how many there are is a figure of the machine)
    after_stale = np.diff(d["stale_events"]) > 0
    k_stop = int(np.flatnonzero(d["engaged"] == 0)[0])     # the stop request
    steps[after_stale] = 0.0
    # the ramp, 1 % of the limit a vehicle tick: in real time only the newest tick is answered
    # (and logged), so two rows may be several ticks apart, each tick one step of the ramp
    ticks = np.maximum(1.0, np.round(np.diff(d["t_s"]) / 0.002))
    assert np.max((steps / ticks)[k_stop - 1:]) <= 0.01 * 2.0 + 1e-9
    plant.signal(SIGINT)
    assert plant.wait(60) == 0
