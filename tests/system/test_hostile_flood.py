"""A short flood (the long one is benchmarks/bench_flood.py; the run is tests/support/flood.py):
8,000 hostile datagrams at both programs during a lockstep paper-load run, which then flies
exactly as a clean run does.

Deterministic on a loaded machine: the plant waits up to 30 s (wall) for each tick's answer, so
a stall is no lockstep miss, and the flood goes out as fast as the programs' queues take it
from 0.1 s of vehicle time on (spread over the run, as the benchmark does, the flooder would have
to keep pace with the run to finish inside it)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import pytest
from support import flood

pytestmark = pytest.mark.system


def test_a_flood_changes_nothing_and_every_drop_is_counted_by_reason(tmp_path):
    # paper-load's load at 7 s and its 3 s indicator window
    kw = dict(duration_s=10.0, pace=False, lockstep_timeout_s=30.0)
    # the two pairs fly at once (lockstep: each run's numbers do not depend on the wall clock;
    # each pair has its own ports and directory, and the flooder sends to its own pair's only)
    with ThreadPoolExecutor(1) as pool:
        clean_run = pool.submit(flood.one_run, tmp_path, "clean", 0, seed=3, **kw)
        flooded = flood.one_run(tmp_path, "flooded", 8000, seed=3, **kw)
        clean = clean_run.result()
    checks = flood.compare(clean, flooded)
    assert all(checks.values()), {k: v for k, v in checks.items() if not v}
    # the figures behind the checks
    assert flooded["indicators"] == clean["indicators"]
    assert clean["plant_drops"] == {} and clean["mavaug_drops"] == {}
    total = sum(flooded["mavaug_drops"].values()) + sum(flooded["plant_drops"].values())
    refused = (flooded["expected"]["plant"]["accepted"]
               + flooded["expected"]["companion"]["accepted"])
    assert total + refused >= 8000
    for reason in ("bad_magic", "truncated", "bad_crc", "bad_length", "unknown_id",
                   "bad_incompat_flags", "source_not_allowed", "invalid_field", "time_backwards"):
        assert flooded["mavaug_drops"].get(reason, 0) > 0, reason
        assert flooded["plant_drops"].get(reason, 0) > 0, reason
        assert reason in flooded["mavaug_last_status_line"]
        assert reason in flooded["plant_summary_line"]
