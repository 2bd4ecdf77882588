"""What ``mavaug connect`` makes of a vehicle whose parameters are not ours: ``sitl-plant``, the
relay ``tests/support/burst_relay.py`` (passing every datagram, changing the vehicle's
PARAM_VALUE frames) and ``mavaug connect`` as real processes over UDP.

- SIM_RATE_HZ reading 1200 Hz (ArduPilot's SITL publishes its physics rate under that name) while
  the ticks' ``time_usec`` step by 2 ms: one line says what was read and what was measured, and
  the law runs at the measured 500 Hz.
- SIM_LOCKSTEP not sent, or sent bytewise (PX4's encoding: a lockstep 1 arrives as 1.4e-45, no
  plausible value): one line says so, and mavaug does not take it as real time: it holds a few
  early answers and decides from whether the vehicle waited for them. A real-time vehicle ticks
  on; a lockstep one waits (and counts no lockstep miss).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import (PY, ROOT, SIGINT, SIGTERM, csv_ends, free_port, load_scenario_file,
                      read_csv, wait_for)

# soak (opt-in, pytest -m soak): the probe and the rate report are driven tick by tick in
# tests/unit/test_companion_session.py; these are the same through real processes and a relay
pytestmark = [pytest.mark.system, pytest.mark.soak]

RELAY = [PY, str(ROOT / "tests" / "support" / "burst_relay.py")]


def _run(procs, tmp_path, plant_mode: str, relay_args: list, ticks: int = 600):
    vport, cport = free_port(), free_port()
    csv, pjson = tmp_path / "mavaug.csv", tmp_path / "plant.json"
    relay = procs.start(RELAY + [str(vport), str(cport), str(tmp_path / "relay.json"),
                                 "--mode", "pass", *relay_args], "relay")
    wait_for(lambda: "relay: ready" in relay.out, 30, what="the relay")
    scen = load_scenario_file(tmp_path, 3600.0)
    m = procs.mavaug("connect", f"udp:127.0.0.1:{cport}", "--law", "l1", "--config", scen,
                     "--csv", csv, "--quiet")
    # a lockstep vehicle waits for its companion before tick 0 (as docs/INTEGRATION.md says);
    # ticks it timed out on before the companion was up would look like a real-time vehicle
    wait = ["--wait-companion", "60"] if plant_mode == "--lockstep" else []
    plant = procs.plant(plant_mode, "--scenario", scen, "--out", f"udpout:127.0.0.1:{vport}",
                        "--stats-json", pjson, "--quiet", *wait)
    wait_for(lambda: "SIM_LOCKSTEP decided" in m.out and (e := csv_ends(csv)) is not None
             and e[1]["time_usec"] - e[0]["time_usec"] >= ticks * 2000, 60,
             what="the mode decided and ticks answered")
    plant.signal(SIGINT)
    assert plant.wait(60) == 0, plant.err
    m.signal(SIGINT)
    assert m.wait(60) == 0, m.err
    relay.signal(SIGTERM)
    relay.wait(30)
    return m.out, read_csv(csv), json.loads(pjson.read_text())


def test_a_missing_lockstep_param_is_probed_and_a_disagreeing_rate_param_ignored(procs,
                                                                                tmp_path):
    out, d, _ = _run(procs, tmp_path, "--realtime",
                     ["--drop-param", "SIM_LOCKSTEP", "--set-param", "SIM_RATE_HZ=1200"])
    lines = out.splitlines()
    assert ("mavaug: warning: the vehicle did not report SIM_LOCKSTEP; not assuming real time: "
            "holding a few early answers to see whether the vehicle waits for them (lockstep) "
            "or ticks on (real time)") in lines, out
    (dec,) = [ln for ln in lines if "SIM_LOCKSTEP decided" in ln]
    assert dec.startswith("mavaug: SIM_LOCKSTEP decided from the vehicle's behaviour: the "
                          "vehicle ticked on while our answer was held") and \
        dec.endswith(": real time"), dec
    (rate,) = [ln for ln in lines if "SIM_RATE_HZ" in ln]
    assert rate.startswith("mavaug: note: the vehicle's SIM_RATE_HZ reads 1200 Hz, but its "
                           "ticks' time_usec step by 2000 us (500.0 Hz, the median of "), rate
    assert rate.endswith("steps); ignoring SIM_RATE_HZ, using the measured rate"), rate
    assert "(SIM_LOCKSTEP unknown: probing), 500 Hz" in out   # the law runs at 500 Hz
    assert np.median(np.diff(d["time_usec"])) == 2000.0 and len(d) > 300


def test_a_bytewise_lockstep_param_is_named_and_the_lockstep_vehicle_found(procs, tmp_path):
    out, d, ps = _run(procs, tmp_path, "--lockstep", ["--bytewise-param", "SIM_LOCKSTEP"])
    lines = out.splitlines()
    (warn,) = [ln for ln in lines if "SIM_LOCKSTEP reads" in ln]
    assert warn == ("mavaug: warning: the vehicle's SIM_LOCKSTEP reads 1.401298464324817e-45 "
                    "(allowed: 0 or 1; its bytes are the INT32 1: a bytewise-encoded "
                    "parameter?); not assuming real time: holding a few early answers to see "
                    "whether the vehicle waits for them (lockstep) or ticks on (real time)"), out
    (dec,) = [ln for ln in lines if "SIM_LOCKSTEP decided" in ln]
    assert dec.endswith(": lockstep"), dec
    # the held answers cost the lockstep vehicle no miss: it waited for each
    assert ps["lockstep_misses"] == 0 and ps["lockstep_hits"] > 500, ps
    assert len(d) > 500 and np.all(np.diff(d["time_usec"]) == 2000)
