"""A companion whose frames the vehicle refuses notices, goes stale and says why.

The vehicle signs and accepts only signed frames; the companion has no key, so every
SET_ACTUATOR_CONTROL_TARGET it sends is dropped as unsigned. The vehicle's applied-u_a report
(ACTUATOR_CONTROL_TARGET controls[7] = 3, docs/MAVLINK.md) tells the companion so: it goes stale
with the reason, and its status line says STALE(vehicle refuses u_a)."""

from __future__ import annotations

import os

import pytest
from conftest import SIGINT, free_port, wait_for

pytestmark = pytest.mark.system


def test_a_companion_whose_u_a_is_refused_goes_stale_and_says_why(procs, tmp_path):
    key = tmp_path / "key.bin"
    key.write_bytes(os.urandom(32))
    key.chmod(0o600)
    port = free_port()
    plant = procs.plant("--realtime", "--scenario", "paper-load", "--duration", 3600,
                        "--signing-key", key, "--out", f"udpout:127.0.0.1:{port}")
    m = procs.mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config",
                     "paper-load", "--status-period", 0.2)
    wait_for(lambda: "refuses our SET_ACTUATOR_CONTROL_TARGET" in m.out, 60,
             what="the companion to notice that its u_a is refused")
    wait_for(lambda: "STALE(vehicle refuses u_a)" in m.out, 60, what="the status line to say it")
    m.signal(SIGINT)
    assert m.wait(60) == 0, (m.out, m.err)
    plant.signal(SIGINT)
    assert plant.wait(60) == 0, plant.err
    assert "u_a applied on 0 ticks" in plant.err and "unsigned" in plant.err
    assert "Traceback" not in m.err + m.out
