"""After the vehicle dies, `mavaug connect` fades u_a to 0 and then exits with status 3 once
no tick has come for --vehicle-timeout seconds (default 10), saying why."""

from __future__ import annotations

import pytest
from conftest import SIGKILL, csv_ends, free_port, wait_for

pytestmark = pytest.mark.system


def test_connect_exits_with_status_3_once_the_vehicle_is_gone(procs, tmp_path):
    port = free_port()
    plant = procs.plant("--realtime", "--scenario", "paper-load", "--duration", 3600,
                        "--out", f"udpout:127.0.0.1:{port}")
    csv = tmp_path / "mavaug.csv"
    m = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config", "paper-load",
                     "--csv", csv, "--vehicle-timeout", 1.5, "--quiet")
    wait_for(lambda: (e := csv_ends(csv)) is not None and e[1]["t_s"] > 1.0, 60,
             what="the companion to fly")
    plant.signal(SIGKILL)
    assert m.wait(60) == 3, (m.out, m.err)
    assert "no tick from the vehicle for 1.5 s: it is gone" in m.err
    assert m.err.count("\n") == 1 and "Traceback" not in m.err
    assert "mavaug: done:" in m.out                          # the summary still comes
