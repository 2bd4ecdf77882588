"""The delay margin on the real closed loop (mavaug/analysis/delay_margin.py, engine runs).

- 3 ms is stable after ringing; 40 ms is unstable; tau = 0 is one of the bisection's runs;
- the baseline's margin on paper-load is a whole number of physics steps, the bracket one step
  wide, the envelope decaying at the stable end and not at the unstable one, and it lies within
  15 % of the linear estimate phi_m / w_c of mavaug/analysis/linear.py for the loaded vehicle
  (the margin is judged at the end of the run, after the load);
- a reference edge inside the final span does not make a 1 ms delay look unstable.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mavaug import engine
from mavaug.analysis.delay_margin import InstabilityTest, delay_margin, is_unstable
from mavaug.analysis.linear import final_load_inertia_kg_m2, linear_delay_margin_s
from mavaug.config import law_for, load_scenario

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def paper_load():
    return load_scenario("paper-load")


@pytest.fixture(scope="module")
def baseline_margin(paper_load):
    """The baseline's margin on paper-load, bisected from 30 ms."""
    return delay_margin(paper_load, law_for("off", paper_load), hi_s=0.030)


def test_small_delay_rings_but_is_stable_and_large_delay_is_unstable(paper_load):
    sc = paper_load
    lf = law_for("l1", sc)
    ref0 = engine.run(sc, lf, record=False)
    small = engine.run(sc, lf, extra_delay_s=0.003, record=False)
    dev = np.abs(small.omega_rad_s[:, 1] - ref0.omega_rad_s[:, 1])
    assert dev.max() > 0.02                      # it does ring at the edges and the load ...
    assert not is_unstable(small, ref0)          # ... and is judged stable
    assert is_unstable(engine.run(sc, lf, extra_delay_s=0.040, record=False), ref0)
    assert not is_unstable(ref0, ref0)


def test_baseline_margin_is_sound_and_matches_the_linear_estimate(paper_load, baseline_margin):
    sc = paper_load
    off = law_for("off", sc)
    dm = baseline_margin                     # 60 steps: not a power of two
    step = 1.0 / sc.vehicle.physics_rate_hz
    assert dm.capped is False and dm.tol_s == step and dm.law == "off"
    n = dm.margin_s / step
    assert n == pytest.approx(round(n), abs=1e-9)
    assert dm.margin_s - dm.stable_s == pytest.approx(step, abs=1e-12)
    # tau = 0 and tau = hi, then the bisection of 60 steps: 6 halvings
    assert dm.evaluations == 1 + 2 + 6
    thr = -InstabilityTest().min_decay_1_s
    assert dm.growth_at_stable_1_s < thr < dm.growth_at_margin_1_s
    # independently of the windows: the raw peak of the last second against the one before
    ref0 = engine.run(sc, off, record=False)
    ratio = {}
    for tau in (dm.stable_s, dm.margin_s):
        r = engine.run(sc, off, extra_delay_s=tau, record=False)
        dev = np.abs(r.omega_rad_s[:, 1] - ref0.omega_rad_s[:, 1])
        t = r.t_s
        ratio[tau] = dev[t > 19.0].max() / dev[(t > 18.0) & (t <= 19.0)].max()
    assert ratio[dm.stable_s] < 0.85 < ratio[dm.margin_s]
    lin = linear_delay_margin_s(sc.vehicle, 1, final_load_inertia_kg_m2(sc))
    assert dm.margin_s == pytest.approx(lin, rel=0.15)


def test_a_stable_top_doubles_the_bracket_up_to_hi_max(paper_load, baseline_margin):
    """hi_s below the margin: capped, unless hi_max_s lets the bracket double (15 -> 30 ms);
    then the margin of a bracket that held it from the start, and not capped."""
    sc = paper_load
    off = law_for("off", sc)
    capped = delay_margin(sc, off, hi_s=0.015)
    assert capped.capped and capped.margin_s == pytest.approx(0.015, abs=1e-12)
    grown = delay_margin(sc, off, hi_s=0.015, hi_max_s=0.06)
    whole = baseline_margin
    assert not grown.capped and 0.015 < grown.margin_s <= 0.030
    assert (grown.margin_s, grown.stable_s) == (whole.margin_s, whole.stable_s)
    assert delay_margin(sc, off, hi_s=0.010, hi_max_s=0.015).capped   # hi_max stable: capped


def test_small_delay_on_the_pulse_experiment_is_stable():
    """paper-pulse-thrust-loss has a reference edge at 39.5 s, inside the last 2 s the test
    looks at: a 1 ms extra delay (far inside any margin) must still be judged stable."""
    sc = load_scenario("paper-pulse-thrust-loss")
    lf = law_for("off", sc)
    ref0 = engine.run(sc, lf, record=False)
    r = engine.run(sc, lf, extra_delay_s=0.001, record=False)
    assert not is_unstable(r, ref0)


def test_final_span_of_paper_load_holds_no_reference_edge_or_event():
    sc = load_scenario("paper-load")
    cfg = sc.config
    r = cfg.reference
    edges = []
    t = r.start_s
    while t < cfg.duration_s:
        edges += [t, t + r.duty * r.period_s]
        t += r.period_s
    last = max(e for e in edges if e < cfg.duration_s)
    assert cfg.duration_s - last >= InstabilityTest().window_s + 2.0
    assert all(e.t_s < cfg.duration_s - InstabilityTest().window_s for e in cfg.events)
    assert dataclasses.asdict(InstabilityTest()) == {
        "bound_deg": 90.0, "window_s": 2.0, "n_windows": 4, "min_decay_1_s": 0.2,
        "floor_rad_s": 0.005, "big_rad_s": 0.5}
