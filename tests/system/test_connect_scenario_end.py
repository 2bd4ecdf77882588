"""The normal end of a lockstep run is not an error: sitl-plant flies its --duration and says
so; `mavaug connect` prints one line for it and exits 0, with no STALE status line
(tests/system/test_vehicle_gone.py: a vehicle that vanishes still gives 3)."""

from __future__ import annotations

import pytest
from conftest import free_port

pytestmark = pytest.mark.system


def test_connect_exits_0_with_one_line_when_the_lockstep_vehicle_ends(procs):
    port = free_port()
    plant = procs.plant("--lockstep", "--scenario", "paper-load", "--duration", 1.0,
                        "--out", f"udpout:127.0.0.1:{port}", "--wait-companion", 60, "--quiet")
    r = procs.run_mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config",
                         "paper-load", "--vehicle-timeout", 30, timeout=60)
    assert plant.wait(60) == 0, plant.err
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    ended = [ln for ln in lines if "ended its run" in ln]
    assert ended == ["mavaug: the vehicle ended its run (STATUSTEXT 'sitl-plant: scenario "
                     "ended'); done"], r.stdout
    assert "STALE" not in r.stdout and r.stderr == "", r.stdout + r.stderr
    assert lines[-1].startswith("mavaug: done: 500 ticks")
