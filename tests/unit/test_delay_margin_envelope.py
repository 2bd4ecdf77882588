"""The instability test of mavaug/analysis/delay_margin.py on constructed deviations.

It judges growth: the envelope of the body-rate deviation over 0.5 s windows of the last 2 s,
each detrended, and its log-slope. A decaying ringing is stable however large it still is (the
old residual-amplitude test called 0.179 -> 0.093 -> 0.044 -> 0.019 rad/s, second by second,
unstable); a limit cycle or a growing oscillation is unstable down to 0.005 rad/s.
"""

from __future__ import annotations

import numpy as np
import pytest

from mavaug import engine
from mavaug.analysis.delay_margin import (
    InstabilityTest,
    envelope,
    growth,
    growth_rate,
    is_unstable,
)

pytestmark = pytest.mark.unit

T = np.arange(10000) * 0.002          # 20 s at 500 Hz


def _run(theta, omega, ref=None, t=T):
    n = len(t)
    eul = np.zeros((n, 3))
    eul[:, 1] = theta
    om = np.zeros((n, 3))
    om[:, 1] = omega
    refs = np.zeros((n, 3))
    if ref is not None:
        refs[:, 1] = ref
    z = np.zeros((n, 3))
    return engine.RunResult(scenario="constructed", law="l1", dt_s=t[1] - t[0], axis=1, t_s=t,
                            euler_rad=eul, ref_rad=refs, omega_rad_s=om, u_b_nm=z, u_a_nm=z,
                            u_cmd_nm=z)


ZERO = _run(np.zeros_like(T), np.zeros_like(T))


def test_growth_rate_of_an_exponential_envelope():
    for r in (-0.75, -0.1, 0.0, 0.4):
        dev = 0.05 * np.exp(r * (T - 18.0)) * np.sin(45.0 * T)
        cen, pk = envelope(T, dev, 20.0)
        assert cen.size == InstabilityTest().n_windows
        # the peak of a growing window sits at its end, not its centre: a bias of a few 0.01
        assert growth_rate(cen, pk) == pytest.approx(r, abs=0.06)
    assert growth_rate(np.array([1.0, 2.0]), np.zeros(2)) == -np.inf


def test_a_decaying_ringing_is_stable_though_still_large():
    """The envelope of the issue: 0.179, 0.093, 0.044, 0.019 rad/s one second apart (rate
    ln(0.179 / 0.019) / 3 = 0.75 1/s), ending at t = 20 s."""
    rate = np.log(0.179 / 0.019) / 3.0
    dev = 0.179 * np.exp(-rate * (T - 16.0)) * np.sin(45.0 * T) * (T >= 16.0)
    res = _run(np.zeros_like(T), dev)
    last2 = T > 18.0
    assert np.max(np.abs(dev[last2])) > 0.02           # the old test's threshold: "unstable"
    assert not is_unstable(res, ZERO)
    r, peak = growth(res, ZERO)
    assert r == pytest.approx(-rate, abs=0.05) and peak > 0.02


def test_a_sustained_or_growing_oscillation_is_unstable_however_small():
    # below 0.005 rad/s the deviation is not judged: a small steady cycle is stable
    assert not is_unstable(_run(np.zeros_like(T), 0.004 * np.sin(40.0 * T)), ZERO)
    for dev in (0.01 * np.sin(2 * np.pi * 7.0 * T),                 # a small limit cycle
                1e-4 * np.exp(T / 3.0) * np.sin(40.0 * T),          # growing
                0.05 * np.exp(-0.1 * T) * np.sin(40.0 * T)):        # decaying slower than 0.2
        assert is_unstable(_run(np.zeros_like(T), dev), ZERO)


def test_a_slow_offset_and_a_large_slow_cycle():
    """An offset between the runs that decays at the rate integrator's pole (0.18 1/s) is no
    oscillation: the windows' linear trend removes it. A 1 rad/s cycle of period 1 s, too slow
    for the windows, is unstable through the 0.5 rad/s bound."""
    offset = 0.5 * np.exp(-0.18 * (T - 18.0))
    assert not is_unstable(_run(np.zeros_like(T), offset), ZERO)
    assert is_unstable(_run(np.zeros_like(T), 1.0 * np.sin(2 * np.pi * T)), ZERO)


