"""A law registered at run time flies `mavaug connect` against `sitl-plant --lockstep` over UDP.

The companion runs in a process that imports tests/system/damper_law.py (u_a = -K_D omega,
registered as ``damper``) and then the ``mavaug`` command line, so ``--law damper`` is accepted
and the augmenter flies the toy. In lockstep every tick is answered; after the engage ramp the
companion's u_a is exactly the law's output for the rate it received, and the plant applies it
(to float32 on the wire).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import PY, SIGINT, free_port, read_csv, wait_for

pytestmark = pytest.mark.system

HERE = Path(__file__).resolve().parent
K_D = 0.2                    # damper_law.K_D, N m s/rad
DURATION_S = 4.0             # vehicle seconds: 2000 ticks at 500 Hz
RAMPED_S = 1.0               # the engage ramp (0.5 s, then the rate limit) is over by then
MAVAUG_WITH_DAMPER = [PY, "-c", (
    f"import sys; sys.path.insert(0, {str(HERE)!r}); import damper_law; "
    "from mavaug.cli import main; sys.argv[0] = 'mavaug'; main()")]


def test_connect_flies_a_law_registered_in_its_process(procs, tmp_path):
    port = free_port()
    plant_csv, plant_json = tmp_path / "plant.csv", tmp_path / "plant.json"
    comp_csv = tmp_path / "mavaug.csv"
    plant = procs.plant("--lockstep", "--scenario", "paper-load", "--duration", DURATION_S,
                        "--out", f"udpout:127.0.0.1:{port}", "--wait-companion", 60,
                        "--csv", plant_csv, "--stats-json", plant_json, "--quiet")
    m = procs.start(MAVAUG_WITH_DAMPER + ["connect", f"udp:127.0.0.1:{port}", "--law", "damper",
                                          "--config", "paper-load", "--csv", str(comp_csv),
                                          "--quiet"], "mavaug")
    wait_for(lambda: "mavaug: damper on" in m.out or m.poll() is not None, 60,
             what="the companion to start with the damper law")
    assert m.poll() is None, m.err
    # lockstep: the plant ends after its last tick, every tick answered by the companion
    assert plant.wait(60) == 0, plant.err
    m.signal(SIGINT)
    assert m.wait(60) == 0, m.err
    assert "vehicle at 127.0.0.1:" in m.out and "lockstep" in m.out
    st = json.loads(plant_json.read_text())
    assert st["ticks"] == int(DURATION_S * 500) and st["lockstep_misses"] == 0

    c = read_csv(comp_csv)
    assert len(c) == st["ticks"]
    ramped = (c["t_s"] >= RAMPED_S) & (c["gain"] == 1.0)
    assert np.count_nonzero(ramped) > 1000
    q = c["omega_pitch_rad_s"][ramped]
    assert np.max(np.abs(q)) > 0.1                           # the pulse wave moves the vehicle
    # the companion sent exactly the law's output for the rate it received (its CSV keeps
    # every digit), and logged the law's estimate beside it
    assert np.array_equal(c["u_a_pitch_nm"][ramped], -K_D * q)
    assert np.array_equal(c["omega_seen_pitch"], c["omega_pitch_rad_s"])

    p = read_csv(plant_csv)
    applied = p["u_a_valid"] == 1
    assert np.count_nonzero(applied) == st["ticks"]
    ua_plant = p["u_a_pitch_nm"][(p["t_s"] >= RAMPED_S) & applied]
    assert np.max(np.abs(ua_plant)) > 0.02                   # the damper's torque was applied
    # ... and it is the damper's, -K_D times the plant's measured rate (float32 on the wire)
    q_plant = p["omega_pitch_rad_s"][(p["t_s"] >= RAMPED_S) & applied]
    np.testing.assert_allclose(ua_plant, -K_D * q_plant, rtol=1e-5, atol=1e-6)
