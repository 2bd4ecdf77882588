"""Ticks that come in bursts, or jittered, in real time: ``sitl-plant --realtime``, the relay
``tests/support/burst_relay.py`` and ``mavaug connect`` as real processes over UDP.

The relay delivers the vehicle's ticks 2 or 3 at a time every 5 to 6 ms (``bunch``, like
ArduPilot's SITL, whose simulator sleeps once 5 ms ahead) or each 2 +- 2 ms late in order
(``jitter``); mavaug's answers go back at once. mavaug judges time by the ticks' own stamps
(mavaug/companion/timing.py), so it is not stale, although the gaps between arrivals often
exceed its 5 ms ``stale_s`` (the old rule: about 150 stale events a second), and the vehicle flies
mavaug's u_a, holding the load, on at least 99 % of its ticks that got an answer in time (its own
CSV; on an idle machine all of them do). The converse: the
relay forwards nothing for 100 ms, and mavaug goes stale and fades u_a at the rate limit.

On a loaded machine a process may be descheduled long enough that a tick reaches mavaug later
than any burst its allowance covers (5 periods, 10 ms): a stale event then is the rule working,
and is allowed only where mavaug's own .tlog shows such a late tick
(``burst_relay.stale_events_explained``); a stale event with every tick on time within the
burst allowance fails. The stale detection times and the u_a flown share are printed by
``benchmarks/bench_bursts.py``.
"""

from __future__ import annotations

import json
import signal

import numpy as np
import pytest
from conftest import (PY, ROOT, SIGINT, SIGTERM, csv_ends, free_port, load_scenario_file,
                      read_csv, wait_for)

from support.burst_relay import arrivals, flown_share, pause_fades, stale_events_explained

pytestmark = pytest.mark.system

RELAY = [PY, str(ROOT / "tests" / "support" / "burst_relay.py")]
LIMIT_NM = 2.0          # pitch torque limit (configs/vehicle.toml)
STEADY_S = 3.0          # vehicle seconds measured while holding the load (1500 ticks)


def _last(path):
    ends = csv_ends(path)
    return ends[1] if ends else {}


def _holding(path) -> bool:
    r = _last(path)
    return r.get("gain", 0) == 1.0 and r["u_a_pitch_nm"] < -1.0 and r["stale"] == 0


# jitter: soak (opt-in, pytest -m soak); bunching (ArduPilot's SITL) stays in the system tier
@pytest.mark.parametrize("mode", ["bunch", pytest.param("jitter", marks=pytest.mark.soak)])
def test_ticks_in_bursts_or_jittered_fly_u_a_and_a_stopped_link_is_stale(procs, tmp_path, mode):
    vport, cport = free_port(), free_port()
    csv, tlog, pcsv = tmp_path / "mavaug.csv", tmp_path / "mavaug.tlog", tmp_path / "plant.csv"
    rjson = tmp_path / "relay.json"
    relay = procs.start(RELAY + [str(vport), str(cport), str(rjson), "--mode", mode], "relay")
    wait_for(lambda: "relay: ready" in relay.out, 30, what="the relay")
    scen = load_scenario_file(tmp_path, 3600.0, load_at_s=0.3)    # until the test stops it
    m = procs.mavaug("connect", f"udp:127.0.0.1:{cport}", "--law", "l1", "--config", scen,
                     "--csv", csv, "--log", tlog, "--status-period", 0.2)
    plant = procs.plant("--realtime", "--scenario", scen, "--out", f"udpout:127.0.0.1:{vport}",
                        "--csv", pcsv)
    wait_for(lambda: _holding(csv), 60, what="mavaug holding the load")
    t0 = _last(csv)["t_s"]
    wait_for(lambda: _last(csv)["t_s"] >= t0 + STEADY_S, 60, what=f"{STEADY_S} s more")
    t1 = _last(csv)["t_s"]
    # the converse: the link stops for 100 ms
    n_ev = _last(csv)["stale_events"]
    relay.signal(signal.SIGUSR1)
    wait_for(lambda: "relay: paused" in relay.out, 30, what="the relay's pause")
    t_back = wait_for(lambda: (r := _last(csv))["stale_events"] > n_ev and r["t_s"], 60,
                      what="the stale event of the 100 ms pause, and ticks again")
    wait_for(lambda: _holding(csv) and _last(csv)["t_s"] > t_back + 0.2, 60,
             what="mavaug holding the load again")
    plant.signal(SIGINT)
    assert plant.wait(60) == 0, plant.err
    m.signal(SIGINT)
    assert m.wait(60) == 0, m.err
    relay.signal(SIGTERM)
    assert relay.wait(30) == 0, relay.err

    r = json.loads(rjson.read_text())
    d, p = read_csv(csv), read_csv(pcsv)
    # the relay did what it says: bursts of 2 or 3 ticks, or 2 +- 2 ms of jitter ...
    if mode == "bunch":
        assert r["mean_ticks_per_release"] >= 2.0, r
    else:
        assert r["hold_ms"]["p95"] >= 3.0 and r["hold_ms"]["p5"] <= 1.0, r
    # ... so that mavaug often saw no tick for longer than its 5 ms stale_s (each a stale
    # event by the old arrival-gap rule: 2 a burst, or now and then for the jitter)
    t_rx, stamp = arrivals(tlog)
    w = (stamp >= t0) & (stamp <= t1)
    assert np.count_nonzero(np.diff(t_rx[w]) > 0.005) >= (100 if mode == "bunch" else 10)
    # no stale event while the ticks came within the burst allowance
    explained, unexplained = stale_events_explained(d, tlog, t0, t1)
    assert unexplained == [], (unexplained, explained)
    # the vehicle flew mavaug's u_a, holding the load, on at least 99 % of its ticks that had
    # an answer in time (a tick whose answer came later than the vehicle's 20 ms u_a timeout,
    # through a relay or a plant descheduled that long, had none: at least 90 % had one)
    share, n, valid, of_valid = flown_share(p, t0, t1)
    assert n >= 0.9 * STEADY_S * 500 and of_valid >= 0.99 and valid >= 0.9, \
        (share, n, valid, of_valid, r["hold_ms"])
    # the converse: the 100 ms pause made mavaug stale, and it faded u_a at the rate limit
    (fade,) = pause_fades(tlog, r["pauses"], LIMIT_NM)
    assert fade["gap_ms"] >= 90.0
    assert d["stale_events"][-1] >= d["stale_events"][np.searchsorted(d["t_s"], t1)] + 1
    u = np.array(fade["u_nm"])
    assert u[0] < -1.0 and len(u) >= 20              # the answer, then the fade's outputs
    assert np.all(np.diff(np.abs(u)) <= 1e-6)       # towards zero ...
    assert np.abs(np.diff(u)).max() <= 0.01 * LIMIT_NM * (1 + 1e-6) + 1e-6   # ... 1 % at most
