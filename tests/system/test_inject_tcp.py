"""The tools reach a vehicle over TCP as over UDP: `mavaug inject` against `sitl-plant --out
tcpin:...` sets a fault and clears it, and a serial port that cannot be opened is one line,
exit 2."""

from __future__ import annotations

import pytest
from conftest import SIGINT, wait_for

pytestmark = pytest.mark.system


def _free_tcp_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_inject_over_tcp_sets_and_clears_a_fault(procs, tmp_path):
    port = _free_tcp_port()
    plant = procs.plant("--realtime", "--scenario", "paper-load", "--duration", 3600,
                        "--out", f"tcpin:127.0.0.1:{port}")
    wait_for(lambda: "links:" in plant.err, 60, what="the vehicle to listen")
    url = f"tcp:127.0.0.1:{port}"
    r = procs.run_mavaug("inject", "thrust-loss", "--motor", 2, "--d", -12, url)
    assert r.returncode == 0 and r.stdout.strip() == "vehicle: MAVAUG_D2 = -12", r.stderr
    r = procs.run_mavaug("inject", "clear", url)
    assert r.returncode == 0 and "MAVAUG_D2 = 0" in r.stdout, r.stderr
    plant.signal(SIGINT)
    assert plant.wait(60) == 0
    assert "PARAM_SET MAVAUG_D2 = -12" in plant.err and "faults cleared" in plant.err
    r = procs.run_mavaug("inject", "clear", f"serial:{tmp_path / 'no-such-port'}:921600")
    assert r.returncode == 2 and "cannot open the serial port" in r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
