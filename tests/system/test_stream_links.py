"""sitl-plant and mavaug connect over TCP and over a pseudo-terminal paced to 921600 baud, and
over a pty too slow for the vehicle's ticks.

Each run: zero reference, 0.5 kg on arm 3 (tests/support/stream_links.py); the three go at once.

- Lockstep over TCP: a run is deterministic, so the load's indicators must be within 5 % of the
  in-process engine's, which lockstep over UDP matches to float32 rounding
  (test_mavlink_lockstep.py); they are equal when every frame arrives whole.
- Real time over a pty paced to 921600 baud: the control pair fits, the vehicle leaves out part
  of ATTITUDE / ATTITUDE_QUATERNION to stay under the capacity, the status line shows the bytes
  against it.
- Real time over a pty at 57600 baud, too slow for 500 ticks a second: the vehicle drops whole
  ticks, the companion says so and goes stale, the vehicle flies its baseline.

The indicators in real time against a UDP run, over TCP and the pty, are
benchmarks/bench_stream_links.py's figures (on a loaded machine the stalls move them more than
the transport does)."""

from __future__ import annotations

import re
from concurrent.futures import ThreadPoolExecutor

import pytest
from support.stream_links import differences, engine_indicators, one_run

pytestmark = pytest.mark.system


def _share(summary: str, name: str) -> float:
    m = re.search(rf"{name} (\d+) %", summary)
    assert m, (name, summary)
    return float(m.group(1))


def test_tcp_in_lockstep_a_921600_pty_in_real_time_and_a_too_slow_pty(tmp_path):
    kw = dict(duration_s=1.6, load_at_s=0.8)
    with ThreadPoolExecutor(3) as ex:
        tcp = ex.submit(one_run, tmp_path / "tcp", "tcp", lockstep=True, **kw)
        fast = ex.submit(one_run, tmp_path / "fast", "pty", baud=921600, **kw)
        slow = ex.submit(one_run, tmp_path / "slow", "pty", baud=57600, **kw)
        tcp, fast, slow = tcp.result(), fast.result(), slow.result()
    for r in (tcp, fast, slow):
        assert r["plant_rc"] == 0 and r["mavaug_rc"] == 0, (r["plant_err"], r["mavaug_err"])
        assert r["ticks"] == 800, r["summary"]
        assert "stream_resync" not in r["mavaug_out"], r["mavaug_out"]
    # -- TCP in lockstep: every frame whole, the same flight as without a wire
    ref = engine_indicators(tmp_path / "tcp" / "scenario.toml", 0.8, 0.8)
    assert ref["max_error_deg"] > 0.1  # the load moved the vehicle: something to compare
    assert tcp["ua_applied_share"] == 1.0 and "lockstep misses 0" in tcp["summary"]
    assert "drops 0" in tcp["mavaug_out"]
    diff = differences(tcp, ref)
    assert all(abs(v) <= 0.05 for v in diff.values()), diff
    assert tcp["link_rates"] and all(cap is None for *_, cap in tcp["link_rates"])
    # -- 921600 baud in real time: the ticks get through (HIGHRES_IMU + ACTUATOR_CONTROL_TARGET
    # every tick), part of the attitude telemetry is left out, the rate stays under 92.2 kB/s
    assert fast["ua_applied_share"] > 0.5, fast["summary"]
    assert "too slow" not in fast["mavaug_out"]
    assert _share(fast["summary"], "ATTITUDE_QUATERNION") < 100.0
    rates = fast["link_rates"]
    assert rates and all(cap == 92.2 for _, _, cap in rates)
    rx = sorted(r for r, _, _ in rates)
    # the median window: one after a stall of the companion may read a burst the kernel held
    assert rx[-1] > 10.0 and rx[len(rx) // 2] <= 92.2 * 1.05, rx
    # -- 57600 baud (5.76 kB/s) cannot carry 500 ticks a second (52 kB/s for the control pair
    # alone): the vehicle drops whole ticks at its TX queue, the companion says the link is too
    # slow and goes stale, and the vehicle flies its baseline with u_a timed out
    assert "mavaug: the link is too slow:" in slow["mavaug_out"], slow["mavaug_out"]
    assert "STALE" in slow["mavaug_out"]
    assert slow["ua_applied_share"] < 0.2, slow["summary"]
    m = re.search(r"tx dropped (\d+)", slow["summary"])
    assert m and int(m.group(1)) > 300, slow["summary"]  # of 800 ticks
    assert slow["max_error_deg"] < 10.0  # the baseline holds the vehicle near level
    assert slow["energy_u_a"] < 0.05 * fast["energy_u_a"]
