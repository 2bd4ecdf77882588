"""The ESC bus across processes: sitl-plant --can, mavaug connect --can, inject --via can.

Three real processes on python-can's udp_multicast bus (a group/port of its own per test) and
MAVLink over UDP on 127.0.0.1: a thrust loss set at the ESC over DroneCAN is seen by the
companion's d_hat (CSV and status line) and by its adaptive estimates.

The programs run until the test stops them and each step waits for its event; what is checked is
vehicle time (the companion's CSV, a row per tick), however slowly a loaded machine gets there.
"""

from __future__ import annotations

import random

import numpy as np
import pytest

from tests.system.conftest import SIGINT, csv_ends, free_port, read_csv, wait_for

pytestmark = pytest.mark.system

pytest.importorskip("msgpack", reason="python-can's udp_multicast bus needs msgpack")


def _can_spec() -> str:
    return f"udp_multicast:239.74.{random.randint(1, 250)}.{random.randint(1, 250)}@{free_port()}"


def _span_s(path) -> float:
    """Vehicle time between the first and the last row of the companion's CSV (0 before)."""
    ends = csv_ends(path)
    return ends[1]["t_s"] - ends[0]["t_s"] if ends else 0.0


def test_thrust_loss_via_can_is_estimated_by_the_companion(procs):
    can = _can_spec()
    port = free_port()
    csv = procs.dir / "comp.csv"
    plant = procs.plant("--realtime", "--out", f"udpout:127.0.0.1:{port}",   # until stopped
                        "--can", can, "--quiet")
    comp = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--can", can,
                        "--csv", csv)
    wait_for(lambda: _span_s(csv) > 1.0, 60, what="companion ticks")
    n_before = len(read_csv(csv))             # rows on disk before the inject: before the fault
    r = procs.run_mavaug("inject", "thrust-loss", "--motor", 2, "--d", -12, "--via", f"can:{can}",
                         "--timeout", 30, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "thr_offset_pct = -12" in r.stdout
    # the estimate moves when the fault is set (the first row away from 0): from then on it runs
    # until 2.2 s of vehicle time are in the CSV, and the status line names the motor
    wait_for(lambda: (e := csv_ends(csv)) is not None and e[1]["d_hat_2_pct"] < -1.0, 60,
             what="d_hat of motor 2 to move")
    on = _onset_row(csv)
    t_on = float(read_csv(csv)["t_s"][on])
    wait_for(lambda: (e := csv_ends(csv)) is not None and e[1]["t_s"] > t_on + 2.2, 60,
             what="2.2 s of vehicle time after the fault")
    wait_for(lambda: "faulty=2" in comp.out, 60, what="the status line to name motor 2")
    # the plant first: the companion's CSV ends with the fault still flown; then the companion
    plant.signal(SIGINT)
    assert plant.wait(60) == 0, plant.err
    comp.signal(SIGINT)
    assert comp.wait(60) == 0, comp.err
    d = read_csv(csv)
    bef = d[:n_before]                        # before the inject: no fault seen
    assert on >= n_before
    assert np.all(np.abs(bef["d_hat_2_pct"]) < 1.0) and np.all(bef["faulty_motor"] == 0)
    # from 1 s of vehicle time after the estimate started to move (rows are the ticks mavaug
    # answered: in real time on a loaded machine it answers only the newest, so fewer than 500
    # a second)
    after = d[d["t_s"] >= t_on + 1.0]
    assert len(after) > 50 and after["t_s"][-1] - after["t_s"][0] > 1.0
    assert np.all(np.abs(after["d_hat_2_pct"] + 12.0) < 1.0)
    for m in (1, 3, 4):
        assert np.all(np.abs(after[f"d_hat_{m}_pct"]) < 1.0)
    assert np.all(after["faulty_motor"] == 2)
    # the adaptive layer saw it too: the lost front thrust is a nose-down torque it cancels
    assert float(np.mean(after["sigma_pitch_nm"])) < -0.2
    # (u_a settles near 0.38 N m; on a loaded machine the window's mean was 0.19 once)
    assert float(np.mean(after["u_a_pitch_nm"])) > 0.1


def _onset_row(path):
    """Index of the first row whose d_hat of motor 2 is below -1 % (None before there is one)."""
    d = read_csv(path)
    k = np.flatnonzero(d["d_hat_2_pct"] < -1.0) if len(d) else []
    return int(k[0]) if len(k) else None


def test_inject_via_can_without_an_esc_fails_clearly(procs):
    r = procs.run_mavaug("inject", "thrust-loss", "--motor", 2, "--d", -12, "--via",
                         f"can:{_can_spec()}", "--timeout", 0.5, timeout=30)
    assert r.returncode == 1
    assert "did not acknowledge" in r.stderr
