"""The ESC bus across processes: sitl-plant --can, mavaug connect --can, inject --via can.

Three real processes on python-can's udp_multicast bus (a group/port of its own per test) and
MAVLink over UDP on 127.0.0.1: a thrust loss set at the ESC over DroneCAN is seen by the
companion's d_hat (CSV and status line) and by its adaptive estimates.
"""

from __future__ import annotations

import random

import numpy as np
import pytest

from tests.system.conftest import free_port, read_csv, wait_for

pytest.importorskip("msgpack", reason="python-can's udp_multicast bus needs msgpack")


def _can_spec() -> str:
    return f"udp_multicast:239.74.{random.randint(1, 250)}.{random.randint(1, 250)}@{free_port()}"


def test_thrust_loss_via_can_is_estimated_by_the_companion(procs):
    can = _can_spec()
    port = free_port()
    csv = procs.dir / "comp.csv"
    plant = procs.plant("--realtime", "--duration", 12, "--out", f"udpout:127.0.0.1:{port}",
                        "--can", can, "--quiet")
    comp = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--duration", 10,
                        "--can", can, "--csv", csv)
    wait_for(lambda: csv.exists() and len(read_csv(csv)) > 500, 30, what="companion ticks")
    r = procs.run_mavaug("inject", "thrust-loss", "--motor", 2, "--d", -12, "--via", f"can:{can}",
                         timeout=30)
    assert r.returncode == 0, r.stderr
    assert "thr_offset_pct = -12" in r.stdout
    n_at_inject = len(read_csv(csv))
    assert comp.wait(40) == 0, comp.err
    plant.wait(40)
    d = read_csv(csv)
    after = d[n_at_inject + 500:]            # 1 s after the ESC acknowledged
    assert len(after) > 500
    assert np.all(np.abs(after["d_hat_2_pct"] + 12.0) < 1.0)
    for m in (1, 3, 4):
        assert np.all(np.abs(after[f"d_hat_{m}_pct"]) < 1.0)
    assert np.all(after["faulty_motor"] == 2)
    # the adaptive layer saw it too: the lost front thrust is a nose-down torque it cancels
    assert float(np.mean(after["sigma_y"])) < -0.2
    assert float(np.mean(after["u_a_y_nm"])) > 0.2
    assert "faulty=2" in comp.out


def test_inject_via_can_without_an_esc_fails_clearly(procs):
    r = procs.run_mavaug("inject", "thrust-loss", "--motor", 2, "--d", -12, "--via",
                         f"can:{_can_spec()}", "--timeout", 0.5, timeout=30)
    assert r.returncode == 1
    assert "did not acknowledge" in r.stderr