def test_shared_slow_transient_cancels():
    slow_th = np.radians(60.0) * np.exp(-T / 8.0)
    slow_om = -np.radians(60.0) / 8.0 * np.exp(-T / 8.0) + 0.5 * np.exp(-T / 30.0)
    ref0 = _run(slow_th, slow_om)
    ringing = 0.3 * np.exp(-T / 0.4) * np.sin(2 * np.pi * 6.0 * T)
    assert not is_unstable(_run(slow_th, slow_om + ringing), ref0)
    assert not is_unstable(ref0, ref0)


def test_a_reference_edge_in_the_final_span_ends_it():
    """An edge at 19 s: the ringing it starts is not judged; a limit cycle before it is."""
    ref = np.where(T >= 19.0, 0.5, 0.0)
    ring = 0.2 * np.exp(-3.0 * (T - 19.0)) * np.sin(45.0 * T) * (T >= 19.0)
    assert not is_unstable(_run(ref, ring, ref), _run(ref, np.zeros_like(T), ref))
    cycle = 0.05 * np.sin(45.0 * T) * (T < 19.0)
    assert is_unstable(_run(ref, cycle, ref), _run(ref, np.zeros_like(T), ref))


def test_attitude_leaving_the_bound_or_turning_non_finite_is_unstable():
    assert is_unstable(_run(np.radians(100.0) * (T > 5.0), np.zeros_like(T)), ZERO)
    assert is_unstable(_run(np.where(T > 5.0, np.nan, 0.0), np.zeros_like(T)), ZERO)
    assert is_unstable(_run(np.zeros_like(T), np.where(T > 5.0, np.inf, 0.0)), ZERO)


def test_mutation_found_edges_of_the_test():
    """What mutation testing found unpinned (docs/TESTING.md)."""
    # windows without samples are skipped, the later ones still measured
    t = np.arange(1.0, 3.0, 0.002)
    cen, pk = envelope(t, np.sin(45.0 * t), 3.0, InstabilityTest(window_s=4.0))
    assert cen.tolist() == [1.5, 2.5] and np.all(pk > 0.9)
    # growth_rate: a single window, or a non-finite peak, cannot say it decays
    assert growth_rate(np.array([1.0]), np.array([0.5])) == np.inf
    assert growth_rate(np.array([1.0, 2.0]), np.array([0.5, np.nan])) == np.inf
    # the deviation is the difference: a cycle both runs share is not the delay's
    cycle = 0.1 * np.sin(45.0 * T)
    both = _run(np.zeros_like(T), cycle)
    assert not is_unstable(both, both)
    # the attitude bound is on theta - theta_ref: following a 60 deg reference is fine
    ref = np.full_like(T, np.radians(60.0))
    assert not is_unstable(_run(ref, np.zeros_like(T), ref), _run(ref, np.zeros_like(T), ref))
    # a non-finite rate anywhere is instability, even outside the final span
    om = np.zeros_like(T)
    om[500] = np.nan
    assert is_unstable(_run(np.zeros_like(T), om), ZERO)
    # a run too short for any window: no decay shown, unstable
    t2 = np.array([0.0, 0.002])
    short = _run(np.zeros(2), np.zeros(2), t=t2)
    assert is_unstable(short, short)
    # the thresholds and windows of the test passed in are the ones used: an envelope rising
    # over [18, 19] s and falling over [19, 20] s is no decay over 2 s, a decay over 1 s
    amp = np.interp(T, [0.0, 18.0, 19.0, 20.0], [0.0, 0.01, 0.2, 0.05])
    dev = amp * np.sin(45.0 * T)
    res = _run(np.zeros_like(T), dev)
    assert is_unstable(res, ZERO)
    assert not is_unstable(res, ZERO, InstabilityTest(window_s=1.0, n_windows=2))
    assert not is_unstable(_run(np.zeros_like(T), cycle), ZERO, InstabilityTest(floor_rad_s=0.2))
    assert is_unstable(_run(np.zeros_like(T), cycle), ZERO, InstabilityTest(big_rad_s=0.05))


def test_delay_margin_record_as_dict():
    from mavaug.analysis.delay_margin import DelayMargin

    d = DelayMargin(0.0165, 0.016, 0.0005, 12, "l1", False, -0.03, -0.44)
    assert d.as_dict() == {"margin_s": 0.0165, "stable_s": 0.016, "tol_s": 0.0005,
                           "evaluations": 12, "law": "l1", "capped": False,
                           "growth_at_margin_1_s": -0.03, "growth_at_stable_1_s": -0.44}
