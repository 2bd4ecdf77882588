"""`mavaug connect` against a `sitl-plant` process: streaming, status lines, logs, exit codes."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np

from conftest import load_scenario_file, PY, SIGINT, free_port, read_csv, wait_for, csv_last

MAVLOGDUMP = str(Path(PY).parent / "mavlogdump.py")


def test_connect_streams_answers_every_tick_and_prints_status_lines(procs, tmp_path):
    port = free_port()
    plant = procs.plant("--realtime", "--out", f"udpout:127.0.0.1:{port}", "--duration", 6,
                        "--csv", tmp_path / "plant.csv", "--stats-json", tmp_path / "plant.json")
    csv, tlog = tmp_path / "mavaug.csv", tmp_path / "mavaug.tlog"
    m = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--duration", 3.5,
                     "--csv", csv, "--log", tlog)
    assert m.wait(40) == 0, m.err
    out = m.out
    assert "vehicle at 127.0.0.1:" in out and "real time, 500 Hz" in out
    rates = [float(x) for x in re.findall(r"rate\s+([\d.]+) Hz", out)]
    assert len(rates) >= 2, out
    assert max(rates) > 400.0, out           # the vehicle's 500 Hz, answered tick by tick
    assert re.search(r"latency p50\s+\d+ us p99\s+\d+ us\s+missed \d+", out)
    assert "engaged gain 1.00" in out
    assert "done:" in out
    d = read_csv(csv)
    assert len(d) > 1000
    dt = np.diff(d["time_usec"])
    assert np.all(dt > 0) and np.median(dt) == 2000.0
    assert np.all(np.isfinite(d["u_a_y_nm"]))
    # the .tlog reads with pymavlink's own mavlogdump.py
    r = subprocess.run([PY, MAVLOGDUMP, "--types", "SET_ACTUATOR_CONTROL_TARGET", str(tlog)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    n_ua = r.stdout.count("SET_ACTUATOR_CONTROL_TARGET {")
    assert n_ua >= len(d)
    r = subprocess.run([PY, MAVLOGDUMP, "--types", "HIGHRES_IMU,DEBUG_VECT,HEARTBEAT", str(tlog)],
                       capture_output=True, text=True, timeout=60)
    assert "HIGHRES_IMU {" in r.stdout and "DEBUG_VECT {" in r.stdout and "sigma" in r.stdout
    assert plant.wait(30) == 0
    assert "u_a applied on" in plant.err
    p = read_csv(tmp_path / "plant.csv")
    assert p["u_a_valid"].sum() >= 0.9 * len(d)


def test_no_heartbeat_is_a_clear_error_with_exit_code_2(procs):
    port = free_port()
    r = procs.run_mavaug("connect", f"udp:127.0.0.1:{port}", "--heartbeat-timeout", 0.5)
    assert r.returncode == 2
    assert "no HEARTBEAT from the vehicle" in r.stderr and "within 0.5 s" in r.stderr


def test_a_port_that_cannot_be_bound_is_a_clear_error(procs):
    from mavaug.mavlink.link import UdpLink
    with UdpLink("udp:127.0.0.1:0") as busy:
        r = procs.run_mavaug("connect", f"udp:127.0.0.1:{busy.local_address[1]}",
                             "--heartbeat-timeout", 0.5)
    assert r.returncode == 2 and "cannot open the socket" in r.stderr


def test_ctrl_c_disengages_with_the_ramp_flushes_and_exits_0(procs, tmp_path):
    port = free_port()
    scen = load_scenario_file(tmp_path, 20.0)
    plant = procs.plant("--realtime", "--scenario", scen, "--out", f"udpout:127.0.0.1:{port}",
                        "--csv", tmp_path / "plant.csv")
    csv = tmp_path / "mavaug.csv"
    m = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--csv", csv,
                     "--config", scen)
    wait_for(lambda: (csv_last(csv, "t_s") or 0) > 2.5, 30, what="the load to be compensated")
    m.signal(SIGINT)
    assert m.wait(20) == 0, m.err
    assert "stop requested: disengaging with the ramp" in m.out
    d = read_csv(csv)
    ua = d["u_a_y_nm"]
    assert np.min(ua) < -1.0                   # it was compensating the 0.5 kg load
    assert ua[-1] == 0.0 and d["gain"][-1] == 0.0
    steps = np.abs(np.diff(ua))
    # a stale-telemetry episode (a >= 10 ms stall of the plant on a loaded machine) is the
    # augmenter's fade, not the ramp: leave its first step out, and count it
    after_stale = np.diff(d["stale_events"]) > 0
    assert d["stale_events"][-1] <= 3
    k_stop = int(np.flatnonzero(d["engaged"] == 0)[0])     # the stop request
    steps[after_stale] = 0.0
    assert np.max(steps[k_stop - 1:]) <= 0.01 * 2.0 + 1e-9   # the ramp, 1 % of the limit a step
    plant.signal(SIGINT)
    assert plant.wait(20) == 0
