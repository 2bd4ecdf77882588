"""A stalled or killed companion never puts a torque step on the motors: every step of the
applied u_a during a transition is at most 1 % of the torque limit. The short version of
``benchmarks/bench_stall.py`` (see tests/support/stall.py for the measure)."""

from __future__ import annotations

import pytest

from conftest import load_scenario_file

from support.stall import trial

pytestmark = pytest.mark.system


@pytest.mark.parametrize("mode, action, stop_s", [("realtime", "stop", 0.3),
                                                  ("lockstep", "kill", 0.0)])
def test_no_transition_step_above_1_percent_of_the_limit(tmp_path, mode, action, stop_s):
    # the 0.5 kg load at 0.5 s (not paper-load's 7 s): held by 2.5 s, when the stall comes
    scen = load_scenario_file(tmp_path, 3600.0, load_at_s=0.5)
    r = trial(mode, action, stop_s, tmp_path, scenario=str(scen), event_at_s=2.5, after_s=2.0)
    assert r["held_nm"] < -1.0                       # it was holding the 0.5 kg load
    assert r["invalid_ticks"] > 0 and r["transition_steps"] > 0   # a transition happened
    assert r["max_step_pct"] <= 1.005, r             # CSV rounding: 7 significant digits
